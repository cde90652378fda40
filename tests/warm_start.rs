//! Warm starts (issue #19, `[surrogate] warm_start = true`): the record of a
//! fit converts to the next fit's start in original units, each Λ entry
//! follows its point, a fit from its own record loses nothing, and a run
//! that warm-starts is reproduced bit for bit by `--resume` and by the
//! hand path, which read the fits back from `fits.jsonl`.

use std::path::Path;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use vbo::experiment::{self, RunOptions};
use vbo::surrogate::fit::FitSettings;
use vbo::surrogate::model::{Model, SurrogateKind, WarmStart};
use vbo::surrogate::vhgp::{Layout, Vhgp, VhgpError};

/// A noisy 1-D data set: a dip and a noise std growing along x.
fn data(n: usize, seed: u64) -> (Vec<Vec<f64>>, Vec<f64>) {
    use rand::Rng;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let x: Vec<Vec<f64>> = (0..n).map(|i| vec![2.0 * i as f64 / n as f64]).collect();
    let y = x
        .iter()
        .map(|t| {
            let noise: f64 = rng.gen::<f64>() - 0.5;
            10.0 - 4.0 * (-(t[0] - 1.2).powi(2) / 0.05).exp() + (0.1 + t[0]) * noise
        })
        .collect();
    (x, y)
}

fn fit(kind: SurrogateKind, x: &[Vec<f64>], y: &[f64], warm: Option<&WarmStart>) -> Model {
    let settings = FitSettings {
        restarts: 3,
        ..FitSettings::default()
    };
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    Model::fit_from(
        warm,
        kind,
        vec!["x".to_owned()],
        &[(0.0, 2.0)],
        Vec::new(),
        x,
        y,
        &settings,
        &mut rng,
    )
    .expect("fits")
}

fn unit(x: &[Vec<f64>]) -> Vec<Vec<f64>> {
    x.iter().map(|t| vec![t[0] / 2.0]).collect()
}

fn std_of(y: &[f64]) -> f64 {
    let m = y.iter().sum::<f64>() / y.len() as f64;
    (y.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (y.len() - 1) as f64).sqrt()
}

#[test]
fn the_start_keeps_the_fit_in_original_units_and_each_lambda_with_its_point() {
    let (x, y) = data(20, 3);
    let model = fit(SurrogateKind::Vhgp, &x, &y, None);
    let record = model.warm_start(20);
    let v = model.vhgp().expect("a vhgp");
    assert_eq!(record.log_lambda.len(), 20);
    for (l, lambda) in record.log_lambda.iter().zip(v.lambda()) {
        assert_eq!(*l, lambda.ln());
    }
    // The next data set: two new trials, one of them first, the old ones
    // reversed, so every entry must be found by its point.
    let (mut x2, mut y2) = (x.clone(), y.clone());
    x2.reverse();
    y2.reverse();
    x2.insert(0, vec![0.37]);
    y2.insert(0, 14.0);
    x2.push(vec![1.91]);
    y2.push(6.5);
    let std2 = std_of(&y2);
    let start = record
        .start(SurrogateKind::Vhgp, &unit(&x2), std2)
        .expect("a start");
    assert_eq!(start.len(), 22 + 2 + 3);
    assert_eq!(start[0], 0.5_f64.ln());
    assert_eq!(start[21], 0.5_f64.ln());
    for i in 0..20 {
        assert_eq!(
            start[1 + i],
            v.lambda()[19 - i].ln(),
            "entry of old point {i}"
        );
    }
    // In original units: σ_f² std² and the noise variance e^{μ₀} std² are
    // the record's; the length scales and σ_g² do not move.
    let std1 = std_of(&y);
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * (1.0 + b.abs());
    assert!(close(
        start[22].exp() * std2 * std2,
        v.kf().variance() * std1 * std1
    ));
    assert!(close(
        start[26].exp() * std2 * std2,
        v.mu0().exp() * std1 * std1
    ));
    assert!(close(start[23].exp(), v.kf().lengthscales()[0]));
    assert!(close(start[24].exp(), v.kg().variance()));
    // Another surrogate or dimension gives no start.
    assert!(record.start(SurrogateKind::Gp, &unit(&x2), std2).is_none());
    let two_d: Vec<Vec<f64>> = x2.iter().map(|t| vec![t[0], 0.5]).collect();
    assert!(record.start(SurrogateKind::Vhgp, &two_d, std2).is_none());
}

