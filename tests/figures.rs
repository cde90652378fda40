//! `vbo plot` end to end on reduced versions of the Makefile's targets
//! (fewer trials and restarts, a 4×4×3 grid): every figure exists as a PNG
//! and an SVG of the size the figure declares, and the CSVs behind them have
//! the expected columns and row counts.

use std::path::{Path, PathBuf};
use std::process::Command;

fn vbo(args: &[&str]) -> String {
    let output = Command::new(env!("CARGO_BIN_EXE_vbo"))
        .args(args)
        .output()
        .expect("vbo starts");
    assert!(
        output.status.success(),
        "vbo {args:?} failed: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    String::from_utf8_lossy(&output.stdout).into_owned()
}

fn scenario(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios")
        .join(name)
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// A copy of a scenario with fewer trials and restarts.
fn reduced(name: &str, dir: &Path, replace: &[(&str, &str)]) -> PathBuf {
    let mut text = std::fs::read_to_string(scenario(name)).expect("scenario");
    for (from, to) in replace {
        assert!(text.contains(from), "{name} has no {from:?}");
        text = text.replacen(from, to, 1);
    }
    let path = dir.join(name);
    std::fs::write(&path, text).expect("write scenario");
    path
}

/// Width and height from a PNG's signature and IHDR chunk.
fn png_size(path: &Path) -> (u32, u32) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(
        bytes.len() > 33,
        "{} is too short for a PNG",
        path.display()
    );
    assert_eq!(
        &bytes[..8],
        b"\x89PNG\r\n\x1a\n",
        "{}: not a PNG",
        path.display()
    );
    assert_eq!(&bytes[12..16], b"IHDR", "{}: no IHDR first", path.display());
    let be = |b: &[u8]| u32::from_be_bytes([b[0], b[1], b[2], b[3]]);
    (be(&bytes[16..20]), be(&bytes[20..24]))
}

/// Width and height from an SVG's root element, after checking it is one.
fn svg_size(path: &Path) -> (u32, u32) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let start = text.trim_start();
    assert!(
        start.starts_with("<svg") || start.starts_with("<?xml"),
        "{}: does not start as SVG",
        path.display()
    );
    assert!(
        text.trim_end().ends_with("</svg>"),
        "{}: no </svg>",
        path.display()
    );
    assert!(text.contains("<text"), "{}: no text drawn", path.display());
    let open = &text[text.find("<svg").expect("an <svg element")..];
    let open = &open[..open.find('>').expect("a closed <svg tag")];
    let attr = |name: &str| -> u32 {
        let key = format!(" {name}=\"");
        let at = open
            .find(&key)
            .unwrap_or_else(|| panic!("{}: no {name}", path.display()))
            + key.len();
        open[at..at + open[at..].find('"').expect("closing quote")]
            .parse()
            .expect("a pixel size")
    };
    (attr("width"), attr("height"))
}

/// Both pictures of `stem` exist at `size`.
fn check_figure(stem: &Path, size: (u32, u32)) {
    assert_eq!(
        png_size(&stem.with_extension("png")),
        size,
        "{}.png",
        stem.display()
    );
    assert_eq!(
        svg_size(&stem.with_extension("svg")),
        size,
        "{}.svg",
        stem.display()
    );
}

/// A CSV's header and data rows.
fn csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header = lines
        .next()
        .expect("a header")
        .split(',')
        .map(str::to_owned)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(str::to_owned).collect())
        .collect();
    (header, rows)
}

fn check_csv(path: &Path, columns: &[&str], rows: usize) -> Vec<Vec<String>> {
    let (header, data) = csv(path);
    assert_eq!(header, columns, "{} columns", path.display());
    assert_eq!(data.len(), rows, "{} rows", path.display());
    for (i, r) in data.iter().enumerate() {
        assert_eq!(r.len(), columns.len(), "{} row {}", path.display(), i + 2);
    }
    data
}

