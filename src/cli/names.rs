//! Options whose values are named by a library table ([`darts::names::Named`]): the table's
//! names are the option's possible values, listed with their help by `--help`.

use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
use darts::names::Named;

/// A value parser accepting exactly the canonical names of `T` (the table's, in its order).
pub fn named<T>() -> impl TypedValueParser<Value = T>
where
    T: Named + std::str::FromStr + Send + Sync,
    T::Err: std::error::Error + Send + Sync + 'static,
{
    let values = T::TABLE
        .iter()
        .map(|&(_, name, help)| PossibleValue::new(name).help(help));
    PossibleValuesParser::new(values).try_map(|name| name.parse::<T>())
}
