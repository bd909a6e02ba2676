//! The names of option values: one table per enum says how the command line and Python spell
//! each value, with one line of help, and gives the enum its parsing and display.
//!
//! An enum gets its table from the crate's `names::named!` macro, which
//! implements [`Named`], [`std::str::FromStr`] and [`std::fmt::Display`] from the one list:
//! - `Display` writes the canonical name (kebab case, the command line's spelling);
//! - `FromStr` accepts a name with `_` and `-` interchangeable (the command line's
//!   `spokes-and-rims` and Python's `spokes_and_rims`), case-sensitive, and otherwise fails with
//!   [`UnknownName`], whose message lists the valid names.
//!
//! ```
//! use darts::arap::ArapEnergy;
//! use darts::names::Named;
//! assert_eq!("spokes_and_rims".parse::<ArapEnergy>().unwrap(), ArapEnergy::SpokesAndRims);
//! assert_eq!(ArapEnergy::SpokesAndRims.to_string(), "spokes-and-rims");
//! assert_eq!(ArapEnergy::names().collect::<Vec<_>>(), ["spokes-and-rims", "spokes"]);
//! let e = "elements".parse::<ArapEnergy>().unwrap_err();
//! assert_eq!(e.to_string(), r#"unknown ARAP energy "elements" (expected one of spokes-and-rims, spokes)"#);
//! ```

/// An enum whose values have names: a table of every value, its canonical name and a line of
/// help. Implement it with the crate's `names::named!` macro, which also derives `FromStr` and
/// `Display` from the table and checks at compile time that the table lists every value.
pub trait Named: Copy + PartialEq + Sized + 'static {
    /// What the values are, for messages (e.g. `"ARAP energy"`).
    const WHAT: &'static str;

    /// Every value with its canonical name (kebab case) and one line of help, in the order the
    /// command line's `--help` lists them.
    const TABLE: &'static [(Self, &'static str, &'static str)];

    /// The canonical name of `self`.
    fn name(self) -> &'static str;

    /// The line of help of `self` (empty for a value missing from a hand-written table).
    fn help(self) -> &'static str {
        Self::TABLE
            .iter()
            .find(|(v, ..)| *v == self)
            .map_or("", |&(_, _, help)| help)
    }

    /// The canonical names, in the table's order.
    fn names() -> impl Iterator<Item = &'static str> {
        Self::TABLE.iter().map(|&(_, name, _)| name)
    }

    /// The value named `given`, `_` and `-` being the same letter.
    ///
    /// # Errors
    ///
    /// [`UnknownName`] when no value has that name; its message lists the valid names.
    fn from_name(given: &str) -> Result<Self, UnknownName> {
        Self::TABLE
            .iter()
            .find(|&&(_, name, _)| same_name(name, given))
            .map(|&(v, ..)| v)
            .ok_or_else(|| UnknownName::new(Self::WHAT, given, Self::names()))
    }
}

/// Whether `a` and `b` are the same name, `_` and `-` being the same letter.
fn same_name(a: &str, b: &str) -> bool {
    let dash = |c: u8| if c == b'_' { b'-' } else { c };
    a.len() == b.len() && a.bytes().zip(b.bytes()).all(|(x, y)| dash(x) == dash(y))
}

/// The longest given name an [`UnknownName`] repeats, in characters (a longer one is cut).
const GIVEN_CHARS: usize = 60;

/// `given` as a message repeats it: cut to its first 60 characters, then `...`, when longer (a
/// name read from a file or typed may be megabytes long).
pub fn shortened(given: &str) -> String {
    match given.char_indices().nth(GIVEN_CHARS) {
        Some((cut, _)) => format!("{}...", &given[..cut]),
        None => given.to_string(),
    }
}

/// The longest run without white space that [`shortened_in`] keeps, in characters.
const RUN_CHARS: usize = 120;

/// The longest message [`shortened_in`] gives, in bytes (a last guard).
const MESSAGE_BYTES: usize = 4096;

/// `message` (an error's text that may repeat names or values read from a file: a tensor name, a
/// JSON key, a string value) with every long part cut: a quoted part (`"..."` or `` `...` ``)
/// longer than 60 characters cut as [`shortened`] cuts a name, a run of over 120 characters
/// without white space cut to 120 and `...`, and the whole to at most 4096 bytes; a short message
/// as it is. Linear in the message's length.
pub fn shortened_in(message: &str) -> String {
    if message.len() <= GIVEN_CHARS {
        return message.to_string();
    }
    let mut out = String::with_capacity(message.len().min(MESSAGE_BYTES));
    // The open quote, and how many characters of the quoted part were kept.
    let mut quote: Option<(char, usize)> = None;
    let mut escaped = false;
    let mut run = 0usize;
    for c in message.chars() {
        if out.len() > MESSAGE_BYTES {
            out.push_str(&format!("... ({} bytes in all)", message.len()));
            return out;
        }
        run = if c.is_whitespace() { 0 } else { run + 1 };
        match quote {
            Some((q, kept)) => {
                let closes = !escaped && c == q;
                escaped = !escaped && c == '\\' && q == '"';
                if closes {
                    if kept > GIVEN_CHARS {
                        out.push_str("...");
                    }
                    out.push(c);
                    quote = None;
                    // The quoted part is cut already: what follows starts a new run.
                    run = 0;
                } else {
                    if kept < GIVEN_CHARS && run <= RUN_CHARS {
                        out.push(c);
                    }
                    quote = Some((q, kept + 1));
                }
            }
            None => {
                if c == '"' || c == '`' {
                    quote = Some((c, 0));
                    escaped = false;
                }
                if run <= RUN_CHARS {
                    out.push(c);
                } else if run == RUN_CHARS + 1 {
                    out.push_str("...");
                }
            }
        }
    }
    if quote.is_some_and(|(_, kept)| kept > GIVEN_CHARS) {
        out.push_str("...");
    }
    out
}

