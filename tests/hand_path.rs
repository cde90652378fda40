//! The hand-run path end to end (issue #15), as a user drives it: `vbo
//! suggest` → the trial (computed here) → `vbo observe`, then `vbo select
//! --scenario`; `vbo run` refusing an external scenario; `select --scenario`
//! reproducing a finished run's `selections.csv`; the flags every command
//! shares.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use vbo::optimizer::Selection;
use vbo::Scenario;

fn vbo<I, S>(args: I) -> Output
where
    I: IntoIterator<Item = S>,
    S: AsRef<std::ffi::OsStr>,
{
    Command::new(env!("CARGO_BIN_EXE_vbo"))
        .args(args)
        .output()
        .expect("vbo runs")
}

fn ok(o: Output) -> String {
    assert!(
        o.status.success(),
        "vbo failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8(o.stdout).expect("utf-8")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(path)
}

/// A 1-D external scenario on [0, 1]: `random` trials at random, then EI.
fn external(dir: &Path, random: usize, ei: usize, failures: &str) -> PathBuf {
    let path = dir.join("hand.toml");
    let text = format!(
        "name = \"hand\"\n[objective]\nkind = \"external\"\n\
         [[parameters]]\nname = \"x\"\nlow = 0.0\nhigh = 1.0\n\
         [surrogate]\nkind = \"vhgp\"\nrestarts = 4\n\
         [[phases]]\nkind = \"random\"\ncount = {random}\n\
         [[phases]]\nkind = \"ei\"\ncount = {ei}\n\
         [acquisition]\nrestarts = 10\n[report]\nkappas = [2.0, -2.0]\n\
         [failures]\npolicy = \"{failures}\"\n"
    );
    std::fs::write(&path, text).expect("scenario written");
    path
}

fn journal_rows(data: &Path) -> Vec<Vec<String>> {
    std::fs::read_to_string(data)
        .expect("journal")
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(str::to_owned).collect())
        .collect()
}

#[test]
fn select_scenario_reproduces_a_finished_runs_selections_byte_for_byte() {
    let dir = tempfile::tempdir().expect("tempdir");
    let toml = dir.path().join("small.toml");
    std::fs::write(
        &toml,
        "name = \"small\"\n[objective]\nkind = \"two_minima\"\n\
         [[parameters]]\nname = \"x\"\nlow = 0.0\nhigh = 1.0\n\
         [[constraints]]\na = { x = 1.0 }\nb = 0.9\n\
         [surrogate]\nkind = \"vhgp\"\nrestarts = 3\n\
         [[phases]]\nkind = \"random\"\ncount = 8\n\
         [[phases]]\nkind = \"ei\"\ncount = 3\nepsilon = 0.2\n\
         [acquisition]\nrestarts = 8\n[report]\nkappas = [1.5, -1.5]\n",
    )
    .expect("scenario");
    let out = dir.path().join("run");
    ok(vbo([
        "run".as_ref(),
        toml.as_os_str(),
        "--seed".as_ref(),
        "3".as_ref(),
        "--out".as_ref(),
        out.as_os_str(),
    ]));
    let expected = std::fs::read_to_string(out.join("selections.csv")).expect("selections");
    let data = out.join("evaluations.csv");
    let model_out = dir.path().join("model.json");
    let select = |kappas: &[&str], model_out: Option<&Path>| {
        let mut args: Vec<std::ffi::OsString> = vec![
            "select".into(),
            "--scenario".into(),
            toml.clone().into(),
            "--data".into(),
            data.clone().into(),
            "--seed".into(),
            "3".into(),
        ];
        for k in kappas {
            args.push("--kappa".into());
            args.push((*k).into());
        }
        if let Some(m) = model_out {
            args.push("--model-out".into());
            args.push(m.into());
        }
        ok(vbo(args))
    };
    assert_eq!(select(&["1.5,-1.5"], Some(&model_out)), expected);
    assert_eq!(select(&["1.5", "-1.5"], None), expected);
    assert_eq!(select(&[], None), expected, "default: report.kappas");
    assert_eq!(
        std::fs::read_to_string(&model_out).expect("model-out"),
        std::fs::read_to_string(out.join("model.json")).expect("model.json"),
    );
    // The saved model gives the same choice through `select --model`, and
    // `--kappa 1.5,-1.5` parses there as well.
    let via_model = ok(vbo([
        "select".as_ref(),
        "--model".as_ref(),
        model_out.as_os_str(),
        "--kappa".as_ref(),
        "1.5,-1.5".as_ref(),
    ]));
    assert_eq!(via_model.lines().count(), 3, "{via_model}");
}

