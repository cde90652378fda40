//! Trials that fail: every failure is recorded in the journal with its
//! reason, and the run goes on (or stops) per the scenario's `[failures]`
//! policy; resuming reproduces an uninterrupted run, retries included.

use std::path::Path;
use std::process::Command;

use vbo::experiment::journal::{read, Row};
use vbo::experiment::{self, ExperimentError, RunOptions};
use vbo::optimizer::{
    AcquisitionSettings, FailurePolicy, OptimizerSettings, Selection, SurrogateKind,
    SurrogateSettings,
};
use vbo::scenario::{Report, Scenario};
use vbo::surrogate::model::Model;

/// The Fig. 1 problem with trials failing at `rate`, 12 random trials and
/// 18 of EI, and the given `[failures]` section.
fn scenario(rate: f64, failures: &str) -> Scenario {
    let text = format!(
        r#"
name = "flaky"

[objective]
kind = "two_minima"
failure_rate = {rate}

[[parameters]]
name = "x"
low = 0.0
high = 1.0

[surrogate]
kind = "vhgp"
restarts = 3

[[phases]]
kind = "random"
count = 12

[[phases]]
kind = "ei"
count = 18
xi = 1.0
epsilon = 0.2

[acquisition]
restarts = 10

[report]
kappas = [1.0]

{failures}
"#
    );
    Scenario::parse(&text, "flaky.toml").expect("valid scenario")
}

fn run(s: &Scenario, out: &Path, resume: bool) -> Result<(), ExperimentError> {
    let options = RunOptions {
        seed: 3,
        out: out.to_owned(),
        resume,
        force: false,
        stop: None,
    };
    experiment::run(s, &options, &mut |_| {}).map(|_| ())
}

fn rows(s: &Scenario, out: &Path) -> Vec<Row> {
    let layout = experiment::journal_layout(s);
    read(&out.join("evaluations.csv"), &layout)
        .expect("journal")
        .rows
}

fn failed(rows: &[Row]) -> Vec<&Row> {
    rows.iter().filter(|r| r.failure.is_some()).collect()
}

