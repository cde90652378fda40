//! The comparison study: its scored selections against an independent
//! brute-force scan, sharded runs merged against one unsharded run (byte
//! for byte), and a killed study finishing only the remaining runs. (The
//! dense truth against the published minima is in src/study/truth.rs.)

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

use vbo::acquisition::SelectionRule;
use vbo::objective::{Branin, Objective, TwoMinima};
use vbo::optimizer::{stream, Stream};
use vbo::scenario::Scenario;
use vbo::study::report::{read_csv, ConvergenceRecord, SelectionRecord};
use vbo::study::truth::TruthSettings;
use vbo::study::{self, Method, Settings, Shard, KAPPAS};

/// The sampled truth's seed, as src/reference/files.md documents it.
const TRUTH_SEED: u64 = 0x7275_7468;

fn scenario_file(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios")
        .join(name)
}

/// A scenario file with fewer trials (`random` then `ei`), renamed.
fn small(file: &str, name: &str, random: usize, ei: usize) -> String {
    let text = std::fs::read_to_string(scenario_file(file)).expect("scenario reads");
    let mut out = String::new();
    let mut phase = 0;
    let mut renamed = false;
    for line in text.lines() {
        if line.starts_with("name = ") && !renamed {
            renamed = true;
            out.push_str(&format!("name = \"{name}\"\n"));
            continue;
        }
        if line.starts_with("count = ") {
            phase += 1;
            out.push_str(&format!(
                "count = {}\n",
                if phase == 1 { random } else { ei }
            ));
            continue;
        }
        out.push_str(line);
        out.push('\n');
    }
    out
}

fn parse(text: &str) -> Scenario {
    Scenario::parse(text, "test").expect("scenario parses")
}

/// Three small scenarios: Fig. 1, Branin and the pendulum (with a 3×3×4
/// reference grid and 8 episodes per evaluated policy).
fn small_scenarios() -> Vec<Scenario> {
    vec![
        parse(&small("fig1-synthetic-vbo.toml", "fig1-small", 6, 4)),
        parse(&small("branin-vbo.toml", "branin-small", 6, 3)),
        parse(&small("fig3-pendulum-vbo.toml", "pendulum-small", 5, 2)),
    ]
}

fn settings(seeds: std::ops::RangeInclusive<u64>) -> Settings {
    Settings {
        seeds: seeds.collect(),
        methods: vec![Method::Vbo, Method::VboPlus, Method::Bo, Method::Random],
        truth: TruthSettings {
            resolution: 3,
            grid_repeat: 4,
            repeat: 8,
        },
        rules: vec![SelectionRule::Cb],
        workers: 1,
    }
}

/// min over a plain grid of mean + κ·std: 200001 points on Fig. 1's [0, 1],
/// 801² on Branin's [−5, 10] × [0, 15].
fn scan_best(scenario: &str, kappa: f64) -> f64 {
    let risk = |o: &dyn Objective, x: &[f64]| {
        let t = o.truth(x).expect("truth");
        t.mean + kappa * t.std
    };
    if scenario == "fig1-small" {
        let n = 200_000;
        (0..=n)
            .map(|i| risk(&TwoMinima, &[i as f64 / n as f64]))
            .fold(f64::INFINITY, f64::min)
    } else {
        let m = 800;
        let mut best = f64::INFINITY;
        for i in 0..=m {
            for j in 0..=m {
                let x = [
                    -5.0 + 15.0 * i as f64 / m as f64,
                    15.0 * j as f64 / m as f64,
                ];
                best = best.min(risk(&Branin, &x));
            }
        }
        best
    }
}