#[test]
fn a_gp_start_rescales_its_signal_and_noise() {
    let (x, y) = data(15, 5);
    let model = fit(SurrogateKind::Gp, &x, &y, None);
    let record = model.warm_start(15);
    assert!(record.log_lambda.is_empty());
    let (x2, y2): (Vec<Vec<f64>>, Vec<f64>) = (x[..12].to_vec(), y[..12].to_vec());
    let std2 = std_of(&y2);
    let start = record
        .start(SurrogateKind::Gp, &unit(&x2), std2)
        .expect("a start");
    let std1 = std_of(&y);
    let gp = model.gp().expect("a gp");
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * (1.0 + b.abs());
    assert!(close(
        start[0].exp() * std2 * std2,
        gp.kernel().variance() * std1 * std1
    ));
    assert!(close(start[1].exp(), gp.kernel().lengthscales()[0]));
    assert!(close(
        start[2].exp() * std2 * std2,
        gp.noise_variance() * std1 * std1
    ));
}

#[test]
fn a_fit_warm_started_from_its_own_optimum_is_at_least_as_good() {
    let (x, y) = data(25, 7);
    for kind in [SurrogateKind::Vhgp, SurrogateKind::Gp] {
        let cold = fit(kind, &x, &y, None);
        let warm = fit(kind, &x, &y, Some(&cold.warm_start(25)));
        let value = |m: &Model| match m.vhgp() {
            Some(v) => v.bound_with_priors(),
            None => m.gp().expect("a gp").evidence_with_priors(),
        };
        println!("{kind:?}: cold {} warm {}", value(&cold), value(&warm));
        assert!(value(&warm) >= value(&cold) - 1e-6, "{kind:?}");
    }
}

/// Fig. 1's problem, short: 6 random trials, 6 EI trials, warm starts on.
const WARM_RUN: &str = r#"
name = "warm-run"

[objective]
kind = "two_minima"

[[parameters]]
name = "x"
low = 0.0
high = 1.0

[surrogate]
kind = "vhgp"
restarts = 3
warm_start = true

[[phases]]
kind = "random"
count = 6

[[phases]]
kind = "ei"
count = 6
xi = 0.1

[acquisition]
restarts = 5

[report]
kappas = [1.5, -1.5]
"#;

fn run(text: &str, dir: &Path, resume: bool) {
    let scenario = vbo::Scenario::parse(text, "warm-run.toml").expect("scenario");
    let options = RunOptions {
        seed: 2,
        out: dir.to_owned(),
        resume,
        force: false,
        stop: None,
    };
    experiment::run(&scenario, &options, &mut |_| {}).expect("runs");
}

fn read(dir: &Path, name: &str) -> Vec<u8> {
    std::fs::read(dir.join(name)).expect("reads")
}