#[test]
fn select_scenario_goes_past_the_plan() {
    let dir = tempfile::tempdir().expect("tempdir");
    let toml = external(dir.path(), 2, 1, "stop");
    let data = dir.path().join("trials.csv");
    let mut text = "iteration,phase,x,cost,failure\n".to_owned();
    for i in 0..6 {
        let x = 0.1 + 0.15 * i as f64;
        text.push_str(&format!(
            "{},manual,{x},{},\n",
            i + 1,
            (x - 0.5) * (x - 0.5)
        ));
    }
    std::fs::write(&data, text).expect("journal");
    let o = ok(vbo([
        "select".as_ref(),
        "--scenario".as_ref(),
        toml.as_os_str(),
        "--data".as_ref(),
        data.as_os_str(),
        "--kappa".as_ref(),
        "0".as_ref(),
    ]));
    assert!(
        o.starts_with("kappa,x,mean,std,noise_std,latent_std\n0,"),
        "{o}"
    );
}

#[test]
fn run_refuses_an_external_scenario_before_writing_anything() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("never");
    let o = vbo([
        "run".as_ref(),
        "--scenario".as_ref(),
        repo("scenarios/robot-external.toml").as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("vbo suggest"), "{}", stderr(&o));
    assert!(stderr(&o).contains("vbo observe"), "{}", stderr(&o));
    assert!(!out.exists(), "no folder, no journal");
}

#[test]
fn ei_phases_default_to_xi_1_and_epsilon_0() {
    let s = Scenario::load(&repo("scenarios/robot-external.toml")).expect("loads");
    assert_eq!(
        s.settings().phases()[1].selection,
        Selection::Ei {
            xi: 1.0,
            epsilon: 0.0
        }
    );
    let p = s.space().bounds();
    assert_eq!(p.len(), 3);
    assert_eq!(s.space().linear_constraints().len(), 1);
}

#[test]
fn suggest_formats_and_observe_records_the_slots_phase() {
    let dir = tempfile::tempdir().expect("tempdir");
    let toml = external(dir.path(), 3, 5, "retry");
    let data = dir.path().join("trials.csv");
    let suggest = |format: &str, digits: Option<&str>| {
        let mut args: Vec<std::ffi::OsString> = vec![
            "suggest".into(),
            toml.clone().into(),
            "--data".into(),
            data.clone().into(),
            "--format".into(),
            format.into(),
        ];
        if let Some(d) = digits {
            args.push("--digits".into());
            args.push(d.into());
        }
        ok(vbo(args)).trim_end().to_owned()
    };
    let observe = |at: &str, outcome: &[&str]| {
        let mut args: Vec<std::ffi::OsString> = vec![
            "observe".into(),
            "--scenario".into(),
            toml.clone().into(),
            "--data".into(),
            data.clone().into(),
            "--at".into(),
            at.into(),
        ];
        args.extend(outcome.iter().map(std::ffi::OsString::from));
        let o = vbo(args);
        assert!(o.status.success(), "{}", stderr(&o));
        stderr(&o)
    };

    // Trial 1, random: the three formats agree; json has no model yet.
    let csv = suggest("csv", None);
    let args = suggest("args", None);
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("iteration,phase,x"));
    assert_eq!(lines.next(), Some(format!("1,random,{args}").as_str()));
    let json: serde_json::Value = serde_json::from_str(&suggest("json", None)).expect("json");
    assert_eq!(json["iteration"], 1);
    assert_eq!(json["phase"], "random");
    assert_eq!(json["params"]["x"].as_f64(), args.parse::<f64>().ok());
    assert!(json["mean"].is_null() && json["std"].is_null(), "{json}");

    // --digits rounds the display; observing the rounded values records
    // the exact suggestion and its phase.
    let rounded = suggest("args", Some("4"));
    assert_eq!(rounded.split_once('.').map(|(_, d)| d.len()), Some(4));
    let said = observe(&rounded, &["--cost", "1.0"]);
    assert!(!said.contains("manual"), "{said}");
    assert_eq!(journal_rows(&data)[0][1], "random");
    assert_eq!(journal_rows(&data)[0][2], args, "the exact value");

    // A policy that was not suggested: recorded as manual, said on stderr.
    let said = observe("0.123", &["--cost", "2.0"]);
    assert!(said.contains("not the suggestion for trial 2"), "{said}");
    assert_eq!(journal_rows(&data)[1][1], "manual");
    assert_eq!(journal_rows(&data)[1][2], "0.123");

    // A failure under `retry`: the next slot's suggestion is that policy
    // again, and observing it records `retry`.
    let at = suggest("args", None);
    observe(&at, &["--failed", "fell over"]);
    assert_eq!(journal_rows(&data)[2][1], "random");
    let again = suggest("csv", None);
    assert_eq!(again.lines().nth(1), Some(format!("4,retry,{at}").as_str()));
    observe(&at, &["--cost", "1.5"]);
    assert_eq!(journal_rows(&data)[3][1], "retry");

    // An ei slot: json carries the model's prediction, and observing the
    // suggestion records `ei`.
    let json: serde_json::Value = serde_json::from_str(&suggest("json", None)).expect("json");
    assert_eq!(json["phase"], "ei");
    assert!(json["mean"].as_f64().is_some_and(f64::is_finite), "{json}");
    assert!(json["std"].as_f64().is_some_and(|s| s > 0.0), "{json}");
    let at = suggest("args", None);
    observe(&at, &["--cost", "0.5"]);
    assert_eq!(journal_rows(&data)[4][1], "ei");
}

