//! Baking normal maps into position-normal mixtures.
