//! The documents' commands hold as written (issue #20: "every command the
//! documents show runs as written"). Every `vbo` invocation in an `sh`
//! block of README.md, REPRODUCTION.md and STUDY.md, including those inside
//! `$(…)`, is parsed by this command line's own parser; every scenario it
//! names loads; and every file it reads is in the repository or written by
//! a command above it in the same document (an `--out`, a `--model-out` or
//! a `>` redirection). The slow commands themselves run in `make
//! docs-numbers`; this check catches what breaks them before that: a flag
//! renamed or made required, a path that was never written.

use std::collections::HashMap;
use std::path::Path;

use clap::CommandFactory;

use super::Cli;

/// Flags whose value is a file the command reads.
const INPUT_FLAGS: [&str; 9] = [
    "--model",
    "--data",
    "--run",
    "--trials",
    "--selections",
    "--baseline",
    "--grid",
    "--scenario",
    "--at",
];

/// Flags whose value is a file or folder the command writes.
const OUTPUT_FLAGS: [&str; 2] = ["--out", "--model-out"];

/// The body of every ```sh block, continuation lines joined.
fn sh_blocks(text: &str) -> Vec<String> {
    let mut blocks = Vec::new();
    let mut rest = text;
    while let Some((_, after)) = rest.split_once("```sh\n") {
        let Some((body, tail)) = after.split_once("```") else {
            break;
        };
        blocks.push(body.replace("\\\n", " "));
        rest = tail;
    }
    blocks
}

/// `line` without its comment (a `#` that starts a word, outside quotes).
fn strip_comment(line: &str) -> &str {
    let mut quote = None;
    let mut previous = ' ';
    for (i, c) in line.char_indices() {
        match (quote, c) {
            (None, '\'' | '"') => quote = Some(c),
            (Some(q), c) if c == q => quote = None,
            (None, '#') if previous.is_whitespace() => return &line[..i],
            _ => {}
        }
        previous = c;
    }
    line
}

/// Takes every `$(…)` out of `line`: the inner commands, and the line with
/// each replaced by a value that parses as a policy (`0.5`).
fn substitutions(line: &str) -> (String, Vec<String>) {
    let mut outer = String::new();
    let mut inner = Vec::new();
    let mut rest = line;
    while let Some(start) = rest.find("$(") {
        outer.push_str(&rest[..start]);
        let body = &rest[start + 2..];
        let mut depth = 1;
        let mut end = body.len();
        for (i, c) in body.char_indices() {
            depth += match c {
                '(' => 1,
                ')' => -1,
                _ => 0,
            };
            if depth == 0 {
                end = i;
                break;
            }
        }
        inner.push(body[..end].to_owned());
        outer.push_str("0.5");
        rest = body.get(end + 1..).unwrap_or("");
    }
    outer.push_str(rest);
    (outer, inner)
}

/// The simple commands of a line: split at unquoted `|`, `&&`, `||`, `;`.
fn simple_commands(line: &str) -> Vec<String> {
    let mut parts = vec![String::new()];
    let mut quote = None;
    for c in line.chars() {
        match (quote, c) {
            (None, '\'' | '"') => quote = Some(c),
            (Some(q), c) if c == q => quote = None,
            (None, '&') if parts.last().is_some_and(|p| p.ends_with('>')) => {}
            (None, '|' | '&' | ';') => {
                parts.push(String::new());
                continue;
            }
            _ => {}
        }
        if let Some(last) = parts.last_mut() {
            last.push(c);
        }
    }
    parts
        .into_iter()
        .map(|p| p.trim().to_owned())
        .filter(|p| !p.is_empty())
        .collect()
}

/// Shell words with quotes removed and variables given a value: the one a
/// `NAME=value` line above gave it, else a `${NAME:-default}` its default,
/// else `1` (as xargs' `{}`).
fn words(command: &str, vars: &HashMap<String, String>) -> Vec<String> {
    let mut words = Vec::new();
    let mut word = String::new();
    let mut quote = None;
    let mut started = false;
    for c in command.chars() {
        match (quote, c) {
            (None, '\'' | '"') => {
                quote = Some(c);
                started = true;
            }
            (Some(q), c) if c == q => quote = None,
            (None, c) if c.is_whitespace() => {
                if started {
                    words.push(std::mem::take(&mut word));
                    started = false;
                }
            }
            _ => {
                word.push(c);
                started = true;
            }
        }
    }
    if started {
        words.push(word);
    }
    words.into_iter().map(|w| expand(&w, vars)).collect()
}

