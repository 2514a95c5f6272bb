//! P-NDF queries over a mapped mixture.
