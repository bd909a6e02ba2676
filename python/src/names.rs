//! The library's name tables ([`darts::names`]) in Python: option names parsed as the command
//! line parses them (`-` and `_` alike, an unknown name a `ValueError` listing the valid ones).

use std::str::FromStr;

use darts::names::UnknownName;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// `name` as a `T`; an unknown name is a `ValueError` whose message lists the valid names.
pub fn parse<T: FromStr<Err = UnknownName>>(name: &str) -> PyResult<T> {
    name.parse()
        .map_err(|e: UnknownName| PyValueError::new_err(e.to_string()))
}
