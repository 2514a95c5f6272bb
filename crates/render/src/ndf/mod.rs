//! ndf
