//! The feature-line regressor plug-in (DARTs sections 1-3): it looks at an image of a garment and
//! supplies handles (named feature lines) to the fit. [`dataset`]: its synthetic training data.

pub mod dataset;