/// The sampled truth by hand: the mean and std of `repeat` episodes on the
/// truth streams 0..repeat.
fn episode_truth(scenario: &Scenario, theta: &[f64], repeat: usize) -> (f64, f64) {
    let costs: Vec<f64> = (0..repeat)
        .map(|r| {
            let mut rng = stream(TRUTH_SEED, r, Stream::Trial);
            scenario
                .objective()
                .evaluate(theta, &mut rng)
                .expect("episode")
                .cost
        })
        .collect();
    let n = repeat as f64;
    let mean = costs.iter().sum::<f64>() / n;
    let var = costs.iter().map(|c| (c - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, var.sqrt())
}

fn read(dir: &Path, name: &str) -> Vec<u8> {
    std::fs::read(dir.join(name)).unwrap_or_else(|e| panic!("{}/{name}: {e}", dir.display()))
}

#[test]
fn shards_merged_equal_one_unsharded_study() {
    let scenarios = small_scenarios();
    let settings = settings(1..=3);
    let root = tempfile::tempdir().expect("tempdir");
    let whole = root.path().join("whole");
    let started = Instant::now();
    let outcome =
        study::run(&scenarios, &settings, &whole, None, &|_| {}).expect("unsharded study");
    eprintln!(
        "unsharded: {} runs in {:.1} s",
        outcome.ran,
        started.elapsed().as_secs_f64()
    );
    assert_eq!(outcome.ran, 36);

    let sharded = root.path().join("sharded");
    let mut per_shard = Vec::new();
    for k in 1..=3 {
        let shard = Shard { index: k, count: 3 };
        let o =
            study::run(&scenarios, &settings, &sharded, Some(shard), &|_| {}).expect("shard runs");
        per_shard.push(o.ran);
    }
    eprintln!("runs per shard: {per_shard:?}");
    assert_eq!(per_shard, vec![12, 12, 12]);
    study::merge(&sharded).expect("merge");
    for table in ["summary.csv", "metrics.csv", "convergence.csv"] {
        let (a, b) = (read(&whole, table), read(&sharded, table));
        assert!(!a.is_empty());
        assert!(
            a == b,
            "{table} differs between the sharded and the unsharded study"
        );
    }

    // The metrics are scored against a truth independent of every model:
    // on the analytic scenarios no selection beats the true best, and the
    // simple regret never increases with the trials.
    let metrics: Vec<SelectionRecord> = read_csv(&whole.join("metrics.csv")).expect("metrics");
    assert_eq!(metrics.len(), 36 * KAPPAS.len());
    // vbo-plus ran its own phases (the risk EI where the scenario has EI,
    // or an ε-random draw) and is paired against the other three.
    for scenario in ["fig1-small", "branin-small"] {
        let journal = std::fs::read_to_string(
            whole.join(format!("runs/{scenario}/vbo-plus/seed1/evaluations.csv")),
        )
        .expect("the vbo-plus journal");
        let phases: Vec<&str> = journal
            .lines()
            .skip(1)
            .map(|l| l.split(',').nth(1).expect("a phase column"))
            .collect();
        assert!(phases.iter().take(6).all(|p| *p == "random"), "{phases:?}");
        assert!(phases.iter().skip(6).any(|p| *p == "risk_ei"), "{phases:?}");
        assert!(!phases.contains(&"ei"), "{phases:?}");
    }
    let markdown = String::from_utf8(read(&whole, "summary.md")).expect("UTF-8");
    assert_eq!(
        markdown
            .matches("Paired by seed: vbo-plus's regret minus the other method's")
            .count(),
        3
    );
    assert!(markdown.contains("| vbo-plus | 3 |"));
    // Every row re-scored here: the truth at its θ (the analytic formula,
    // or the mean and std of 8 episodes on the truth streams), its risk at
    // the row's own κ, and the best risk for that κ from a plain scan (a κ
    // > 0 selection scored against the κ = 0 best fails this).
    let mut scans = std::collections::BTreeMap::new();
    for m in &metrics {
        let theta: Vec<f64> = m.theta.split(';').map(|v| v.parse().expect("θ")).collect();
        let (mean, std) = match m.scenario.as_str() {
            "fig1-small" => {
                let t = TwoMinima.truth(&theta).expect("truth");
                (t.mean, t.std)
            }
            "branin-small" => {
                let t = Branin.truth(&theta).expect("truth");
                (t.mean, t.std)
            }
            _ => episode_truth(&scenarios[2], &theta, 8),
        };
        let label = format!(
            "{} {} seed {} κ {}",
            m.scenario,
            m.method.name(),
            m.seed,
            m.kappa
        );
        let near = |a: f64, b: f64| (a - b).abs() <= 1e-12 * a.abs().max(b.abs()).max(1.0);
        assert!(
            near(m.true_mean, mean),
            "{label}: true mean {} vs {mean}",
            m.true_mean
        );
        assert!(
            near(m.true_std, std),
            "{label}: true std {} vs {std}",
            m.true_std
        );
        assert!(
            near(m.true_risk, mean + m.kappa * std),
            "{label}: true risk"
        );
        assert!(near(m.regret, m.true_risk - m.best_risk), "{label}: regret");
        if m.scenario == "pendulum-small" {
            continue;
        }
        let key = (m.scenario.clone(), m.kappa.to_bits());
        let scan = *scans
            .entry(key)
            .or_insert_with(|| scan_best(&m.scenario, m.kappa));
        let tol = if m.scenario == "fig1-small" {
            1e-6
        } else {
            5e-3
        };
        assert!(
            m.best_risk <= scan + 1e-12 && scan - m.best_risk <= tol,
            "{label}: best risk {} vs scan {scan}",
            m.best_risk
        );
        assert!(m.regret > -1e-9, "{label}: regret {}", m.regret);
    }
    // The scans tell the κ apart by far more than their tolerance.
    for scenario in ["fig1-small", "branin-small"] {
        let at = |k: f64| scans[&(scenario.to_owned(), k.to_bits())];
        eprintln!("{scenario}: best risk {:?}", KAPPAS.map(|k| (k, at(k))));
        assert!((at(1.5) - at(0.0)).abs() > 0.02 && (at(-1.5) - at(0.0)).abs() > 0.02);
    }
    let convergence: Vec<ConvergenceRecord> =
        read_csv(&whole.join("convergence.csv")).expect("convergence");
    for w in convergence.windows(2) {
        let same_run = (&w[0].scenario, w[0].method, w[0].seed, w[0].kappa)
            == (&w[1].scenario, w[1].method, w[1].seed, w[1].kappa);
        if same_run {
            assert_eq!(w[1].trial, w[0].trial + 1);
            assert!(w[1].simple_regret <= w[0].simple_regret);
        }
    }

    // A rerun with another truth would mix two truths: refused.
    let mut other = settings.clone();
    other.truth.repeat = 9;
    let err = study::run(&scenarios, &other, &whole, None, &|_| {}).expect_err("other truth");
    assert!(err.to_string().contains("other truth settings"), "{err}");

    // A missing shard is refused by name.
    std::fs::remove_dir_all(sharded.join("shard-2-of-3")).expect("remove a shard");
    let err = study::merge(&sharded).expect_err("a shard is missing");
    assert!(err.to_string().contains("missing shards 2/3"), "{err}");
}

fn finished_runs(out: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut found = Vec::new();
    let mut stack = vec![out.join("runs")];
    while let Some(dir) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for e in entries.flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.file_name().is_some_and(|n| n == "run.csv") {
                found.push((p.clone(), std::fs::read(&p).expect("reads")));
            }
        }
    }
    found.sort();
    found
}

