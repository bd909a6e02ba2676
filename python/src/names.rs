//! The library's name tables ([`darts::names`]) in Python: option names parsed as the command
//! line parses them (`-` and `_` alike, an unknown name a `ValueError` listing the valid ones),
//! the lists of names the package shows, and the bundled data folder.

use std::path::PathBuf;
use std::str::FromStr;

use darts::names::{Named, UnknownName};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// `name` as a `T`; an unknown name is a `ValueError` whose message lists the valid names.
pub fn parse<T: FromStr<Err = UnknownName>>(name: &str) -> PyResult<T> {
    name.parse()
        .map_err(|e: UnknownName| PyValueError::new_err(e.to_string()))
}

/// `#[pyfunction]`s returning the canonical names of a table, in its order.
macro_rules! name_lists {
    ($($(#[$doc:meta])* $function:ident: $table:ty;)+) => {
        $(
            $(#[$doc])*
            #[pyfunction]
            pub fn $function() -> Vec<&'static str> {
                <$table as Named>::names().collect()
            }
        )+
    };
}

name_lists! {
    /// The nine garment categories (`darts.CATEGORIES`), in the paper's order.
    categories: darts::template::Category;
    /// The cloth material presets (`darts.MATERIALS`).
    materials: darts::sim::MaterialName;
    /// The ARAP energies.
    energies: darts::arap::ArapEnergy;
    /// The mass matrix types.
    mass_kinds: darts::mesh::MassKind;
    /// The ARAP accelerations.
    accelerations: darts::arap::AccelerationKind;
    /// The fit solvers.
    solvers: darts::fit::SolverKind;
}

/// The bundled data folder for a package whose own copy is `installed`
/// ([`darts::io::bundled::data_dir`]: `$DARTS_DATA`, the copy, the source tree).
#[pyfunction]
pub fn data_dir(installed: PathBuf) -> PathBuf {
    darts::io::bundled::data_dir(&installed)
}
