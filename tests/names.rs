//! The names of option values (`darts::names`), as a specification: every option enum has one
//! table of names; its values display as their canonical (kebab-case) names and parse back from
//! them, with `_` for `-` as Python writes them; an unknown name is an error listing the valid
//! ones; and the command line offers exactly the table's names, with their help.

use std::fmt::{Debug, Display};
use std::str::FromStr;

use darts::arap::{Acceleration, AccelerationKind, ArapEnergy};
use darts::fit::{FitOptions, FitSettings, Solver, SolverKind};
use darts::mesh::MassKind;
use darts::names::{Named, UnknownName};
use darts::sim::MaterialName;
use darts::template::{Category, TemplateError};

/// What every table must satisfy: unique kebab-case names with help, each value displayed as its
/// name, each name (in either spelling) parsed to its value, an unknown name refused with every
/// valid name in the message.
fn check_table<T>()
where
    T: Named + FromStr + Display + Debug,
    T::Err: Display,
{
    let names: Vec<&str> = T::names().collect();
    assert!(!names.is_empty(), "{}: an empty table", T::WHAT);
    for (k, &(value, name, help)) in T::TABLE.iter().enumerate() {
        assert!(
            !names[..k].contains(&name),
            "{name} twice in the {} table",
            T::WHAT
        );
        assert!(
            T::TABLE[..k].iter().all(|&(v, ..)| v != value),
            "{value:?} twice in the {} table",
            T::WHAT
        );
        assert!(
            name.bytes()
                .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == b'-'),
            "{name}: canonical names are kebab case"
        );
        assert!(!help.is_empty(), "{name}: no help");
        assert_eq!((value.name(), value.help()), (name, help));
        assert_eq!(value.to_string(), name);
        let snake = name.replace('-', "_");
        for spelling in [name, snake.as_str()] {
            match spelling.parse::<T>() {
                Ok(v) => assert_eq!(v, value, "{spelling}"),
                Err(e) => panic!("{spelling}: {e}"),
            }
            assert_eq!(T::from_name(spelling), Ok(value));
        }
        // Names are case-sensitive, as the command line's.
        assert!(name.to_uppercase().parse::<T>().is_err(), "{name}");
    }
    let message = match "no-such-name".parse::<T>() {
        Ok(v) => panic!("an unknown name parsed to {v:?}"),
        Err(e) => e.to_string(),
    };
    let listed = format!("(expected one of {})", names.join(", "));
    assert!(
        message.starts_with(&format!("unknown {} \"no-such-name\"", T::WHAT))
            && message.ends_with(&listed),
        "{message}"
    );
}

#[test]
fn every_table_round_trips_through_display_and_from_str() {
    check_table::<ArapEnergy>();
    check_table::<AccelerationKind>();
    check_table::<MassKind>();
    check_table::<SolverKind>();
    check_table::<Category>();
    check_table::<MaterialName>();
}

#[test]
fn the_tables_hold_the_names_the_command_line_has_always_used() {
    let names = |n: Vec<&str>| n.join(" ");
    assert_eq!(
        names(ArapEnergy::names().collect()),
        "spokes-and-rims spokes"
    );
    assert_eq!(
        names(AccelerationKind::names().collect()),
        "none anderson lbfgs"
    );
    assert_eq!(names(MassKind::names().collect()), "voronoi barycentric");
    assert_eq!(names(SolverKind::names().collect()), "local-global lbfgs");
    assert_eq!(
        names(MaterialName::names().collect()),
        "cotton silk denim jersey"
    );
    assert_eq!(
        names(Category::names().collect()),
        "long-sleeve-dress short-sleeve-dress no-sleeve-dress long-sleeve-upper \
         short-sleeve-upper no-sleeve-upper long-pants short-pants skirt"
    );
    // The lists of all values, the file names and the serialized names are the table's.
    let table = |t: &[(Category, &str, &str)]| t.iter().map(|&(c, ..)| c).collect::<Vec<_>>();
    assert_eq!(table(Category::TABLE), Category::ALL);
    assert_eq!(
        MaterialName::TABLE
            .iter()
            .map(|&(m, ..)| m)
            .collect::<Vec<_>>(),
        MaterialName::ALL
    );
    for c in Category::ALL {
        assert_eq!(serde_json::to_value(c).unwrap(), c.name());
        assert_eq!(Category::name(c), Named::name(c));
    }
}

