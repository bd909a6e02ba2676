//! The declarative template spec (`data/templates/spec.json`): which body, which landmarks, where
//! the 13 feature lines sit, and which lines bound each of the nine templates.
//!
//! Nothing in the spec is a coordinate: joints are centres of the interfaces between labelled body
//! parts, lines are placed at a fraction of the way between two joints, perpendicular to the segment
//! joining them, and snapped to the closest edge loop of the surface.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::{Category, TemplateError};
use crate::io::FileError;

/// The whole spec.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Spec {
    /// The body quad mesh (OBJ), relative to the spec file.
    pub body: PathBuf,
    /// Per-vertex part labels of the body (`{"parts": [...], "labels": [...]}`), relative to the spec.
    pub parts: PathBuf,
    /// The skirt proxy quad mesh, for garments that cover both legs at once.
    pub skirt_proxy: PathBuf,
    /// Quad subdivisions applied to the skirt proxy (each doubles its resolution).
    pub proxy_subdivisions: usize,
    /// Outward offset of body-derived template vertices along the body's angle-weighted vertex
    /// normals, in body units (decimetres for the bundled body).
    pub offset: f64,
    /// Two joints whose difference points to the body's left (from the second to the first).
    pub left: [String; 2],
    /// Two joints whose difference points up (from the second to the first).
    pub up: [String; 2],
    /// Landmarks.
    pub joints: Vec<JointSpec>,
    /// The feature lines.
    pub lines: Vec<LineSpec>,
    /// The templates.
    pub templates: Vec<TemplateSpec>,
}

/// A landmark point.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum JointSpec {
    /// The centroid of the vertices on the interface between parts `parts` and parts `others` (the
    /// vertices of either side having a quad-edge neighbour on the other side).
    Interface {
        /// The joint's name.
        name: String,
        /// Part names on one side.
        parts: Vec<String>,
        /// Part names on the other side.
        others: Vec<String>,
    },
    /// The mean of other joints.
    Mean {
        /// The joint's name.
        name: String,
        /// The joints averaged.
        of: Vec<String>,
    },
}

impl JointSpec {
    /// The joint's name.
    pub fn name(&self) -> &str {
        match self {
            JointSpec::Interface { name, .. } | JointSpec::Mean { name, .. } => name,
        }
    }
}

/// Which surface a line lies on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Surface {
    /// The body.
    Body,
    /// The (subdivided) skirt proxy.
    SkirtProxy,
}

/// A feature line: the edge loop of `surface` closest to the plane through
/// `lerp(from, to, at)` perpendicular to `to - from`.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LineSpec {
    /// The line's name.
    pub name: String,
    /// What the line is (one sentence).
    pub doc: String,
    /// The surface the loop lies on.
    pub surface: Surface,
    /// The joint the axis starts at.
    pub from: String,
    /// The joint the axis points to.
    pub to: String,
    /// Where along the axis the plane sits (0 at `from`, 1 at `to`).
    pub at: f64,
}

/// A direction in the body frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Direction {
    /// The body's left.
    Left,
    /// The body's right.
    Right,
    /// Up.
    Up,
    /// Down.
    Down,
    /// Where the body faces.
    Forward,
    /// Behind the body.
    Back,
}

/// A point a seam passes through.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Waypoint {
    /// The vertex of a line (a template line or any body line whose vertices the template holds)
    /// furthest in a direction.
    Extreme {
        /// The line.
        line: String,
        /// The direction.
        direction: Direction,
    },
    /// The lowest template vertex between the legs (in the sagittal plane through `joint`).
    Crotch {
        /// A joint in the sagittal plane (e.g. the hip centre).
        joint: String,
    },
}

/// A seam: a vertex path on the template through its waypoints, staying close to the plane that
/// contains each pair of consecutive waypoints and is as perpendicular to the body's forward axis as
/// possible (so seams split garments into front and back panels), or an existing line (a closed
/// seam such as an armhole where a sleeve is set in).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SeamSpec {
    /// The seam's name.
    pub name: String,
    /// Waypoints of an open seam.
    #[serde(default)]
    pub through: Vec<Waypoint>,
    /// A line whose loop is the (closed) seam.
    #[serde(default)]
    pub along: Option<String>,
}

/// One template.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TemplateSpec {
    /// The category.
    pub category: Category,
    /// Lines that cut the body part of the template (empty: no body part).
    pub body_cuts: Vec<String>,
    /// The joint whose nearest body vertex seeds the body part.
    #[serde(default)]
    pub seed: Option<String>,
    /// Attach the skirt (proxy from its top down to this hem line, bridged to the body's waist line).
    #[serde(default)]
    pub skirt: Option<SkirtSpec>,
    /// The lines that must be exactly the template's boundary loops (`F_g`).
    pub lines: Vec<String>,
    /// Seams.
    pub seams: Vec<SeamSpec>,
}

/// How a skirt is attached.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SkirtSpec {
    /// The body line the skirt hangs from.
    pub waist: String,
    /// The proxy line the skirt ends at.
    pub hem: String,
}

impl Spec {
    /// Reads a spec from JSON. Relative paths inside it are resolved against the file's folder.
    ///
    /// # Errors
    ///
    /// [`TemplateError::File`] when the file cannot be read or is not a spec,
    /// [`TemplateError::Invalid`] for an `offset` that is negative or not finite.
    pub fn from_file(path: &Path) -> Result<Self, TemplateError> {
        let text = std::fs::read_to_string(path).map_err(|e| FileError::io(path, e))?;
        let mut spec: Spec = serde_json::from_str(&text)
            .map_err(|e| FileError::parse(path, e.line(), e.to_string()))?;
        let dir = path.parent().unwrap_or(Path::new("."));
        for p in [&mut spec.body, &mut spec.parts, &mut spec.skirt_proxy] {
            if p.is_relative() {
                *p = dir.join(&*p);
            }
        }
        if !(spec.offset.is_finite() && spec.offset >= 0.0) {
            return Err(TemplateError::Invalid(format!(
                "spec: offset must be finite and >= 0, got {}",
                spec.offset
            )));
        }
        Ok(spec)
    }
}
