//! ARCHITECTURE.md's layer tables are the code's: every module of `src/` (and every part of
//! `src/nets/`) has a row, imports exactly the modules its row's "uses" column lists, and each of
//! those sits in a lower layer, so no module imports from its own layer or above and there is no
//! import cycle between modules.
//!
//! A module's imports are the `crate::NAME` paths in its files outside their `#[cfg(test)]`
//! sections (unit tests may read fixtures through any module) and outside comments;
//! `crate::Result` and `crate::Error` (the crate-wide error that wraps every module's) do not
//! count. Inside `nets` the parts are `crate::nets::NAME`.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// One row of a layer table.
#[derive(Debug)]
struct Row {
    layer: u32,
    uses: BTreeSet<String>,
}

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The rows of the table whose module names start with `prefix` (`""` for the top level:
/// names without `::`), from ARCHITECTURE.md: `| layer | `module` | holds | uses |`.
fn table(prefix: &str) -> BTreeMap<String, Row> {
    let text = std::fs::read_to_string(root().join("ARCHITECTURE.md")).expect("ARCHITECTURE.md");
    let mut rows = BTreeMap::new();
    for line in text.lines() {
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        // A row is `| layer | `name` ... | holds | uses |`: six cells with the empty ends.
        if cells.len() != 6 {
            continue;
        }
        let Ok(layer) = cells[1].parse::<u32>() else {
            continue;
        };
        let Some(name) = cells[2]
            .strip_prefix('`')
            .and_then(|c| c.split('`').next())
            .map(str::to_string)
        else {
            continue;
        };
        let wanted = if prefix.is_empty() {
            !name.contains("::")
        } else {
            name.starts_with(prefix)
        };
        if !wanted {
            continue;
        }
        let short = name.trim_start_matches(prefix).to_string();
        let uses = cells[4]
            .split(',')
            .map(|u| {
                u.trim()
                    .trim_matches('`')
                    .trim_start_matches(prefix)
                    .to_string()
            })
            .filter(|u| !u.is_empty() && u != "-")
            .collect();
        assert!(
            rows.insert(short, Row { layer, uses }).is_none(),
            "ARCHITECTURE.md lists `{name}` twice"
        );
    }
    rows
}

/// Every `.rs` file at or below `path` (a file or a folder).
fn rust_files(path: &Path) -> Vec<PathBuf> {
    if path.is_file() {
        return vec![path.to_path_buf()];
    }
    let mut out = Vec::new();
    let mut stack = vec![path.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).expect("source folder").flatten() {
            let p = entry.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|e| e == "rs") {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

/// A file's code outside its unit tests and comments.
fn code(file: &Path) -> String {
    if file.file_name().is_some_and(|n| n == "tests.rs") {
        return String::new();
    }
    let text = std::fs::read_to_string(file).expect("source file");
    let body = text.split("\n#[cfg(test)]").next().unwrap_or_default();
    body.lines()
        .map(|l| l.split("//").next().unwrap_or_default())
        .collect::<Vec<_>>()
        .join("\n")
}

/// The names `NAME` of every `{path}::NAME` in `files` (lower-case names only: modules).
fn imports(files: &[PathBuf], path: &str) -> BTreeSet<String> {
    let needle = format!("{path}::");
    let mut out = BTreeSet::new();
    for f in files {
        let code = code(f);
        for (at, _) in code.match_indices(&needle) {
            let rest = &code[at + needle.len()..];
            let name: String = rest
                .chars()
                .take_while(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || *c == '_')
                .collect();
            if !name.is_empty() {
                out.insert(name);
            }
        }
    }
    out
}

/// The modules of the folder `dir` (files and sub-folders), without `skip`.
fn modules(dir: &Path, skip: &[&str]) -> BTreeSet<String> {
    std::fs::read_dir(dir)
        .expect("source folder")
        .flatten()
        .filter_map(|e| {
            let p = e.path();
            let name = p.file_stem()?.to_str()?.to_string();
            (p.is_dir() || p.extension().is_some_and(|x| x == "rs")).then_some(name)
        })
        .filter(|n| !skip.contains(&n.as_str()))
        .collect()
}

/// Checks the table `rows` against the modules of `dir` and their imports of `path::NAME`.
fn check_layers(rows: &BTreeMap<String, Row>, dir: &Path, path: &str, skip: &[&str]) {
    let found = modules(dir, skip);
    let listed: BTreeSet<String> = rows.keys().cloned().collect();
    assert_eq!(
        found,
        listed,
        "the modules of {} and the rows of ARCHITECTURE.md's table",
        dir.display()
    );
    for (name, row) in rows {
        let file = dir.join(format!("{name}.rs"));
        let files = rust_files(&if file.is_file() { file } else { dir.join(name) });
        let mut used = imports(&files, path);
        used.remove(name);
        let used: BTreeSet<String> = used.into_iter().filter(|u| rows.contains_key(u)).collect();
        assert_eq!(
            used, row.uses,
            "`{name}` imports {used:?}; ARCHITECTURE.md says it uses {:?}",
            row.uses
        );
        for u in &row.uses {
            let under = rows
                .get(u)
                .unwrap_or_else(|| panic!("`{name}` uses `{u}`, which has no row"));
            assert!(
                under.layer < row.layer,
                "`{name}` (layer {}) uses `{u}` of layer {}: not a lower layer",
                row.layer,
                under.layer
            );
        }
    }
}

#[test]
fn every_module_imports_only_what_its_row_lists_and_only_from_lower_layers() {
    let rows = table("");
    // The binary's command line, the crate root and the crate-wide error sit above every layer.
    check_layers(
        &rows,
        &root().join("src"),
        "crate",
        &["cli", "lib", "main", "error"],
    );
}

#[test]
fn every_part_of_nets_imports_only_what_its_row_lists_and_only_from_lower_layers() {
    let rows = table("nets::");
    check_layers(
        &rows,
        &root().join("src/nets"),
        "crate::nets",
        &["mod", "error"],
    );
}

#[test]
fn the_table_reader_sees_a_violation() {
    // A table that puts `mesh` below `linalg` must fail the check: the test can fail.
    let mut rows = table("");
    rows.get_mut("mesh").expect("mesh row").layer = 0;
    let caught = std::panic::catch_unwind(|| {
        check_layers(
            &rows,
            &root().join("src"),
            "crate",
            &["cli", "lib", "main", "error"],
        )
    });
    assert!(caught.is_err(), "a module above its user was not caught");
}