#[test]
fn a_killed_study_reruns_only_the_unfinished_runs() {
    let dir = tempfile::tempdir().expect("tempdir");
    let file = dir.path().join("fig1-small.toml");
    std::fs::write(&file, small("fig1-synthetic-vbo.toml", "fig1-small", 6, 4)).expect("write");
    let out = dir.path().join("study");
    let args = |out: &Path| {
        let mut c = Command::new(env!("CARGO_BIN_EXE_vbo"));
        c.arg("study")
            .arg(&file)
            .args(["--seeds", "1..8", "--out"])
            .arg(out)
            .stdout(Stdio::null())
            .stderr(Stdio::piped());
        c
    };
    let mut child = args(&out).spawn().expect("starts vbo study");
    // Wait for the event, not a clock: the study reports each run on stderr
    // after its run.csv is written; kill it after the fourth.
    let stderr = child.stderr.take().expect("piped stderr");
    let finished = BufReader::new(stderr)
        .lines()
        .map_while(Result::ok)
        .filter(|line| line.starts_with("finished "))
        .take(4)
        .count();
    assert_eq!(finished, 4, "the study ended before four runs finished");
    child.kill().expect("kill");
    child.wait().expect("wait");
    let before = finished_runs(&out);
    eprintln!("killed after {} of 24 runs", before.len());
    assert!(before.len() >= 4 && before.len() < 24, "{}", before.len());

    let rerun = args(&out).output().expect("reruns");
    assert!(rerun.status.success());
    let log = String::from_utf8_lossy(&rerun.stderr);
    eprintln!("{log}");
    assert!(
        log.contains(&format!("24 runs, {} finished before", before.len())),
        "{log}"
    );
    assert!(
        log.contains(&format!("({} run now)", 24 - before.len())),
        "{log}"
    );
    // A finished run is never redone: its run.csv (with its wall time) is
    // untouched.
    let after = finished_runs(&out);
    assert_eq!(after.len(), 24);
    for (path, bytes) in &before {
        let now = after.iter().find(|(p, _)| p == path).expect("still there");
        assert!(&now.1 == bytes, "{} was rewritten", path.display());
    }
    // And the study, interrupted or not, is the same study.
    let uninterrupted = dir.path().join("uninterrupted");
    let status = args(&uninterrupted).status().expect("runs");
    assert!(status.success());
    assert!(read(&out, "summary.csv") == read(&uninterrupted, "summary.csv"));

    // A finished run scored against another true best (a folder from before
    // the truth changed) is refused, not mixed into the tables.
    let metrics = before[0].0.with_file_name("metrics.csv");
    let text = std::fs::read_to_string(&metrics).expect("metrics");
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    let column = lines[0]
        .split(',')
        .position(|h| h == "best_risk")
        .expect("a best_risk column");
    let mut fields: Vec<String> = lines[1].split(',').map(str::to_owned).collect();
    fields[column] = "0.25".to_owned();
    lines[1] = fields.join(",");
    std::fs::write(&metrics, lines.join("\n") + "\n").expect("edit");
    let stale = args(&out).output().expect("reruns");
    assert!(!stale.status.success());
    let log = String::from_utf8_lossy(&stale.stderr);
    assert!(log.contains("scored against a true best of 0.25"), "{log}");
}

