//! ase