#[test]
fn fig1_and_convergence_from_reduced_runs() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let cut = [
        ("count = 10\n", "count = 6\n"),
        ("count = 10\n", "count = 3\n"),
        ("restarts = 10", "restarts = 2"),
        ("restarts = 25", "restarts = 4"),
    ];
    for (label, name) in [
        ("bo", "fig1-synthetic-bo.toml"),
        ("vbo", "fig1-synthetic-vbo.toml"),
    ] {
        let sc = reduced(name, d, &cut);
        vbo(&["run", s(&sc), "--seed", "3", "--out", s(&d.join(label))]);
    }
    let stem = d.join("out/fig1");
    let printed = vbo(&[
        "plot",
        "fig1",
        "--scenario",
        s(&scenario("fig1-synthetic-vbo.toml")),
        "--run",
        &format!("BO={}", s(&d.join("bo"))),
        "--run",
        &format!("VBO={}", s(&d.join("vbo"))),
        "--out",
        s(&stem),
    ]);
    assert_eq!(printed.lines().count(), 3, "csv, png, svg: {printed}");
    check_figure(&stem, (1200, 480));
    let rows = check_csv(
        &stem.with_extension("csv"),
        &[
            "x",
            "true_mean",
            "true_std",
            "BO_mean",
            "BO_std",
            "VBO_mean",
            "VBO_std",
        ],
        // 201 curve points across the box: rows[100] and rows[200] below
        // are its middle and its end.
        201,
    );
    // The truth column is the objective's, recomputed here from its trait.
    let objective = vbo::objective::ObjectiveSpec::TwoMinima {
        failure_rate: Default::default(),
    }
    .build()
    .expect("objective");
    for r in [&rows[0], &rows[100], &rows[200]] {
        let x: f64 = r[0].parse().expect("x");
        let truth = objective.truth(&[x]).expect("known truth");
        assert_eq!(r[1].parse::<f64>().expect("mean"), truth.mean);
        assert_eq!(r[2].parse::<f64>().expect("std"), truth.std);
    }

    // The model columns are each run's saved model, predicted by the
    // library's `Model::predict` at the row's x (exactly: round-trip text).
    for (label, run) in [("BO", "bo"), ("VBO", "vbo")] {
        let model = vbo::Model::load(&d.join(run).join("model.json")).expect("model loads");
        let mean = 3 + 2 * usize::from(label == "VBO");
        for r in rows.iter().step_by(37) {
            let x: f64 = r[0].parse().expect("x");
            let p = model.predict(&[x]);
            assert_eq!(
                r[mean].parse::<f64>().expect("mean"),
                p.mean,
                "{label} at {x}"
            );
            assert_eq!(
                r[mean + 1].parse::<f64>().expect("std"),
                p.std,
                "{label} at {x}"
            );
        }
    }

    let conv = d.join("out/vbo-convergence");
    vbo(&[
        "plot",
        "convergence",
        "--run",
        s(&d.join("vbo")),
        "--out",
        s(&conv),
    ]);
    check_figure(&conv, (800, 500));
    let rows = check_csv(
        &conv.with_extension("csv"),
        &[
            "iteration",
            "phase",
            "cost",
            "best_observed",
            "predicted",
            "best_predicted",
        ],
        9,
    );
    // The running minimum, recomputed from the journal's costs.
    let (_, journal) = csv(&d.join("vbo/evaluations.csv"));
    let mut best = f64::INFINITY;
    for (r, j) in rows.iter().zip(&journal) {
        best = best.min(j[3].parse().expect("cost"));
        assert_eq!(r[3].parse::<f64>().expect("best"), best);
    }
}

