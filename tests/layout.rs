//! The floor plan holds (issue #14): no source file grows past what one
//! reader takes in at once, and the optimizer core (surrogates, acquisition,
//! optimizer, space, SLSQP, designs, durable writes) never reaches into the
//! shell (scenario files, objectives, simulators, figures, the run
//! machinery, the study, the command line, the Python module), so that it
//! builds and is read without them.

use std::fs;
use std::path::{Path, PathBuf};

/// The most lines a source file under `src/` or `sys/` may have.
const MAX_LINES: usize = 600;

/// The core: top-level modules of the crate (a file `NAME.rs` or a folder
/// `NAME/`).
const CORE: &[&str] = &[
    "optimizer",
    "acquisition",
    "surrogate",
    "space",
    "optim",
    "design",
    "durable",
];

/// The shell: top-level modules the core must not name.
const SHELL: &[&str] = &[
    "scenario",
    "objective",
    "sim",
    "plot",
    "experiment",
    "study",
    "cli",
    "python",
];

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Every `.rs` file under `dir`, in path order, skipping build outputs.
fn rust_files(dir: &Path) -> Vec<PathBuf> {
    let mut files = Vec::new();
    let mut entries: Vec<PathBuf> = fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|entry| entry.expect("a directory entry").path())
        .collect();
    entries.sort();
    for path in entries {
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
        if path.is_dir() {
            if name != "target" && !name.starts_with('.') {
                files.extend(rust_files(&path));
            }
        } else if name.ends_with(".rs") {
            files.push(path);
        }
    }
    files
}

fn relative(path: &Path) -> String {
    path.strip_prefix(root())
        .unwrap_or(path)
        .display()
        .to_string()
}