fn expand(word: &str, vars: &HashMap<String, String>) -> String {
    let mut out = String::new();
    let mut rest = word.replace("{}", "1").replace("$$", "$");
    while let Some(start) = rest.find('$') {
        out.push_str(&rest[..start]);
        let after = &rest[start + 1..];
        let (value, used) = if let Some(braced) = after.strip_prefix('{') {
            let end = braced.find('}').unwrap_or(braced.len());
            let (name, default) = braced[..end]
                .split_once(":-")
                .unwrap_or((&braced[..end], "1"));
            (
                vars.get(name).map_or(default, String::as_str).to_owned(),
                end + 2,
            )
        } else {
            let end = after
                .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
                .unwrap_or(after.len());
            (
                vars.get(&after[..end])
                    .map_or("1", String::as_str)
                    .to_owned(),
                end,
            )
        };
        out.push_str(&value);
        rest = after[used.min(after.len())..].to_owned();
    }
    out.push_str(&rest);
    out
}

/// One command of a document: its words after the program, when the program
/// is `vbo` (bare, a path ending in `/vbo`, or `cargo run --release --`);
/// and the files it redirects its output into.
fn vbo_arguments(words: &[String]) -> (Option<Vec<String>>, Vec<String>) {
    let mut redirected = Vec::new();
    let mut kept = Vec::new();
    let mut iter = words.iter();
    while let Some(w) = iter.next() {
        // `>`, `>>`, `2>`, `&>` and the like, with the target in the word
        // or the next one (`2>&1` names no file).
        let operator = w.trim_start_matches(|c: char| c.is_ascii_digit() || c == '&');
        match operator
            .strip_prefix('>')
            .map(|t| t.trim_start_matches('>'))
        {
            Some("") => redirected.extend(iter.next().cloned()),
            Some(target) if !target.starts_with('&') => redirected.push(target.to_owned()),
            Some(_) => {}
            None => kept.push(w.clone()),
        }
    }
    let mut i = 0;
    while i < kept.len() {
        let w = kept[i].as_str();
        if w == "vbo" || w.ends_with("/vbo") {
            return (Some(kept[i + 1..].to_vec()), redirected);
        }
        if w == "cargo" {
            let dashes = kept.iter().position(|w| w == "--");
            return (dashes.map(|d| kept[d + 1..].to_vec()), redirected);
        }
        let wrapper_with_value = matches!(w, "-n" | "-P");
        let wrapper = w.contains('=') || w.starts_with('-') || {
            matches!(
                w,
                "nice" | "xargs" | "env" | "/usr/bin/time" | "time" | "exec" | "do" | "then"
            )
        };
        if !(wrapper || wrapper_with_value) {
            return (None, redirected);
        }
        i += if wrapper_with_value { 2 } else { 1 };
    }
    (None, redirected)
}

/// The files a `vbo` command reads: the values of [`INPUT_FLAGS`] (a
/// `--run`'s `NAME=` cut off, `--at` only when it names a CSV, `--data`
/// not for the journal that `suggest` and `observe` may create) and every
/// `.toml` argument.
fn inputs(arguments: &[String]) -> Vec<String> {
    let subcommand = arguments.first().map(String::as_str).unwrap_or("");
    let mut files = Vec::new();
    let mut previous = "";
    for a in arguments {
        let journal = previous == "--data" && matches!(subcommand, "suggest" | "observe");
        if INPUT_FLAGS.contains(&previous) && !journal {
            let value = a.split_once('=').map_or(a.as_str(), |(_, v)| v);
            if previous != "--at" || value.ends_with(".csv") {
                files.push(value.to_owned());
            }
        } else if a.ends_with(".toml") && !OUTPUT_FLAGS.contains(&previous) {
            files.push(a.clone());
        }
        previous = a;
    }
    files
}

/// The files and folders a `vbo` command writes (`observe` writes its
/// journal).
fn outputs(arguments: &[String]) -> Vec<String> {
    let observe = arguments.first().is_some_and(|a| a == "observe");
    arguments
        .windows(2)
        .filter(|w| OUTPUT_FLAGS.contains(&w[0].as_str()) || (observe && w[0] == "--data"))
        .map(|w| w[1].clone())
        .collect()
}

/// `NAME=value` words, when the command is nothing else.
fn assignments(words: &[String]) -> Option<Vec<(String, String)>> {
    words
        .iter()
        .map(|w| {
            let (name, value) = w.split_once('=')?;
            let valid =
                !name.is_empty() && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
            valid.then(|| (name.to_owned(), value.to_owned()))
        })
        .collect()
}

/// The folders a `make` command's path targets are written into.
fn made(words: &[String]) -> Vec<String> {
    if words.first().is_none_or(|w| w != "make") {
        return Vec::new();
    }
    words[1..]
        .iter()
        .filter(|w| !w.starts_with('-') && w.contains('/'))
        .filter_map(|w| Path::new(w).parent().map(|p| p.display().to_string()))
        .collect()
}

