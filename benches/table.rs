//! Writes the medians of the last criterion run (`target/criterion/**/new/`)
//! as a Markdown table: `cargo bench --bench table -- OUT.md` (what `make
//! bench` runs after the benches; a plain `main`, not a criterion bench).

use std::path::{Path, PathBuf};

use anyhow::Context;

/// Every `new/` folder below `dir` holding criterion's estimates.
fn estimates(dir: &Path, found: &mut Vec<PathBuf>) -> anyhow::Result<()> {
    for entry in std::fs::read_dir(dir).with_context(|| format!("reading {}", dir.display()))? {
        let path = entry?.path();
        if !path.is_dir() {
            continue;
        }
        if path.file_name().is_some_and(|n| n == "new") && path.join("estimates.json").exists() {
            found.push(path);
        } else {
            estimates(&path, found)?;
        }
    }
    Ok(())
}

/// A duration in nanoseconds with a readable unit.
fn human(ns: f64) -> String {
    match ns {
        ns if ns >= 1e9 => format!("{:.3} s", ns / 1e9),
        ns if ns >= 1e6 => format!("{:.3} ms", ns / 1e6),
        ns if ns >= 1e3 => format!("{:.3} µs", ns / 1e3),
        ns => format!("{ns:.1} ns"),
    }
}

fn main() -> anyhow::Result<()> {
    // `cargo bench` adds its own `--bench` flag: the output is the first
    // argument that is not a flag.
    let out = std::env::args()
        .skip(1)
        .find(|a| !a.starts_with("--"))
        .context("usage: cargo bench --bench table -- OUT.md")?;
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/criterion");
    let mut found = Vec::new();
    estimates(&root, &mut found)?;
    let mut rows = Vec::new();
    for dir in found {
        let read = |name: &str| -> anyhow::Result<serde_json::Value> {
            let path = dir.join(name);
            let text = std::fs::read_to_string(&path)
                .with_context(|| format!("reading {}", path.display()))?;
            serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))
        };
        let id = read("benchmark.json")?["full_id"]
            .as_str()
            .map(str::to_owned)
            .with_context(|| format!("{}: no full_id", dir.display()))?;
        let e = read("estimates.json")?;
        let median = &e["median"];
        let point = median["point_estimate"]
            .as_f64()
            .with_context(|| format!("{}: no median", dir.display()))?;
        let bound = |b: &str| {
            median["confidence_interval"][b]
                .as_f64()
                .unwrap_or(f64::NAN)
        };
        let (lo, hi) = (bound("lower_bound"), bound("upper_bound"));
        rows.push((id, point, lo, hi));
    }
    rows.sort_by(|a, b| a.0.cmp(&b.0));
    let mut text = String::from("| benchmark | median | 95% CI of the median |\n|---|---|---|\n");
    for (id, median, lo, hi) in &rows {
        text.push_str(&format!(
            "| {id} | {} | {} – {} |\n",
            human(*median),
            human(*lo),
            human(*hi)
        ));
    }
    std::fs::write(&out, text).with_context(|| format!("writing {out}"))?;
    eprintln!("{} benchmarks written to {out}", rows.len());
    Ok(())
}
