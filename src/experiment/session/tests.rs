//! The session's own tests: ask/tell against the journal `vbo run` and
//! the command line write.

use super::*;
use crate::experiment::{self, RunOptions};

/// Fig. 1's problem, small enough for a unit test.
const SCENARIO: &str = r#"
name = "session"
[objective]
kind = "two_minima"
[[parameters]]
name = "x"
low = 0.0
high = 1.0
[surrogate]
kind = "vhgp"
restarts = 2
[[phases]]
kind = "random"
count = 5
[[phases]]
kind = "ei"
count = 3
xi = 1.0
epsilon = 0.25
[acquisition]
restarts = 3
nodes = 20
[report]
kappas = [1.5, -1.5]
"#;

fn scenario() -> Scenario {
    Scenario::parse(SCENARIO, "session.toml").expect("valid scenario")
}

#[test]
fn told_a_runs_costs_it_rewrites_its_journal_and_selections() {
    let dir = tempfile::tempdir().expect("temp dir");
    let scenario = scenario();
    let options = RunOptions {
        seed: 3,
        out: dir.path().join("run"),
        resume: false,
        force: false,
        stop: None,
    };
    experiment::run(&scenario, &options, &mut |_| {}).expect("run");
    let run = options.out.join("evaluations.csv");
    let layout = experiment::journal_layout(&scenario);
    let rows = journal::read(&run, &layout).expect("journal").rows;

    let mine = dir.path().join("evaluations.csv");
    let mut session = Session::from_scenario(&scenario, 3, Some(&mine)).expect("session");
    for row in &rows {
        let s = session.suggest().expect("suggest");
        assert_eq!(s.theta, row.theta);
        let cost = row.cost.expect("a cost");
        session
            .observe(&s.theta, &Outcome::Cost(cost))
            .expect("observe");
    }
    let read = |p: &Path| std::fs::read(p).expect("read");
    assert_eq!(read(&mine), read(&run));
    let model = session.fit().expect("fit");
    let selections = session.select(&model, &[1.5, -1.5]).expect("select");
    let csv = dir.path().join("selections.csv");
    session.write_selections(&csv, &selections).expect("write");
    assert_eq!(read(&csv), read(&options.out.join("selections.csv")));
}

#[test]
fn the_command_line_and_a_session_continue_each_others_journal() {
    let dir = tempfile::tempdir().expect("temp dir");
    let scenario = scenario();
    let data = dir.path().join("evaluations.csv");
    let mut session = Session::from_scenario(&scenario, 1, Some(&data)).expect("session");
    for cost in [1.0, 0.5] {
        let s = session.suggest().expect("suggest");
        let row = session
            .observe(&s.theta, &Outcome::Cost(cost))
            .expect("observe");
        assert_eq!(row.phase, "random");
    }
    // `vbo observe` adds a trial behind the session's back...
    experiment::record_hand_trial(
        &scenario,
        &data,
        1,
        &[experiment::hand::AtValue::from(0.25)],
        &Outcome::Cost(0.75),
    )
    .expect("observe");
    // ...which the session, and `vbo suggest`, see.
    let mine = session.suggest().expect("suggest");
    assert_eq!(session.optimizer().trials(), 3);
    let (theirs, _) = experiment::hand_trials(&scenario, &data, 1).expect("replay");
    assert_eq!(theirs.suggest().expect("suggest").theta, mine.theta);
    // A policy other than the suggestion is recorded as manual.
    let row = session
        .observe(&[0.5], &Outcome::Failed("fell".to_owned()))
        .expect("observe");
    assert_eq!((row.iteration, row.phase.as_str()), (4, "manual"));
    let reopened = Session::from_scenario(&scenario, 1, Some(&data)).expect("reopen");
    assert_eq!(reopened.optimizer().trials(), 4);
    assert_eq!(reopened.optimizer().y(), &[1.0, 0.5, 0.75]);
}

#[test]
fn bad_trials_are_refused_and_not_recorded() {
    let dir = tempfile::tempdir().expect("temp dir");
    let data = dir.path().join("evaluations.csv");
    let mut session = Session::from_scenario(&scenario(), 1, Some(&data)).expect("session");
    let nan = session.observe(&[0.5], &Outcome::Cost(f64::NAN));
    assert!(matches!(
        nan,
        Err(ExperimentError::Optimizer(
            crate::BoError::NonFiniteCost { .. }
        ))
    ));
    let outside = session.observe(&[1.5], &Outcome::Cost(1.0));
    assert!(matches!(
        outside,
        Err(ExperimentError::Optimizer(
            crate::BoError::OutsideSpace { .. }
        ))
    ));
    assert!(!data.exists());
    assert_eq!(session.optimizer().trials(), 0);
}