/// Values that start with a minus sign are values, not flags: with a box
/// whose first parameter is negative, every `suggest --format args` line
/// starts with `-`, and `observe --at "$AT"` (the value as its own word, as
/// a shell passes it) must take it; so must `--kappa -2,2`, `eval --at` and
/// `fit --bounds`.
#[test]
fn values_starting_with_a_minus_sign_are_taken_as_values() {
    let dir = tempfile::tempdir().expect("tempdir");
    let toml = dir.path().join("negative.toml");
    std::fs::write(
        &toml,
        "name = \"negative\"\n[objective]\nkind = \"external\"\n\
         [[parameters]]\nname = \"a\"\nlow = -1.0\nhigh = -0.5\n\
         [[parameters]]\nname = \"b\"\nlow = 0.0\nhigh = 1.0\n\
         [surrogate]\nkind = \"vhgp\"\nrestarts = 2\n\
         [[phases]]\nkind = \"random\"\ncount = 4\n\
         [[phases]]\nkind = \"ei\"\ncount = 2\n\
         [acquisition]\nrestarts = 5\n[report]\nkappas = [0.0]\n",
    )
    .expect("scenario written");
    let data = dir.path().join("trials.csv");
    let observe = |at: &str, cost: f64| {
        vbo([
            "observe".as_ref(),
            toml.as_os_str(),
            "--data".as_ref(),
            data.as_os_str(),
            "--at".as_ref(),
            at.as_ref(),
            "--cost".as_ref(),
            cost.to_string().as_ref(),
        ])
    };
    // The costs: a bowl at (-0.7, 0.2), independent of what vbo computes.
    let bowl = |at: &str| {
        let v: Vec<f64> = at.split(',').map(|v| v.parse().expect("number")).collect();
        (v[0] + 0.7).powi(2) + (v[1] - 0.2).powi(2)
    };
    for _ in 0..5 {
        let at = ok(vbo([
            "suggest".as_ref(),
            toml.as_os_str(),
            "--data".as_ref(),
            data.as_os_str(),
            "--format".as_ref(),
            "args".as_ref(),
        ]))
        .trim()
        .to_owned();
        assert!(at.starts_with('-'), "a in [-1, -0.5]: {at}");
        let o = observe(&at, bowl(&at));
        assert!(o.status.success(), "--at {at}: {}", stderr(&o));
        assert!(!stderr(&o).contains("manual"), "{}", stderr(&o));
    }
    // The issue's own form, a policy typed by hand: recorded as manual.
    let o = observe("-0.7,0.2", 0.0);
    assert!(o.status.success(), "{}", stderr(&o));
    let rows = journal_rows(&data);
    let phases: Vec<&str> = rows.iter().map(|r| r[1].as_str()).collect();
    assert_eq!(
        phases,
        ["random", "random", "random", "random", "ei", "manual"]
    );
    assert_eq!(rows[5][2..5], ["-0.7", "0.2", "0"]);

    let selections = ok(vbo([
        "select".as_ref(),
        "--scenario".as_ref(),
        toml.as_os_str(),
        "--data".as_ref(),
        data.as_os_str(),
        "--kappa".as_ref(),
        "-2,2".as_ref(),
    ]));
    let kappas: Vec<&str> = selections
        .lines()
        .skip(1)
        .filter_map(|l| l.split(',').next())
        .collect();
    assert_eq!(kappas, ["-2", "2"], "{selections}");

    let model = dir.path().join("model.json");
    let fit = vbo([
        "fit".as_ref(),
        "--data".as_ref(),
        data.as_os_str(),
        "--params".as_ref(),
        "a,b".as_ref(),
        "--bounds".as_ref(),
        "-1:-0.5,0:1".as_ref(),
        "--restarts".as_ref(),
        "2".as_ref(),
        "--out".as_ref(),
        model.as_os_str(),
    ]);
    assert!(fit.status.success(), "{}", stderr(&fit));
    let saved: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&model).expect("model.json")).expect("json");
    assert_eq!(
        saved["bounds"],
        serde_json::json!([[-1.0, -0.5], [0.0, 1.0]]),
        "--bounds as given, not the data's range"
    );

    // eval reads `-0.3` as the policy and refuses it for its box, not as
    // an unknown flag.
    let eval = vbo([
        "eval".as_ref(),
        repo("scenarios/fig1-synthetic-vbo.toml").as_os_str(),
        "--at".as_ref(),
        "-0.3".as_ref(),
    ]);
    assert!(!eval.status.success());
    assert!(
        stderr(&eval).contains("x = -0.3 is outside [0.0, 1.0]"),
        "{}",
        stderr(&eval)
    );
}

