//! The crate-level error: one variant per module error.

use crate::mesh::MeshError;

/// Result with the crate [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Any error of darts.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The mesh is invalid (see [`MeshError`]).
    #[error(transparent)]
    Mesh(#[from] MeshError),
    /// The ARAP problem is invalid (see [`crate::arap::ArapError`]).
    #[error(transparent)]
    Arap(#[from] crate::arap::ArapError),
    /// A closest-point or signed-distance query failed (see [`crate::query::QueryError`]).
    #[error(transparent)]
    Query(#[from] crate::query::QueryError),
    /// A camera, mask or distance field is invalid (see [`crate::camera::CameraError`]).
    #[error(transparent)]
    Camera(#[from] crate::camera::CameraError),
    /// A feature line or line loss is invalid (see [`crate::lines::LinesError`]).
    #[error(transparent)]
    Lines(#[from] crate::lines::LinesError),
    /// A rig, skin weights, pose, motion or animation export failed (see [`crate::anim::AnimError`]).
    #[error(transparent)]
    Anim(#[from] crate::anim::AnimError),
    /// A garment template could not be built or loaded (see [`crate::template::TemplateError`]).
    #[error(transparent)]
    Template(#[from] crate::template::TemplateError),
    /// A garment fit could not be set up or run (see [`crate::fit::FitError`]).
    #[error(transparent)]
    Fit(#[from] crate::fit::FitError),
    /// A cloth simulation could not be set up or stepped (see [`crate::sim::SimError`]).
    #[error(transparent)]
    Sim(#[from] crate::sim::SimError),
    /// A name is not one of an option's names (see [`crate::names::UnknownName`]).
    #[error(transparent)]
    Name(#[from] crate::names::UnknownName),
    /// A file could not be read, parsed or written (see [`crate::io::FileError`]).
    #[error(transparent)]
    File(#[from] crate::io::FileError),
    /// A learned plug-in could not be built, loaded, trained or run (see [`crate::nets::NetsError`]).
    #[cfg(feature = "nets")]
    #[error(transparent)]
    Nets(#[from] crate::nets::NetsError),
    /// The feature-line regressor could not be built, loaded, trained or run (see
    /// [`crate::nets::regress::RegressError`]).
    #[cfg(feature = "nets")]
    #[error(transparent)]
    Regress(#[from] crate::nets::regress::RegressError),
}
