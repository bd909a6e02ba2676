//! The garment template library: the nine animation-ready templates of the DARTs paper (Fig. 4),
//! cut from the body along its 13 feature lines, with seams, spring constraints and a map back to
//! the body surface.
//!
//! - [`spec`]: the declarative spec (`data/templates/spec.json`) the library is generated from.
//! - [`landmarks`]: joints from part labels and the body frame.
//! - [`cut`]: snapping a line's plane to the closest closed edge loop.
//! - [`quads`]: quad-mesh connectivity (edge loops, regions, subdivision).
//! - [`build_library`]: generating the 13 body lines and the nine templates.
//! - [`Template`]: a template and its files.
//! - [`seams`]: seam paths and spring constraints.
//! - [`picture`]: the library picture.
//!
//! # Conventions
//! Templates are in the pose and units of the body they are cut from (the bundled A-pose body, in
//! decimetres, Y up): the rig's rest pose, which is also the prior used for fitting. Body-derived
//! vertices are offset outward by the spec's `offset` along the body's angle-weighted normals.

mod builder;
pub mod collar;
pub mod cut;
mod error;
mod garment;
pub mod landmarks;
pub mod picture;
pub mod quads;
pub mod seams;
pub mod spec;

use serde::{Deserialize, Serialize};

use crate::names::Named;

pub use builder::{build_library, load_body_lines, BodyLine, BodyLines, Library};
pub use error::TemplateError;
pub use garment::{cyclic_equal, stage_json, write_json};
pub use garment::{Seam, Spring, SpringKind, Template};

/// The nine garment categories of the DARTs paper (Fig. 4).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Category {
    /// (a) Long-sleeve dress: neck, two wrist cuffs, hem.
    LongSleeveDress,
    /// (b) Short-sleeve dress: neck, two short-sleeve hems, hem.
    ShortSleeveDress,
    /// (c) No-sleeve dress: neck, two armholes, hem.
    NoSleeveDress,
    /// (d) Long-sleeve upper: neck, two wrist cuffs, waist.
    LongSleeveUpper,
    /// (e) Short-sleeve upper: neck, two short-sleeve hems, waist.
    ShortSleeveUpper,
    /// (f) No-sleeve upper: neck, two armholes, waist.
    NoSleeveUpper,
    /// (g) Long pants: waist, two ankles.
    LongPants,
    /// (h) Short pants: waist, two thigh hems.
    ShortPants,
    /// (i) Skirt: waist, hem.
    Skirt,
}

impl Category {
    /// All nine, in the paper's order.
    pub const ALL: [Category; 9] = [
        Category::LongSleeveDress,
        Category::ShortSleeveDress,
        Category::NoSleeveDress,
        Category::LongSleeveUpper,
        Category::ShortSleeveUpper,
        Category::NoSleeveUpper,
        Category::LongPants,
        Category::ShortPants,
        Category::Skirt,
    ];

    /// The file and command-line name (kebab case, e.g. `long-sleeve-dress`): its name in
    /// [`Named::TABLE`].
    pub fn name(self) -> &'static str {
        Named::name(self)
    }
}

crate::names::named! {
    Category, "garment category", error = TemplateError {
        LongSleeveDress = "long-sleeve-dress": "(a) neck, two wrist cuffs, hem",
        ShortSleeveDress = "short-sleeve-dress": "(b) neck, two short-sleeve hems, hem",
        NoSleeveDress = "no-sleeve-dress": "(c) neck, two armholes, hem",
        LongSleeveUpper = "long-sleeve-upper": "(d) neck, two wrist cuffs, waist",
        ShortSleeveUpper = "short-sleeve-upper": "(e) neck, two short-sleeve hems, waist",
        NoSleeveUpper = "no-sleeve-upper": "(f) neck, two armholes, waist",
        LongPants = "long-pants": "(g) waist, two ankles",
        ShortPants = "short-pants": "(h) waist, two thigh hems",
        Skirt = "skirt": "(i) waist, hem",
    }
}