#[test]
fn an_unknown_name_is_a_typed_error_that_lists_the_valid_ones() {
    let e = "elements".parse::<ArapEnergy>().unwrap_err();
    assert_eq!(
        e.to_string(),
        r#"unknown ARAP energy "elements" (expected one of spokes-and-rims, spokes)"#
    );
    assert_eq!((e.what, e.given.as_str()), ("ARAP energy", "elements"));
    assert_eq!(e.expected, "spokes-and-rims, spokes");
    // A category is a template error (as it always was), wrapping the same message.
    match "kilt".parse::<Category>() {
        Err(TemplateError::UnknownCategory(e)) => assert!(e.expected.contains("skirt")),
        other => panic!("{other:?}"),
    }
    // The crate's error takes it too.
    let e: darts::Error = "tweed".parse::<MaterialName>().unwrap_err().into();
    assert!(
        e.to_string().starts_with(r#"unknown material "tweed""#),
        "{e}"
    );
    // A long name is cut in the message.
    let long = "x".repeat(1000);
    let e: UnknownName = long.parse::<MassKind>().unwrap_err();
    assert!(e.given.len() < 70 && e.to_string().len() < 150, "{e}");
}

#[test]
fn named_kinds_take_their_history() {
    for &(kind, ..) in AccelerationKind::TABLE {
        assert_eq!(kind.with_history(7).kind(), kind);
        assert!(Acceleration::from(kind).check().is_ok(), "{kind}");
    }
    assert_eq!(
        Acceleration::from(AccelerationKind::None),
        Acceleration::None
    );
    assert_eq!(
        Acceleration::from(AccelerationKind::Anderson),
        Acceleration::Anderson { window: 5 }
    );
    assert_eq!(
        Acceleration::from(AccelerationKind::Lbfgs),
        Acceleration::Lbfgs { memory: 3 }
    );
    for &(kind, ..) in SolverKind::TABLE {
        let solver = kind.with_history(4);
        assert_eq!((solver.kind(), solver.history()), (kind, 4));
    }
    assert_eq!(
        SolverKind::LocalGlobal.with_history(0),
        Solver::local_global(0)
    );
    assert_eq!(
        SolverKind::Lbfgs.with_history(0),
        Solver::Lbfgs { memory: 1 }
    );
}

#[test]
fn fit_settings_by_default_are_the_default_fit_options() {
    let debug = |o: &FitOptions| format!("{o:?}");
    assert_eq!(
        debug(&FitSettings::default().options()),
        debug(&FitOptions::default())
    );
    let rigid = FitSettings {
        rigid: true,
        handle_weight: Some(2.0),
        solver: SolverKind::Lbfgs,
        anderson: 8,
        ..FitSettings::default()
    }
    .options();
    assert_eq!(rigid.stretch, None);
    assert_eq!(rigid.handles, darts::fit::HandleMode::Soft(2.0));
    assert_eq!(rigid.solver, Solver::Lbfgs { memory: 8 });
    // What the settings do not name comes from the base options.
    let base = FitOptions {
        window: 3,
        ..FitOptions::default()
    };
    assert_eq!(FitSettings::default().apply(base).window, 3);
}

/// The built `darts` with `args`: whether it succeeded, and its stdout and stderr.
fn darts(args: &[&str]) -> (bool, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_darts"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("the darts binary runs");
    let text = String::from_utf8_lossy(&out.stdout) + String::from_utf8_lossy(&out.stderr);
    (out.status.success(), text.into_owned())
}

/// `command`'s `option` refuses what is not a name of `T` in the command line's spelling, with
/// the table's names in the message (clap's possible values, or the table's error).
fn check_refused<T: Named>(command: &[&str], option: &str) {
    let names = T::names().collect::<Vec<_>>().join(", ");
    let listed = [
        format!("[possible values: {names}]"),
        format!("(expected one of {names})"),
    ];
    let first = T::TABLE[0].1;
    for value in [
        "no-such-name".to_string(),
        first.to_uppercase(),
        format!("{first}_"),
    ] {
        let arg = format!("{option}={value}");
        let (ok, err) = darts(&[command, &[arg.as_str()]].concat());
        assert!(!ok, "{command:?} {arg} was accepted");
        assert!(
            err.contains(&format!("invalid value '{value}' for '{option} <"))
                && listed.iter().any(|l| err.contains(l)),
            "{command:?} {arg}: {err}"
        );
    }
}

/// `command`'s `option` offers exactly the names of `T`, which `--help` lists with their help.
fn check_option<T: Named>(command: &[&str], option: &str) {
    check_refused::<T>(command, option);
    let (ok, help) = darts(&[command, &["--help"]].concat());
    assert!(ok, "{help}");
    let section = &help[help.find(&format!("{option} <")).expect(option)..];
    let offered: Vec<&str> = section
        .lines()
        .skip_while(|l| !l.contains("Possible values:"))
        .skip(1)
        .map_while(|l| l.trim_start().strip_prefix("- "))
        .collect();
    let table: Vec<String> = T::TABLE
        .iter()
        .map(|(_, name, help)| format!("{name}: {help}"))
        .collect();
    let offered: Vec<String> = offered
        .iter()
        .map(|l| l.split_whitespace().collect::<Vec<_>>().join(" "))
        .collect();
    let table: Vec<String> = table
        .iter()
        .map(|l| l.split_whitespace().collect::<Vec<_>>().join(" "))
        .collect();
    assert_eq!(offered, table, "{command:?} --help");
}

#[test]
fn the_command_line_offers_exactly_the_tables_names() {
    check_option::<ArapEnergy>(&["deform"], "--energy");
    check_option::<MassKind>(&["laplacian"], "--mass-kind");
    check_option::<SolverKind>(&["fit"], "--solver");
    // Materials and categories are parsed by the table's `FromStr`.
    check_refused::<MaterialName>(&["simulate"], "--material");
    check_refused::<MaterialName>(&["animate"], "--material");
    let (ok, err) = darts(&[
        "fit",
        "--category",
        "kilt",
        "--lines",
        "x.json",
        "-o",
        "out",
    ]);
    let names: Vec<&str> = Category::names().collect();
    assert!(
        !ok && err.contains(&format!("(expected one of {})", names.join(", "))),
        "{err}"
    );
}

#[test]
fn the_fit_settings_are_the_options_of_darts_fit() {
    let (ok, help) = darts(&["fit", "--help"]);
    assert!(ok, "{help}");
    for name in FitSettings::NAMES {
        let option = format!("--{}", name.replace('_', "-"));
        assert!(
            help.contains(&format!("{option} ")) || help.contains(&format!("{option}\n")),
            "{option}"
        );
    }
}