fn text(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn about_one_trial_in_ten_fails_and_successes_keep_their_costs() {
    let dir = tempfile::tempdir().expect("tempdir");
    let random_only = |rate: f64| {
        let s = scenario(rate, "[failures]\npolicy = \"skip\"");
        // 300 random trials, then the final fit only; the GP's is quick at
        // N = 300.
        let settings = OptimizerSettings::builder()
            .parameter("x", 0.0, 1.0)
            .phase(Selection::Random, 300)
            .surrogate(SurrogateSettings {
                kind: SurrogateKind::Gp,
                restarts: 3,
                ..SurrogateSettings::default()
            })
            .failures(FailurePolicy::Skip)
            .build()
            .expect("settings");
        s.with_settings(settings)
    };
    let (flaky, steady) = (random_only(0.1), random_only(0.0));
    run(&flaky, &dir.path().join("flaky"), false).expect("flaky run");
    run(&steady, &dir.path().join("steady"), false).expect("steady run");
    let (a, b) = (
        rows(&flaky, &dir.path().join("flaky")),
        rows(&steady, &dir.path().join("steady")),
    );
    assert_eq!(a.len(), 300);
    let n = failed(&a).len();
    // Binomial(300, 0.1): mean 30, std 5.2; [12, 48] is beyond 3.4 std.
    assert!((12..=48).contains(&n), "{n} failures in 300");
    for (r, s) in a.iter().zip(&b) {
        assert_eq!(r.theta, s.theta, "random policies depend only on the index");
        match &r.failure {
            None => assert_eq!(r.cost, s.cost, "trial {}", r.iteration),
            Some(why) => {
                assert!(why.contains("injected failure"), "{why}");
                assert_eq!(r.cost, None);
            }
        }
    }
}

#[test]
fn skip_leaves_failed_trials_out_of_the_model() {
    let dir = tempfile::tempdir().expect("tempdir");
    let s = scenario(0.1, "[failures]\npolicy = \"skip\"");
    run(&s, dir.path(), false).expect("the run goes on");
    let rows = rows(&s, dir.path());
    assert_eq!(rows.len(), s.trials());
    let failures = failed(&rows);
    assert!(!failures.is_empty(), "seed 3 must meet a failure");
    let model = Model::load(&dir.path().join("model.json")).expect("model");
    let costs: Vec<f64> = rows.iter().filter_map(|r| r.cost).collect();
    assert_eq!(model.y(), costs.as_slice());
    assert_eq!(model.y().len(), rows.len() - failures.len());

    // Every reader of the journal leaves them out the same way.
    let journal = dir.path().join("evaluations.csv");
    let data =
        vbo::experiment::dataset::read_trials(&journal, &["x".to_owned()]).expect("vbo fit --data");
    assert_eq!(data.y, costs);
    let plotted = vbo::plot::convergence::load(dir.path()).expect("convergence");
    let iterations: Vec<usize> = rows
        .iter()
        .filter(|r| r.cost.is_some())
        .map(|r| r.iteration)
        .collect();
    let steps: Vec<usize> = plotted.steps.iter().map(|s| s.iteration).collect();
    assert_eq!(steps, iterations);
}

#[test]
fn penalty_records_the_penalty_cost_and_the_model_learns_it() {
    let dir = tempfile::tempdir().expect("tempdir");
    let s = scenario(0.1, "[failures]\npolicy = \"penalty\"\npenalty = 3.0");
    run(&s, dir.path(), false).expect("the run goes on");
    let rows = rows(&s, dir.path());
    let failures = failed(&rows);
    assert!(!failures.is_empty());
    assert!(failures.iter().all(|r| r.cost == Some(3.0)));
    let model = Model::load(&dir.path().join("model.json")).expect("model");
    assert_eq!(model.y().len(), rows.len());
    assert_eq!(
        model.y().iter().filter(|&&y| y == 3.0).count(),
        failures.len()
    );
}

#[test]
fn retry_runs_the_failed_policy_again_and_resumes_exactly() {
    let dir = tempfile::tempdir().expect("tempdir");
    // A high rate, so that some policies fail more than once in a row.
    let s = scenario(0.45, "[failures]\npolicy = \"retry\"\nretries = 2");
    let whole = dir.path().join("whole");
    run(&s, &whole, false).expect("the run goes on");
    let rows = rows(&s, &whole);
    assert_eq!(rows.len(), s.trials());
    let mut run_length = 0;
    for (i, r) in rows.iter().enumerate() {
        // Failed tries of the same policy in a row, this one included.
        let retried = r.phase == "retry";
        if retried {
            let before = &rows[i - 1];
            assert!(
                before.failure.is_some(),
                "row {}: a retry follows a failure",
                i + 2
            );
            assert_eq!(before.theta, r.theta, "row {}: the same policy", i + 2);
        }
        run_length = match (&r.failure, retried) {
            (Some(_), true) => run_length + 1,
            (Some(_), false) => 1,
            (None, _) => 0,
        };
        assert!(run_length <= 3, "row {}: at most 1 + 2 tries", i + 2);
        let next_is_retry = rows.get(i + 1).is_some_and(|n| n.phase == "retry");
        if i + 1 < rows.len() {
            assert_eq!(
                next_is_retry,
                (1..=2).contains(&run_length),
                "row {}: a failure is retried while tries remain",
                i + 2
            );
        }
    }
    assert!(
        rows.windows(3)
            .any(|w| w.iter().all(|r| r.failure.is_some()) && w[2].phase == "retry"),
        "the scenario must exercise a policy failing three times"
    );

    // Cut the journal after each kind of failure and resume: the pending
    // retry is recovered from the rows.
    let csv = text(&whole.join("evaluations.csv"));
    let lines: Vec<&str> = csv.lines().collect();
    let cuts: Vec<usize> = (1..rows.len())
        .filter(|&i| rows[i - 1].failure.is_some())
        .take(4)
        .collect();
    assert!(cuts.len() >= 2);
    for cut in cuts {
        let part = dir.path().join(format!("cut{cut}"));
        std::fs::create_dir_all(&part).expect("mkdir");
        let kept: String = lines[..=cut].iter().map(|l| format!("{l}\n")).collect();
        std::fs::write(part.join("evaluations.csv"), kept).expect("write");
        run(&s, &part, true).expect("resume");
        for file in ["evaluations.csv", "model.json", "selections.csv"] {
            assert_eq!(
                text(&part.join(file)),
                text(&whole.join(file)),
                "{file} after resuming at trial {}",
                cut + 1
            );
        }
    }
}

#[test]
fn stop_records_the_failure_and_resume_goes_on_as_skip_would() {
    let dir = tempfile::tempdir().expect("tempdir");
    let stop = scenario(0.1, "");
    let skip = scenario(0.1, "[failures]\npolicy = \"skip\"");
    let (a, b) = (dir.path().join("stop"), dir.path().join("skip"));
    run(&skip, &b, false).expect("skip run");
    let mut stops = 0;
    let mut resume = false;
    loop {
        match run(&stop, &a, resume) {
            Ok(()) => break,
            Err(e) => {
                let message = e.to_string();
                assert!(
                    matches!(e, ExperimentError::Stopped { .. })
                        && message.contains("recorded in the journal")
                        && message.contains("--resume"),
                    "{message}"
                );
                let last = rows(&stop, &a).pop().expect("a row");
                assert!(last.failure.is_some(), "the failed trial is the last row");
                stops += 1;
                resume = true;
            }
        }
    }
    assert_eq!(stops, failed(&rows(&skip, &b)).len());
    assert_eq!(
        text(&a.join("evaluations.csv")),
        text(&b.join("evaluations.csv"))
    );
}

#[test]
fn failure_settings_are_validated_by_name_and_line() {
    let base = |section: &str| {
        format!(
            "name = \"t\"\n[objective]\nkind = \"two_minima\"\n[[parameters]]\nname = \"x\"\nlow = 0.0\nhigh = 1.0\n[surrogate]\nkind = \"vhgp\"\n[[phases]]\nkind = \"random\"\ncount = 3\n{section}"
        )
    };
    let cases = [
        ("[failures]\npolicy = \"penalty\"\n", "failures.penalty", 14),
        (
            "[failures]\npolicy = \"skip\"\nretries = 2\n",
            "failures.retries",
            15,
        ),
        (
            "[failures]\npolicy = \"retry\"\npenalty = 1.0\n",
            "failures.penalty",
            15,
        ),
        (
            "[failures]\npolicy = \"retry\"\nretries = 0\n",
            "failures.retries",
            15,
        ),
        (
            "[failures]\npolicy = \"penalty\"\npenalty = nan\n",
            "failures.penalty",
            15,
        ),
    ];
    for (section, key, line) in cases {
        let err = Scenario::parse(&base(section), "t.toml").expect_err(section);
        let message = err.to_string();
        assert!(
            message.contains(&format!("t.toml:{line}: `{key}`")),
            "{section}: {message}"
        );
    }
    let err = Scenario::parse(&base("[failures]\npolicy = \"sometimes\"\n"), "t.toml")
        .expect_err("unknown policy");
    assert!(err.to_string().contains("sometimes"), "{err}");
    let flaky = base("").replace("two_minima\"", "two_minima\"\nfailure_rate = 1.5");
    let err = Scenario::parse(&flaky, "t.toml").expect_err("rate above 1");
    assert!(err.to_string().contains("failure_rate"), "{err}");
    // The key's own line, and a huge rate in its short form.
    let huge = base("").replace("two_minima\"", "two_minima\"\nfailure_rate = 1e300");
    let line = huge
        .lines()
        .position(|l| l.starts_with("failure_rate"))
        .expect("written")
        + 1;
    let err = Scenario::parse(&huge, "t.toml").expect_err("rate above 1");
    let message = err.to_string();
    assert!(message.contains(&format!("t.toml:{line}:")), "{message}");
    assert!(message.contains("got 1e300"), "{message}");
}

#[test]
fn a_trial_run_by_hand_can_be_recorded_as_failed() {
    let dir = tempfile::tempdir().expect("tempdir");
    let toml = dir.path().join("hand.toml");
    std::fs::write(
        &toml,
        "name = \"hand\"\n[objective]\nkind = \"external\"\n[[parameters]]\nname = \"x\"\nlow = 0.0\nhigh = 1.0\n[surrogate]\nkind = \"gp\"\n[[phases]]\nkind = \"random\"\ncount = 3\n[failures]\npolicy = \"retry\"\n",
    )
    .expect("write");
    let data = dir.path().join("evaluations.csv");
    let vbo = |args: &[&str]| {
        let out = Command::new(env!("CARGO_BIN_EXE_vbo"))
            .args(args)
            .arg("--scenario")
            .arg(&toml)
            .arg("--data")
            .arg(&data)
            .output()
            .expect("vbo runs");
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8_lossy(&out.stdout).into_owned()
    };
    vbo(&["observe", "--at", "0.25", "--cost", "1.5"]);
    vbo(&["observe", "--at", "0.5", "--failed", "the rig faulted"]);
    let next = vbo(&["suggest"]);
    assert_eq!(next.lines().nth(1), Some("3,retry,0.5"), "{next}");
    assert_eq!(
        text(&data),
        "iteration,phase,x,cost,failure\n1,manual,0.25,1.5,\n2,manual,0.5,,the rig faulted\n"
    );
}

#[test]
fn failed_confirmation_trials_are_recorded_not_fatal() {
    let dir = tempfile::tempdir().expect("tempdir");
    let s = scenario(0.3, "");
    let settings = OptimizerSettings::builder()
        .parameter("x", 0.0, 1.0)
        .phase(Selection::Random, 12)
        .phase(
            Selection::Ei {
                xi: 1.0,
                epsilon: 0.2,
            },
            1,
        )
        .surrogate(SurrogateSettings {
            restarts: 3,
            ..SurrogateSettings::default()
        })
        .acquisition(AcquisitionSettings {
            restarts: 10,
            ..AcquisitionSettings::default()
        })
        .build()
        .expect("settings");
    let s = s.with_settings(settings).with_report(Report {
        kappas: vec![1.0],
        trials: 20,
        ..Report::default()
    });
    // The search itself must not fail for this check: stop at the first
    // failure, resume until done; the confirmation never stops the run.
    let mut resume = false;
    while let Err(e) = run(&s, dir.path(), resume) {
        assert!(matches!(e, ExperimentError::Stopped { .. }), "{e}");
        resume = true;
    }
    let csv = text(&dir.path().join("selection_trials.csv"));
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("kappa,trial,x,cost,failure"));
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 20);
    let failed: Vec<&Vec<&str>> = rows.iter().filter(|r| !r[4].is_empty()).collect();
    assert!(!failed.is_empty(), "rate 0.3 over 20 trials");
    assert!(failed
        .iter()
        .all(|r| r[3].is_empty() && r[4].contains("injected")));
    assert!(rows
        .iter()
        .filter(|r| r[4].is_empty())
        .all(|r| r[3].parse::<f64>().is_ok_and(f64::is_finite)));
}