#[test]
fn phases_take_a_scenarios_options_and_defaults() {
    let opts = |o: &[(&str, f64)]| -> Vec<(String, f64)> {
        o.iter().map(|(n, v)| ((*n).to_owned(), *v)).collect()
    };
    let ei = phase(1, "ei", 4, &opts(&[("epsilon", 0.25)])).expect("ei");
    assert_eq!(
        ei.selection,
        Selection::Ei {
            xi: 1.0,
            epsilon: 0.25
        }
    );
    let cb = phase(2, "cb", 1, &opts(&[("kappa", 2.0)])).expect("cb");
    assert_eq!(cb.selection, Selection::Cb { kappa: 2.0 });
    let risk = phase(3, "risk_ei", 2, &opts(&[("kappa", -1.5), ("xi", 0.5)])).expect("risk_ei");
    assert_eq!(
        risk.selection,
        Selection::RiskEi {
            kappa: -1.5,
            xi: 0.5,
            epsilon: 0.0
        }
    );
    let e = phase(3, "risk_ei", 2, &opts(&[("xi0", 0.1), ("kappa", 1.0)])).expect_err("xi0");
    assert_eq!(
        e.to_string(),
        "`phases[3].xi0`: does not apply to a phase of this kind (it takes: kappa, xi, epsilon)"
    );
    let e = phase(2, "cb", 1, &[]).expect_err("no kappa");
    assert_eq!(
        e.to_string(),
        "`phases[2].kappa`: is required for this kind of phase"
    );
    let e = phase(0, "random", 3, &opts(&[("xi", 1.0)])).expect_err("xi");
    assert_eq!(
        e.to_string(),
        "`phases[0].xi`: does not apply to a phase of this kind (it takes: only count)"
    );
    assert!(matches!(
        phase(0, "grid", 3, &[]),
        Err(SessionError::UnknownPhase { .. })
    ));
}

#[test]
fn presets_are_named_as_in_a_scenario() {
    assert_eq!(preset("none").expect("none"), Preset::None);
    assert_eq!(preset("vbo-plus").expect("vbo-plus"), Preset::VboPlus);
    assert_eq!(
        preset("vbo_plus").expect_err("a misspelling").to_string(),
        "unknown preset \"vbo_plus\" (known: none, vbo-plus)"
    );
}

#[test]
fn policies_are_given_by_name() {
    let names = ["a".to_owned(), "b".to_owned()];
    let named = |o: &[(&str, f64)]| -> Vec<(String, f64)> {
        o.iter().map(|(n, v)| ((*n).to_owned(), *v)).collect()
    };
    assert_eq!(
        policy(&names, &named(&[("b", 2.0), ("a", 1.0)])).expect("policy"),
        vec![1.0, 2.0]
    );
    let e = policy(&names, &named(&[("a", 1.0), ("c", 2.0)])).expect_err("c");
    assert_eq!(e.to_string(), "unknown parameter \"c\" (known: a, b)");
    assert!(matches!(
        policy(&names, &named(&[("a", 1.0)])),
        Err(SessionError::MissingParameter { .. })
    ));
}

#[test]
fn noise_and_model_uncertainty_make_up_the_predictive_std() {
    let mut session = Session::from_scenario(&scenario(), 2, None).expect("session");
    for i in 0..6 {
        let s = session.suggest().expect("suggest");
        let cost = (s.theta[0] - 0.4).powi(2) + 0.01 * f64::from(i % 3);
        session
            .observe(&s.theta, &Outcome::Cost(cost))
            .expect("observe");
    }
    let model = session.fit().expect("fit");
    let p = predict(&model, &[vec![0.1], vec![0.5], vec![0.9]]).expect("predict");
    assert_eq!(p.mean.len(), 3);
    for i in 0..3 {
        let total = p.noise_std[i].powi(2) + p.latent_std[i].powi(2);
        assert!((total.sqrt() - p.std[i]).abs() < 1e-9 * p.std[i].max(1.0));
    }
    assert!(matches!(
        predict(&model, &[vec![0.1, 0.5]]),
        Err(SessionError::Columns {
            found: 2,
            expected: 1
        })
    ));
}