#[test]
fn a_warm_started_run_resumes_and_hands_over_bit_for_bit() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let whole = tmp.path().join("whole");
    run(WARM_RUN, &whole, false);
    let fits = String::from_utf8(read(&whole, "fits.jsonl")).expect("utf-8");
    let records: Vec<WarmStart> = fits
        .lines()
        .map(|l| serde_json::from_str(l).expect("a record"))
        .collect();
    // One record per EI trial, made with the trials before it.
    assert_eq!(
        records.iter().map(|r| r.trials).collect::<Vec<_>>(),
        vec![6, 7, 8, 9, 10, 11]
    );
    // The same scenario without warm starts chooses otherwise.
    let cold = tmp.path().join("cold");
    run(&WARM_RUN.replace("warm_start = true", ""), &cold, false);
    assert!(!cold.join("fits.jsonl").exists());
    assert_ne!(read(&whole, "model.json"), read(&cold, "model.json"));

    // Cut after trial 9, with the record of the fit for trial 10 written
    // (a crash between the fit and the trial's row) and a torn line.
    let cut = tmp.path().join("cut");
    std::fs::create_dir_all(&cut).expect("mkdir");
    let journal = String::from_utf8(read(&whole, "evaluations.csv")).expect("utf-8");
    let kept: Vec<&str> = journal.lines().take(10).collect();
    std::fs::write(cut.join("evaluations.csv"), kept.join("\n") + "\n").expect("writes");
    std::fs::copy(whole.join("vbo-run.json"), cut.join("vbo-run.json")).expect("copies");
    let lines: Vec<&str> = fits.lines().collect();
    let torn = &lines[5][..40];
    std::fs::write(cut.join("fits.jsonl"), lines[..4].join("\n") + "\n" + torn).expect("writes");
    run(WARM_RUN, &cut, true);
    for name in ["evaluations.csv", "model.json", "selections.csv"] {
        assert!(read(&whole, name) == read(&cut, name), "{name} differs");
    }
    // The torn line is gone, and the fit for trial 10, made again, is the
    // same record as the one before the crash.
    let resumed = std::fs::read_to_string(cut.join("fits.jsonl")).expect("reads");
    let expected: Vec<&str> = lines[..4].iter().chain(&lines[3..]).copied().collect();
    assert!(
        resumed == expected.join("\n") + "\n",
        "fits.jsonl: {resumed}"
    );

    // `vbo select --scenario --data` on the finished journal, with its
    // fits beside it, refits the run's final model.
    let scenario = vbo::Scenario::parse(WARM_RUN, "warm-run.toml").expect("scenario");
    let (model, _, _) = experiment::hand::select_from_journal(
        &scenario,
        &whole.join("evaluations.csv"),
        2,
        vbo::acquisition::SelectionRule::Cb,
        &[1.5],
        None,
    )
    .expect("selects");
    let saved = Model::load(&whole.join("model.json")).expect("loads");
    let bound = |m: &Model| m.vhgp().expect("a vhgp").bound_with_priors().to_bits();
    assert_eq!(bound(&model), bound(&saved));

    // By hand: the first 8 trials and the fits made for them; `suggest`
    // (a new process each time in real use) gives the run's trial 9.
    let hand = tmp.path().join("hand");
    std::fs::create_dir_all(&hand).expect("mkdir");
    let first: Vec<&str> = journal.lines().take(9).collect();
    std::fs::write(hand.join("evaluations.csv"), first.join("\n") + "\n").expect("writes");
    std::fs::write(hand.join("fits.jsonl"), lines[..2].join("\n") + "\n").expect("writes");
    let (next, _) =
        experiment::hand::suggest_next(&scenario, &hand.join("evaluations.csv"), 2).expect("next");
    let ninth: Vec<&str> = journal.lines().nth(9).expect("row 9").split(',').collect();
    assert_eq!(next.iteration, 9);
    assert_eq!(
        next.suggestion.theta,
        vec![ninth[2].parse::<f64>().expect("x")]
    );
    assert_eq!(
        std::fs::read_to_string(hand.join("fits.jsonl")).expect("reads"),
        lines[..3].join("\n") + "\n"
    );
}

#[test]
fn a_journal_folder_starts_from_the_latest_record_below_it_and_a_new_run_empties_it() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let whole = tmp.path().join("whole");
    run(WARM_RUN, &whole, false);
    let fits = std::fs::read_to_string(whole.join("fits.jsonl")).expect("reads");
    let lines: Vec<&str> = fits.lines().collect();
    let journal = std::fs::read_to_string(whole.join("evaluations.csv")).expect("reads");
    let scenario = vbo::Scenario::parse(WARM_RUN, "warm-run.toml").expect("scenario");

    // Nine trials; records for 6..10 (10 and 9 above and at the count) and
    // a repeat of 6 last: the session starts from the record of 8.
    let hand = tmp.path().join("hand");
    std::fs::create_dir_all(&hand).expect("mkdir");
    let data = hand.join("evaluations.csv");
    let first: Vec<&str> = journal.lines().take(10).collect();
    std::fs::write(&data, first.join("\n") + "\n").expect("writes");
    let mut file: Vec<&str> = lines[..5].to_vec();
    file.push(lines[0]);
    std::fs::write(hand.join("fits.jsonl"), file.join("\n") + "\n").expect("writes");
    let session =
        experiment::session::Session::from_scenario(&scenario, 2, Some(&data)).expect("opens");
    let record: WarmStart = serde_json::from_str(lines[2]).expect("a record");
    assert_eq!(session.optimizer().warm_start(), Some(&record));

    // Without the file: no record, and no error.
    std::fs::remove_file(hand.join("fits.jsonl")).expect("removes");
    let session = experiment::session::Session::from_scenario(&scenario, 2, Some(&data))
        .expect("opens without fits.jsonl");
    assert_eq!(session.optimizer().warm_start(), None);

    // A damaged complete line is refused with its line number.
    std::fs::write(
        hand.join("fits.jsonl"),
        format!("{}\n{{\"trials\": 7}}\n", lines[0]),
    )
    .expect("writes");
    let refused = experiment::session::Session::from_scenario(&scenario, 2, Some(&data))
        .expect_err("a damaged record");
    assert!(
        matches!(
            &refused,
            experiment::ExperimentError::Resume { line: 2, .. }
        ),
        "{refused}"
    );

    // A new run over a folder that holds another run's fits starts afresh:
    // its file is the clean run's, and a run without warm starts empties it.
    let stale = tmp.path().join("stale");
    std::fs::create_dir_all(&stale).expect("mkdir");
    std::fs::write(stale.join("fits.jsonl"), format!("{}\n", lines[5])).expect("writes");
    run(WARM_RUN, &stale, false);
    assert!(read(&stale, "fits.jsonl") == read(&whole, "fits.jsonl"));
    let cold = tmp.path().join("cold-over-stale");
    std::fs::create_dir_all(&cold).expect("mkdir");
    std::fs::write(cold.join("fits.jsonl"), format!("{}\n", lines[5])).expect("writes");
    run(&WARM_RUN.replace("warm_start = true", ""), &cold, false);
    assert_eq!(read(&cold, "fits.jsonl"), Vec::<u8>::new());
}