/// Every problem with the `vbo` commands of one document.
fn problems(root: &Path, doc: &str, text: &str) -> (usize, Vec<String>) {
    let mut written: Vec<String> = Vec::new();
    let mut vars = HashMap::new();
    let mut problems = Vec::new();
    let mut checked = 0;
    for block in sh_blocks(text) {
        for line in block.lines() {
            let (outer, mut pending) = substitutions(strip_comment(line));
            pending.push(outer);
            for command in pending.iter().flat_map(|c| simple_commands(c)) {
                let words = words(&command, &vars);
                if let Some(assigned) = assignments(&words) {
                    vars.extend(assigned);
                    continue;
                }
                written.extend(made(&words));
                let (arguments, redirected) = vbo_arguments(&words);
                written.extend(redirected);
                let Some(arguments) = arguments else {
                    continue;
                };
                checked += 1;
                let argv = std::iter::once("vbo".to_owned()).chain(arguments.iter().cloned());
                if let Err(e) = Cli::command().try_get_matches_from(argv) {
                    let first = e.to_string().lines().next().unwrap_or("").to_owned();
                    problems.push(format!("{doc}: `{}`: {first}", command.trim()));
                    continue;
                }
                for file in inputs(&arguments) {
                    let made = written.iter().any(|w| file.starts_with(w.as_str()));
                    let path = root.join(&file);
                    if !made && !path.exists() {
                        problems.push(format!(
                            "{doc}: `{}` reads {file}, which is neither in the \
                             repository nor written above it",
                            command.trim()
                        ));
                    } else if !made && file.ends_with(".toml") {
                        if let Err(e) = vbo::scenario::Scenario::load(&path) {
                            problems.push(format!("{doc}: {file}: {e}"));
                        }
                    }
                }
                written.extend(outputs(&arguments));
            }
        }
    }
    (checked, problems)
}

#[test]
fn every_vbo_command_of_the_documents_parses_and_reads_what_exists() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut all = Vec::new();
    for doc in ["README.md", "REPRODUCTION.md", "STUDY.md"] {
        let text = std::fs::read_to_string(root.join(doc)).expect("the document");
        let (checked, problems) = problems(root, doc, &text);
        assert!(checked >= 10, "{doc}: only {checked} vbo commands found");
        all.extend(problems);
    }
    assert!(all.is_empty(), "{}", all.join("\n"));
}

#[test]
fn a_renamed_flag_a_missing_value_and_an_unwritten_file_are_found() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let doc = "```sh\n\
        vbo run scenarios/fig1-synthetic-vbo.toml --seed 1 --out results/a\n\
        vbo select --model results/a/model.json --kappa 2   # written above\n\
        vbo plot fig6 --trials results/a/selection_trials.csv\n\
        vbo eval scenarios/fig6-ubot.toml --at THETA --repeat 2\n\
        vbo select --model results/b/model.json --kappa 2\n\
        make results/m/done\n\
        S=1\n\
        vbo select --model results/m/seed$S/model.json --kappa 2\n\
        X=$(vbo suggest --scenario scenarios/none.toml --data j.csv --format args)\n\
        vbo run scenarios/fig1-synthetic-vbo.toml --sed 1 \\\n    --out results/c\n\
        ```\n";
    let (checked, problems) = problems(root, "doc", doc);
    assert_eq!(checked, 8);
    let expected = [
        "`vbo plot fig6 --trials",
        "`vbo eval scenarios/fig6-ubot.toml --at THETA",
        "reads results/b/model.json",
        "reads scenarios/none.toml",
        "--sed",
    ];
    assert_eq!(problems.len(), expected.len(), "{problems:#?}");
    for (p, e) in problems.iter().zip(expected) {
        assert!(p.contains(e), "{p} lacks {e}");
    }
}

#[test]
fn shell_words_lose_their_quotes_and_get_values() {
    let vars = HashMap::from([("S".to_owned(), "s.toml".to_owned())]);
    assert_eq!(
        words(
            r#"--out "${VBO_STUDY:-/shared/s}" --shard "$SLURM_ARRAY_TASK_ID/2" -I{} 'a b' $S ${S}x"#,
            &vars
        ),
        [
            "--out",
            "/shared/s",
            "--shard",
            "1/2",
            "-I1",
            "a b",
            "s.toml",
            "s.tomlx"
        ]
    );
    assert_eq!(strip_comment("vbo run x # a note"), "vbo run x ");
    assert_eq!(strip_comment("vbo eval --at '#1'"), "vbo eval --at '#1'");
    let (outer, inner) = substitutions(r#"vbo eval --at "$(sed -n 3p f.csv | cut -d, -f2,3)""#);
    assert_eq!(outer, r#"vbo eval --at "0.5""#);
    assert_eq!(inner, ["sed -n 3p f.csv | cut -d, -f2,3"]);
}