/// `vbo study --workers W` (issue #19's batching cost is measured this way):
/// every run is `vbo run --workers W`'s, byte for byte, not the
/// one-at-a-time run, and a folder holds one W.
#[test]
fn a_study_with_workers_runs_every_run_in_batches_of_w() {
    use vbo::experiment::{self, RunOptions};
    let scenario = parse(&small("fig1-synthetic-vbo.toml", "fig1-small", 4, 4));
    let mut batched = settings(1..=1);
    batched.methods = vec![Method::Vbo];
    batched.workers = 2;
    let root = tempfile::tempdir().expect("tempdir");
    let out = root.path().join("study-w2");
    study::run(
        std::slice::from_ref(&scenario),
        &batched,
        &out,
        None,
        &|_| {},
    )
    .expect("study at W = 2");
    let journal = read(&out.join("runs/fig1-small/vbo/seed1"), "evaluations.csv");

    let variant = Method::Vbo.variant(&scenario);
    let by_hand = |workers: usize| {
        let dir = root.path().join(format!("run-w{workers}"));
        let options = RunOptions {
            seed: 1,
            out: dir.clone(),
            resume: false,
            force: false,
            stop: None,
        };
        experiment::run_batched(&variant, &options, workers, &mut |_| {}).expect("run");
        read(&dir, "evaluations.csv")
    };
    assert!(
        journal == by_hand(2),
        "the study's run is not `vbo run --workers 2`'s"
    );
    assert!(journal != by_hand(1), "W = 2 gave the one-at-a-time run");

    // The finished runs are skipped on a rerun, so another W is refused
    // rather than mixed in.
    let err = study::run(&[scenario], &settings(1..=1), &out, None, &|_| {})
        .expect_err("a W = 1 rerun into a W = 2 folder");
    assert!(err.to_string().contains("workers = 2"), "{err}");
}