#[test]
fn no_source_file_is_longer_than_600_lines() {
    let mut files = rust_files(&root().join("src"));
    files.extend(rust_files(&root().join("sys")));
    assert!(
        files.iter().any(|f| f.ends_with("src/lib.rs")),
        "the walk found the crate's own files: {} files",
        files.len()
    );
    let long: Vec<String> = files
        .iter()
        .filter_map(|f| {
            let text = fs::read_to_string(f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
            let lines = text.lines().count();
            (lines > MAX_LINES).then(|| format!("{} ({lines} lines)", relative(f)))
        })
        .collect();
    assert!(
        long.is_empty(),
        "split these along their concepts (at most {MAX_LINES} lines each): {}",
        long.join(", ")
    );
}

/// The module path of a file under `src/`: `src/a/b.rs` and `src/a/b/mod.rs`
/// are `[a, b]`.
fn module_path(file: &Path) -> Vec<String> {
    let inside = file
        .strip_prefix(root().join("src"))
        .expect("a file under src/");
    let mut path: Vec<String> = inside
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    let last = path.pop().unwrap_or_default();
    let stem = last.trim_end_matches(".rs");
    if stem != "mod" {
        path.push(stem.to_owned());
    }
    path
}

/// The source text without `//` comments (doc comments may link to the
/// shell; only code may not use it).
fn code(text: &str) -> String {
    text.lines()
        .map(|line| line.split("//").next().unwrap_or(""))
        .collect::<Vec<_>>()
        .join("\n")
}

/// The leading identifier of `text`.
fn ident(text: &str) -> &str {
    let end = text
        .find(|c: char| !(c.is_alphanumeric() || c == '_'))
        .unwrap_or(text.len());
    &text[..end]
}

/// The first names of the paths a `crate::`, or a `super::` chain climbing
/// to the crate root, names in `text` (the code of the file whose module
/// path is `module`): `crate::a::b` names `a`, `crate::{a::b, c}` names `a`
/// and `c`; `super::x` in module `[m]` names `x`.
fn top_level_names(text: &str, module: &[String]) -> Vec<String> {
    let mut names = Vec::new();
    let bytes = text.as_bytes();
    let mut i = 0;
    while i < text.len() {
        let rest = &text[i..];
        let preceded = i > 0 && {
            let c = bytes[i - 1] as char;
            c.is_alphanumeric() || c == '_' || c == ':'
        };
        let (after, at_root) = if rest.starts_with("crate::") && !preceded {
            (&rest["crate::".len()..], true)
        } else if rest.starts_with("super::") && !preceded {
            let mut after = rest;
            let mut climbs = 0;
            while let Some(next) = after.strip_prefix("super::") {
                after = next;
                climbs += 1;
            }
            (after, climbs >= module.len())
        } else {
            i += rest.chars().next().map_or(1, char::len_utf8);
            continue;
        };
        if at_root {
            if let Some(group) = after.strip_prefix('{') {
                let mut depth = 0;
                let mut start = 0;
                for (j, c) in group.char_indices() {
                    match c {
                        '{' => depth += 1,
                        '}' if depth == 0 => {
                            names.push(ident(group[start..j].trim()).to_owned());
                            break;
                        }
                        '}' => depth -= 1,
                        ',' if depth == 0 => {
                            names.push(ident(group[start..j].trim()).to_owned());
                            start = j + 1;
                        }
                        _ => {}
                    }
                }
            } else {
                names.push(ident(after).to_owned());
            }
        }
        i = text.len() - after.len();
    }
    names.retain(|n| !n.is_empty());
    names
}

/// Every use of the shell in the core, as `file: crate::NAME`.
fn core_uses_of_the_shell() -> (usize, Vec<String>) {
    let src = root().join("src");
    let mut files = Vec::new();
    for name in CORE {
        let file = src.join(format!("{name}.rs"));
        if file.exists() {
            files.push(file);
        }
        let folder = src.join(name);
        if folder.is_dir() {
            files.extend(rust_files(&folder));
        }
    }
    let mut found = Vec::new();
    for file in &files {
        let text = fs::read_to_string(file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
        for name in top_level_names(&code(&text), &module_path(file)) {
            if SHELL.contains(&name.as_str()) {
                found.push(format!("{}: crate::{name}", relative(file)));
            }
        }
    }
    (files.len(), found)
}

#[test]
fn the_core_imports_nothing_from_the_shell() {
    let (scanned, found) = core_uses_of_the_shell();
    // Every core module exists as a file or a folder, so the scan covers it.
    for name in CORE {
        let src = root().join("src");
        assert!(
            src.join(format!("{name}.rs")).exists() || src.join(name).is_dir(),
            "core module {name} not found under src/"
        );
    }
    assert!(scanned >= CORE.len(), "{scanned} files scanned");
    assert!(
        found.is_empty(),
        "the core depends on the shell: {}",
        found.join(", ")
    );
}

/// The scanner itself, on text written out by hand: it finds the shell
/// through `crate::`, brace groups and `super::` chains that climb to the
/// root, and nothing in comments or inside the core.
#[test]
fn the_shell_scanner_finds_what_it_should() {
    let module = |path: &str| -> Vec<String> { path.split('/').map(str::to_owned).collect() };
    let names = |text: &str, m: &str| top_level_names(&code(text), &module(m));
    assert_eq!(
        names("use crate::scenario::Scenario;", "optimizer"),
        ["scenario"]
    );
    assert_eq!(
        names(
            "use crate::{space::Space, objective::{Objective, Trial}};",
            "optimizer"
        ),
        ["space", "objective"]
    );
    assert_eq!(
        names("let x = crate::sim::pendulum::run_many(&s, &j);", "optim"),
        ["sim"]
    );
    // From surrogate/vhgp (depth 2): one `super` stays in surrogate, two
    // climb to the root.
    assert!(names("use super::fit::Evidence;", "surrogate/vhgp").is_empty());
    assert_eq!(
        names("use super::super::plot::Figure;", "surrogate/vhgp"),
        ["plot"]
    );
    assert_eq!(names("use super::experiment;", "space"), ["experiment"]);
    assert!(names("/// See [`crate::experiment::run`].", "optimizer").is_empty());
    assert!(names("// crate::cli is not code", "optimizer").is_empty());
    assert!(names("use crate::space::Space;", "optimizer") == ["space"]);
    assert!(names("use mycrate::scenario;", "optimizer").is_empty());
}
