//! Baking normal maps into position-normal mixtures.
pub mod cli_query;