/// The person: 12 rounds on a noisy two-basin cost (two wells of
/// equal depth at x = 0.25 and x = 0.75; the basin x < 0.5 quiet, the basin
/// x > 0.5 loud), one trial failed; then `select --scenario` for κ = ±2
/// picks in the quiet basin when risk-averse and in the loud one when
/// risk-seeking, with the smaller predicted std for κ = 2. Twelve trials are few for a
/// heteroscedastic model (8 random, then EI): the run is deterministic for
/// its seed (2, given to suggest, observe and select alike), and with
/// other seeds the random phase can leave a basin with two points, too few
/// to learn its noise.
#[test]
fn a_person_runs_twelve_rounds_and_selects_by_risk() {
    let dir = tempfile::tempdir().expect("tempdir");
    let toml = external(dir.path(), 8, 20, "skip");
    let data = dir.path().join("trials.csv");
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let cost = |x: f64, rng: &mut ChaCha8Rng| {
        let well = |c: f64| (-(x - c).powi(2) / (2.0 * 0.12 * 0.12)).exp();
        let std = if x < 0.5 { 0.02 } else { 0.4 };
        let noise: f64 = StandardNormal.sample(rng);
        1.0 - well(0.25).max(well(0.75)) + std * noise
    };
    for round in 0..12 {
        let args = [
            "suggest".as_ref(),
            toml.as_os_str(),
            "--data".as_ref(),
            data.as_os_str(),
            "--format".as_ref(),
            "args".as_ref(),
            "--seed".as_ref(),
            "2".as_ref(),
        ];
        let at = ok(vbo(args)).trim().to_owned();
        let x: f64 = at.parse().expect("one value");
        let outcome = if round == 4 {
            vec!["--failed".to_owned(), "the rig faulted".to_owned()]
        } else {
            vec!["--cost".to_owned(), cost(x, &mut rng).to_string()]
        };
        let mut args: Vec<std::ffi::OsString> = vec![
            "observe".into(),
            "--scenario".into(),
            toml.clone().into(),
            "--data".into(),
            data.clone().into(),
            "--at".into(),
            at.into(),
            "--seed".into(),
            "2".into(),
        ];
        args.extend(outcome.into_iter().map(Into::into));
        let o = vbo(args);
        assert!(o.status.success(), "{}", stderr(&o));
        assert!(!stderr(&o).contains("manual"), "{}", stderr(&o));
    }
    let rows = journal_rows(&data);
    assert_eq!(rows.len(), 12);
    assert_eq!(rows[4][4], "the rig faulted");
    let selections = ok(vbo([
        "select".as_ref(),
        "--scenario".as_ref(),
        toml.as_os_str(),
        "--data".as_ref(),
        data.as_os_str(),
        "--kappa".as_ref(),
        "2,-2".as_ref(),
        "--seed".as_ref(),
        "2".as_ref(),
    ]));
    let chosen: Vec<(f64, f64)> = selections
        .lines()
        .skip(1)
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|v| v.parse().expect("number")).collect();
            (v[0], v[1])
        })
        .collect();
    assert_eq!(chosen.len(), 2, "{selections}");
    let stds: Vec<f64> = selections
        .lines()
        .skip(1)
        // kappa, x, mean, std, noise_std, latent_std: the total std.
        .filter_map(|l| l.split(',').nth(3)?.parse().ok())
        .collect();
    assert!(stds[0] < stds[1], "{selections}");
    assert!(
        chosen[0].1 < 0.5,
        "κ = 2 should pick the quiet basin: {selections}"
    );
    assert!(
        chosen[1].1 > 0.5,
        "κ = -2 should pick the loud basin: {selections}\n{}",
        std::fs::read_to_string(&data).expect("journal")
    );
}