#[test]
fn fig2_fig3_fig4_from_a_small_grid_and_a_short_pendulum_run() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let grid = d.join("grid.csv");
    vbo(&[
        "grid",
        s(&scenario("fig2-pendulum-grid.toml")),
        "--resolution",
        "4",
        "--repeat",
        "3",
        "--out",
        s(&grid),
    ]);
    let stem = d.join("out/fig2");
    vbo(&["plot", "fig2", "--grid", s(&grid), "--out", s(&stem)]);
    check_figure(&stem, (1260, 520));
    check_csv(
        &grid,
        &["t1", "t2", "mean", "var", "std", "n", "reach_rate"],
        16,
    );

    let sc = reduced(
        "fig3-pendulum-vbo.toml",
        d,
        &[
            ("count = 15", "count = 8"),
            ("count = 25", "count = 2"),
            ("restarts = 10", "restarts = 2"),
            ("restarts = 25", "restarts = 4"),
        ],
    );
    let run = d.join("run");
    vbo(&["run", s(&sc), "--seed", "2", "--out", s(&run)]);
    let stem = d.join("out/fig3");
    vbo(&[
        "plot",
        "fig3",
        "--run",
        s(&run),
        "--resolution",
        "12",
        "--out",
        s(&stem),
    ]);
    check_figure(&stem, (1260, 520));
    let cells = check_csv(
        &stem.with_extension("csv"),
        &["t1", "t2", "mean", "std"],
        144,
    );
    // Fig. 3's heat maps are the run's saved model at the cell centres.
    let model = vbo::Model::load(&run.join("model.json")).expect("model loads");
    for r in &cells {
        let v: Vec<f64> = r.iter().map(|c| c.parse().expect("number")).collect();
        let p = model.predict(&[v[0], v[1]]);
        assert_eq!((v[2], v[3]), (p.mean, p.std), "at {:?}", &v[..2]);
    }

    let stem = d.join("out/fig4");
    vbo(&[
        "plot",
        "fig4",
        "--scenario",
        s(&sc),
        "--selections",
        s(&run.join("selections.csv")),
        "--draws",
        "2",
        "--out",
        s(&stem),
    ]);
    check_figure(&stem, (1280, 500));
    let episodes = check_csv(
        &d.join("out/fig4-episodes.csv"),
        &[
            "kappa",
            "t1",
            "t2",
            "draw",
            "torque_max",
            "cost",
            "reached",
            "time_to_upright",
            "swings",
        ],
        4,
    );
    // The two policies share their torque draws (common random numbers).
    assert_eq!(episodes[0][4], episodes[2][4]);
    assert_eq!(episodes[1][4], episodes[3][4]);
    let (header, traces) = csv(&d.join("out/fig4-traces.csv"));
    assert_eq!(header, ["kappa", "draw", "t", "theta", "alpha", "torque"]);
    // Each trace runs from t = 0 to the episode's end: the upright time, or
    // the 3.5 s horizon.
    for e in &episodes {
        let trace: Vec<&Vec<String>> = traces
            .iter()
            .filter(|t| t[0] == e[0] && t[1] == e[3])
            .collect();
        assert_eq!(trace[0][2], "0");
        let end: f64 = trace[trace.len() - 1][2].parse().expect("t");
        let expected = if e[6] == "true" {
            e[7].parse().expect("time")
        } else {
            3.5
        };
        assert!(
            (end - expected).abs() < 1e-9,
            "trace ends at {end}, episode at {expected}"
        );
    }
}

#[test]
fn fig6_from_a_synthetic_trials_csv() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let kappas = [2.0, 0.0, -1.5, -2.0];
    let mut text = String::from("kappa,trial,cost,failed\n");
    let mut costs: Vec<Vec<f64>> = Vec::new();
    for (k, kappa) in kappas.iter().enumerate() {
        let mut c = Vec::new();
        for trial in 1..=10 {
            let failed = k == 3 && trial % 2 == 0;
            let cost = 1.0
                + 0.1 * k as f64
                + 0.03 * ((trial * 7 + k) % 5) as f64
                + if failed { 5.0 } else { 0.0 };
            text.push_str(&format!("{kappa},{trial},{cost},{failed}\n"));
            c.push(cost);
        }
        costs.push(c);
    }
    let trials = d.join("trials.csv");
    std::fs::write(&trials, text).expect("trials");
    let baseline = d.join("baseline.csv");
    std::fs::write(
        &baseline,
        (1..=10).fold(String::from("trial,cost,failed\n"), |mut t, i| {
            t.push_str(&format!("{i},{},1\n", 6.0 + 0.01 * i as f64));
            t
        }),
    )
    .expect("baseline");
    let stem = d.join("out/fig6");
    vbo(&[
        "plot",
        "fig6",
        "--trials",
        s(&trials),
        "--baseline",
        s(&baseline),
        "--out",
        s(&stem),
    ]);
    check_figure(&stem, (1220, 520));
    let rows = check_csv(
        &stem.with_extension("csv"),
        &[
            "label",
            "kappa",
            "n",
            "mean",
            "std",
            "failures",
            "failure_rate",
            "predicted_mean",
            "predicted_std",
            "predicted_lo",
            "predicted_hi",
        ],
        5,
    );
    // The statistics against a two-pass computation here.
    for (r, c) in rows.iter().zip(&costs) {
        let mean = c.iter().sum::<f64>() / 10.0;
        let var = c.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / 9.0;
        assert!((r[3].parse::<f64>().expect("mean") - mean).abs() < 1e-12);
        assert!((r[4].parse::<f64>().expect("std") - var.sqrt()).abs() < 1e-12);
    }
    assert_eq!(rows[3][5], "5");
    assert_eq!(rows[4][0], "fixed arms");
    assert_eq!(rows[4][5], "10");

    // A malformed file is an error naming the row and column, not a panic.
    std::fs::write(&trials, "kappa,trial,cost,failed\n2,1,1.0,maybe\n").expect("bad");
    let output = Command::new(env!("CARGO_BIN_EXE_vbo"))
        .args(["plot", "fig6", "--trials", s(&trials), "--out", s(&stem)])
        .output()
        .expect("vbo starts");
    assert!(!output.status.success());
    let err = String::from_utf8_lossy(&output.stderr);
    assert!(err.contains("row 2") && err.contains("\"failed\""), "{err}");
}