/// A name that is not one of an enum's names.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
#[error("unknown {what} {given:?} (expected one of {expected})")]
pub struct UnknownName {
    /// What the names name (e.g. `"ARAP energy"`).
    pub what: &'static str,
    /// The name given, cut to 60 characters (then ending in `...`).
    pub given: String,
    /// The valid names, comma-separated.
    pub expected: String,
}

impl UnknownName {
    /// `given` is no name of `what`, whose names are `expected`.
    pub fn new<'a>(
        what: &'static str,
        given: &str,
        expected: impl IntoIterator<Item = &'a str>,
    ) -> Self {
        Self {
            what,
            given: shortened(given),
            expected: expected.into_iter().collect::<Vec<_>>().join(", "),
        }
    }
}

/// Implements [`Named`], `FromStr` (error [`UnknownName`], or a type converting from it) and
/// `Display` for a fieldless enum from one table:
///
/// ```ignore
/// crate::names::named! {
///     ArapEnergy, "ARAP energy" {
///         SpokesAndRims = "spokes-and-rims": "libigl's default: ...",
///         Spokes = "spokes": "Sorkine & Alexa 2007: ...",
///     }
/// }
/// // With another error type for `FromStr` (it must implement `From<UnknownName>`):
/// crate::names::named! { Category, "garment category", error = TemplateError { ... } }
/// ```
///
/// The generated [`Named::name`] is an exhaustive `match`, so a value missing from the table does
/// not compile.
macro_rules! named {
    ($ty:ident, $what:literal { $($value:ident = $name:literal : $help:literal),+ $(,)? }) => {
        $crate::names::named!($ty, $what, error = $crate::names::UnknownName {
            $($value = $name : $help),+
        });
    };
    ($ty:ident, $what:literal, error = $err:ty {
        $($value:ident = $name:literal : $help:literal),+ $(,)?
    }) => {
        impl $crate::names::Named for $ty {
            const WHAT: &'static str = $what;
            const TABLE: &'static [(Self, &'static str, &'static str)] =
                &[$(($ty::$value, $name, $help)),+];

            fn name(self) -> &'static str {
                match self {
                    $($ty::$value => $name),+
                }
            }
        }

        impl ::std::fmt::Display for $ty {
            fn fmt(&self, f: &mut ::std::fmt::Formatter<'_>) -> ::std::fmt::Result {
                f.write_str($crate::names::Named::name(*self))
            }
        }

        impl ::std::str::FromStr for $ty {
            type Err = $err;

            fn from_str(s: &str) -> ::std::result::Result<Self, $err> {
                <Self as $crate::names::Named>::from_name(s).map_err(<$err>::from)
            }
        }
    };
}

pub(crate) use named;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dashes_and_underscores_are_one_letter() {
        assert!(same_name("spokes-and-rims", "spokes_and_rims"));
        assert!(same_name("local-global", "local-global"));
        assert!(!same_name("spokes", "spoke"));
        assert!(!same_name("spokes", "Spokes"));
    }

    #[test]
    fn long_parts_of_a_message_are_cut() {
        let short =
            "tensor `a.b` has shape [1, 2], the network expects [2, 1] (a message of some length)";
        assert_eq!(shortened_in(short), short);
        let name = "n".repeat(100_000);
        let cut = format!("{}...", "n".repeat(60));
        assert_eq!(
            shortened_in(&format!("tensor `{name}` is not part of the network")),
            format!("tensor `{cut}` is not part of the network")
        );
        assert_eq!(
            shortened_in(&format!("unknown field \"{name}\", expected one of a, b")),
            format!("unknown field \"{cut}\", expected one of a, b")
        );
        // An escaped quote does not end the quoted part.
        let escaped = format!("name \"\\\"{name}\" here");
        assert!(
            shortened_in(&escaped).ends_with("...\" here"),
            "{}",
            shortened_in(&escaped)
        );
        // A long run without white space, and a long message of short words.
        let m = shortened_in(&format!("entry {name} is short"));
        assert_eq!(m, format!("entry {}... is short", "n".repeat(120)));
        let words = "ab ".repeat(100_000);
        let m = shortened_in(&words);
        assert!(
            m.len() < 4200 && m.ends_with("(300000 bytes in all)"),
            "{}",
            m.len()
        );
    }

    #[test]
    fn a_long_name_is_cut_on_a_character() {
        let long = "é".repeat(100);
        let e = UnknownName::new("thing", &long, ["a", "b"]);
        assert_eq!(e.given, format!("{}...", "é".repeat(60)));
        assert_eq!(e.expected, "a, b");
    }
}