/// The subcommands a `--help` lists under `Commands:` (clap's own `help`
/// left out), so that a new command is checked without editing the test.
fn commands(help: &str) -> Vec<String> {
    help.lines()
        .skip_while(|l| *l != "Commands:")
        .skip(1)
        .take_while(|l| !l.trim().is_empty())
        .filter(|l| l.starts_with("  ") && !l.starts_with("   "))
        .filter_map(|l| l.split_whitespace().next())
        .filter(|c| *c != "help")
        .map(str::to_owned)
        .collect()
}

#[test]
fn every_help_has_an_example_and_scenario_takes_both_forms() {
    let top = ok(vbo(["--help"]));
    assert!(top.contains("Example"), "vbo --help: {top}");
    let listed = commands(&top);
    for command in [
        "fit", "predict", "run", "select", "suggest", "observe", "eval", "render", "grid", "plot",
        "study", "batch",
    ] {
        assert!(
            listed.iter().any(|c| c == command),
            "{command} in {listed:?}"
        );
    }
    for command in &listed {
        let help = ok(vbo([command, "--help"]));
        assert!(help.contains("Example"), "vbo {command} --help: {help}");
    }
    let plot = ok(vbo(["plot", "--help"]));
    let plots = commands(&plot);
    for figure in [
        "fig1",
        "fig2",
        "landscape",
        "fig3",
        "fig4",
        "fig6",
        "calibration",
        "model",
        "convergence",
    ] {
        assert!(plots.iter().any(|c| c == figure), "{figure} in {plots:?}");
    }
    for figure in &plots {
        let help = ok(vbo(["plot", figure, "--help"]));
        assert!(help.contains("Example"), "vbo plot {figure} --help: {help}");
    }
    let toml = repo("scenarios/fig1-synthetic-vbo.toml");
    let positional = ok(vbo([
        "eval".as_ref(),
        toml.as_os_str(),
        "--at".as_ref(),
        "0.3".as_ref(),
    ]));
    let flag = ok(vbo([
        "eval".as_ref(),
        "--scenario".as_ref(),
        toml.as_os_str(),
        "--at".as_ref(),
        "0.3".as_ref(),
    ]));
    assert_eq!(positional, flag);
    let both = vbo([
        "eval".as_ref(),
        toml.as_os_str(),
        "--scenario".as_ref(),
        toml.as_os_str(),
        "--at".as_ref(),
        "0.3".as_ref(),
    ]);
    assert!(!both.status.success(), "one form at a time");
}