/// The κ-selection columns of a CSV as (κ, row), found by header name.
fn by_kappa(path: &Path) -> (Vec<String>, Vec<(f64, Vec<String>)>) {
    let (header, rows) = csv(path);
    let k = header.iter().position(|h| h == "kappa").expect("kappa");
    let keyed = rows
        .into_iter()
        .map(|r| (r[k].parse().expect("kappa"), r))
        .collect();
    (header, keyed)
}

fn column(header: &[String], name: &str) -> usize {
    header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name} in {header:?}"))
}

#[test]
fn fig6_draws_each_selections_prediction_beside_its_trials() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let sc = reduced(
        "fig6-ubot.toml",
        d,
        &[
            ("count = 15", "count = 5"),
            ("count = 15", "count = 2"),
            ("count = 15", "count = 1"),
            ("restarts = 10", "restarts = 2"),
            ("restarts = 25", "restarts = 4"),
            ("trials = 10", "trials = 3"),
        ],
    );
    let run = d.join("run");
    vbo(&["run", s(&sc), "--seed", "2", "--out", s(&run)]);
    let baseline = d.join("baseline.csv");
    vbo(&[
        "eval",
        s(&sc),
        "--fixed-arms",
        "--repeat",
        "2",
        "--seed",
        "2",
        "--out",
        s(&baseline),
    ]);
    let trials = run.join("selection_trials.csv");
    let selections = run.join("selections.csv");
    let stem = d.join("out/fig6");
    vbo(&[
        "plot",
        "fig6",
        "--trials",
        s(&trials),
        "--selections",
        s(&selections),
        "--baseline",
        s(&baseline),
        "--out",
        s(&stem),
    ]);
    check_figure(&stem, (1220, 520));
    let svg = std::fs::read_to_string(stem.with_extension("svg")).expect("svg");
    assert!(svg.contains("predicted"), "the prediction's legend entry");

    // Every κ's drawn band is selections.csv's mean ∓ 2 std, read here from
    // the file by column name; its trial counts are selection_trials.csv's.
    let (sh, chosen) = by_kappa(&selections);
    let (th, ran) = by_kappa(&trials);
    let (fh, drawn) = csv(&stem.with_extension("csv"));
    assert_eq!(
        drawn.len(),
        chosen.len() + 1,
        "4 selections and the baseline"
    );
    let number = |r: &[String], h: &[String], name: &str| -> f64 {
        r[column(h, name)].parse().expect("a number")
    };
    for (row, (kappa, sel)) in drawn.iter().zip(&chosen) {
        assert_eq!(number(row, &fh, "kappa"), *kappa);
        let (mean, std) = (number(sel, &sh, "mean"), number(sel, &sh, "std"));
        assert_eq!(number(row, &fh, "predicted_mean"), mean, "κ = {kappa}");
        assert_eq!(number(row, &fh, "predicted_std"), std, "κ = {kappa}");
        assert!((number(row, &fh, "predicted_lo") - (mean - 2.0 * std)).abs() < 1e-12);
        assert!((number(row, &fh, "predicted_hi") - (mean + 2.0 * std)).abs() < 1e-12);
        let mine: Vec<&Vec<String>> = ran.iter().filter(|t| t.0 == *kappa).map(|t| &t.1).collect();
        assert_eq!(number(row, &fh, "n"), mine.len() as f64);
        let falls = mine
            .iter()
            .filter(|t| t[column(&th, "failed")] == "true")
            .count();
        assert_eq!(number(row, &fh, "failures"), falls as f64);
    }
    let last = drawn.last().expect("the baseline row");
    assert_eq!(last[0], "fixed arms");
    assert!(
        last[column(&fh, "predicted_mean")].is_empty(),
        "no model predicted it"
    );

    // Another run's selections (a different policy for a κ) are refused.
    let text = std::fs::read_to_string(&selections).expect("selections");
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    let mut fields: Vec<String> = lines[1].split(',').map(str::to_owned).collect();
    let theta = column(&sh, "theta_right");
    let v: f64 = fields[theta].parse().expect("theta_right");
    fields[theta] = (if v < 8.0 { v + 1.0 } else { v - 1.0 }).to_string();
    lines[1] = fields.join(",");
    let other = d.join("other.csv");
    std::fs::write(&other, lines.join("\n") + "\n").expect("other selections");
    let output = Command::new(env!("CARGO_BIN_EXE_vbo"))
        .args([
            "plot",
            "fig6",
            "--trials",
            s(&trials),
            "--selections",
            s(&other),
        ])
        .args(["--out", s(&stem)])
        .output()
        .expect("vbo starts");
    assert!(!output.status.success());
    let err = String::from_utf8_lossy(&output.stderr);
    assert!(err.contains("another run's selections"), "{err}");
}