#[test]
fn a_record_of_another_shape_gives_no_start() {
    let record = |surrogate, dim: usize, hyper: usize| WarmStart {
        trials: 3,
        surrogate,
        z: vec![vec![0.25; dim], vec![0.5; dim], vec![0.75; dim]],
        log_lambda: vec![-0.5; 3],
        hyper: vec![0.1; hyper],
        cost_std: 2.0,
    };
    let points = |dim: usize| vec![vec![0.5; dim], vec![0.1; dim]];
    // A 2-D VHGP record: 2D + 3 = 7 hyperparameters, a GP's D + 2 = 4.
    let vhgp = record(SurrogateKind::Vhgp, 2, 7);
    let start = vhgp
        .start(SurrogateKind::Vhgp, &points(2), 1.0)
        .expect("a start");
    assert_eq!(start.len(), 2 + 7);
    assert_eq!(&start[..2], &[-0.5, 0.5_f64.ln()]);
    let gp = record(SurrogateKind::Gp, 2, 4);
    assert_eq!(
        gp.start(SurrogateKind::Gp, &points(2), 1.0)
            .map(|s| s.len()),
        Some(4)
    );
    assert!(vhgp.start(SurrogateKind::Gp, &points(2), 1.0).is_none());
    assert!(gp.start(SurrogateKind::Vhgp, &points(2), 1.0).is_none());
    assert!(vhgp.start(SurrogateKind::Vhgp, &points(3), 1.0).is_none());
    // A record whose hyperparameters do not fit its own points (a
    // hand-edited file) is ignored, not passed on to fail the fit.
    for bad in [6, 8] {
        let broken = record(SurrogateKind::Vhgp, 2, bad);
        assert!(broken.start(SurrogateKind::Vhgp, &points(2), 1.0).is_none());
    }
    // No standardization to rescale from: no start.
    assert!(vhgp.start(SurrogateKind::Vhgp, &points(2), 0.0).is_none());
}

/// A start that does not have the bound's layout for the data is refused,
/// not clamped or read as another layout's parameters.
#[test]
fn a_start_of_the_wrong_length_is_refused() {
    let (x, y) = data(8, 3);
    let settings = FitSettings {
        restarts: 1,
        ..FitSettings::default()
    };
    let len = Layout { n: 8, d: 1 }.len();
    for wrong in [len - 1, len + 1] {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let got = Vhgp::fit_from(&x, &y, &settings, Some(&vec![0.0; wrong]), &mut rng);
        assert!(
            matches!(&got, Err(VhgpError::Parameters(m)) if m.contains(&format!("{wrong} values"))),
            "{wrong}: {got:?}"
        );
    }
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    assert!(Vhgp::fit_from(&x, &y, &settings, Some(&vec![0.0; len]), &mut rng).is_ok());
}
