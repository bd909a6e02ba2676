//! Errors of template construction and loading.

use crate::io::FileError;
use crate::mesh::MeshError;
use crate::names::UnknownName;

/// Why a template could not be built, loaded or used.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TemplateError {
    /// The category name is not one of the nine (the error lists them).
    #[error(transparent)]
    UnknownCategory(#[from] UnknownName),
    /// A face of a surface that must be a quad mesh has another corner count.
    #[error("{what}: face {face} has {corners} corners; templates are cut from quad meshes")]
    NotQuads {
        /// Which surface.
        what: String,
        /// The face index.
        face: usize,
        /// Its corner count.
        corners: usize,
    },
    /// The spec names a joint, line, part or template that it does not define.
    #[error("spec: {kind} {:?} is not defined", crate::names::shortened(name))]
    Undefined {
        /// What kind of thing (joint, line, part, ...).
        kind: &'static str,
        /// Its name.
        name: String,
    },
    /// No closed edge loop of the surface runs around the line's axis near its point.
    #[error(
        "line {:?}: no closed edge loop around the axis near the landmark ({detail})",
        crate::names::shortened(line)
    )]
    NoLoop {
        /// The line name.
        line: String,
        /// What was tried.
        detail: String,
    },
    /// The cut region is not bounded by exactly the requested lines.
    #[error(
        "template {}: {}",
        crate::names::shortened(template),
        crate::names::shortened_in(detail)
    )]
    BadRegion {
        /// The category.
        template: String,
        /// What is wrong.
        detail: String,
    },
    /// A stored template is inconsistent (lines not on the boundary, ids out of range, ...).
    #[error("{path}: {}", crate::names::shortened_in(detail))]
    Inconsistent {
        /// The file.
        path: String,
        /// What is wrong.
        detail: String,
    },
    /// Any other invalid input, described.
    #[error("{}", crate::names::shortened_in(.0))]
    Invalid(String),
    /// The template mesh failed validation.
    #[error(transparent)]
    Mesh(#[from] MeshError),
    /// A file could not be read or written.
    #[error(transparent)]
    File(#[from] FileError),
}