#[test]
fn a_ubot_grid_counts_falls_and_its_landscape_draws_every_slice() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let grid = d.join("grid.csv");
    vbo(&[
        "grid",
        s(&scenario("fig6-ubot.toml")),
        "--resolution",
        "2",
        "--repeat",
        "2",
        "--seed",
        "4",
        "--out",
        s(&grid),
    ]);
    let rows = check_csv(
        &grid,
        &[
            "theta_left",
            "theta_right",
            "theta_lateral",
            "mean",
            "var",
            "std",
            "n",
            "fall_rate",
        ],
        8,
    );
    // Cell 0 runs trial streams 0 and 1, as `vbo eval` does: its mean and
    // fall rate are those of the two evaluated trials.
    let at = rows[0][..3].join(",");
    let eval = d.join("eval.csv");
    vbo(&[
        "eval",
        s(&scenario("fig6-ubot.toml")),
        "--at",
        &at,
        "--repeat",
        "2",
        "--seed",
        "4",
        "--out",
        s(&eval),
    ]);
    let (eh, trials) = csv(&eval);
    let costs: Vec<f64> = trials
        .iter()
        .map(|t| t[column(&eh, "cost")].parse().expect("cost"))
        .collect();
    let falls = trials
        .iter()
        .filter(|t| t[column(&eh, "failed")] == "true")
        .count();
    assert_eq!(
        rows[0][3].parse::<f64>().expect("mean"),
        (costs[0] + costs[1]) / 2.0
    );
    assert_eq!(
        rows[0][7].parse::<f64>().expect("fall rate"),
        falls as f64 / 2.0
    );

    let stem = d.join("out/landscape");
    vbo(&["plot", "landscape", "--grid", s(&grid), "--out", s(&stem)]);
    // Two slices (240 px each) and a color bar (120 px); three rows of 230
    // px (mean, std, fall rate) under a 40 px title.
    check_figure(&stem, (2 * 240 + 120, 3 * 230 + 40));
    let svg = std::fs::read_to_string(stem.with_extension("svg")).expect("svg");
    for label in ["theta_lateral = 1", "theta_lateral = 15", "fall rate"] {
        assert!(svg.contains(label), "{label} drawn");
    }
}
