//! Scenario files: the shipped ones load, and bad ones fail naming the key
//! and the line, without panicking.

use vbo::optimizer::Selection;
use vbo::scenario::{Scenario, ScenarioError};

const GOOD: &str = r#"name = "t"

[objective]
kind = "branin"

[[parameters]]
name = "a"
low = -5.0
high = 10.0

[[parameters]]
name = "b"
low = 0.0
high = 15.0

[[constraints]]
a = { a = 1.0, b = -1.0 }
b = 0.0

[surrogate]
kind = "vhgp"

[[phases]]
kind = "random"
count = 5

[[phases]]
kind = "ei"
count = 3
xi = 1.0
epsilon = 0.2

[report]
kappas = [1.5, -1.5]
"#;

#[test]
fn shipped_scenarios_load() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let mut n = 0;
    for entry in std::fs::read_dir(dir).expect("scenarios/ exists") {
        let path = entry.expect("entry").path();
        if path.extension().is_some_and(|e| e == "toml") {
            Scenario::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            n += 1;
        }
    }
    assert!(n >= 4, "{n} scenarios");
    let fig1 = Scenario::load(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/fig1-synthetic-vbo.toml"),
    )
    .expect("loads");
    assert_eq!(fig1.trials(), 20);
    assert_eq!(fig1.settings().phases()[0].count, 10);
    assert_eq!(
        fig1.settings().phases()[1].selection,
        Selection::Ei {
            xi: 1.0,
            epsilon: 0.25
        }
    );
    assert_eq!(fig1.report().kappas, vec![1.5, -1.5]);
    assert_eq!(fig1.settings().surrogate().restarts, 10);
    assert_eq!(fig1.settings().acquisition().restarts, 25);
}

#[test]
fn a_good_scenario_parses_with_its_constraint() {
    let s = Scenario::parse(GOOD, "good.toml").expect("valid");
    assert_eq!(s.space().constraints().len(), 1);
    assert_eq!(s.space().constraints()[0].a, vec![1.0, -1.0]);
    assert!(s.space().check_policy(&[0.0, 1.0]).is_ok());
    assert!(s.space().check_policy(&[2.0, 1.0]).is_err());
    assert!(s.space().check_policy(&[-6.0, 1.0]).is_err());
    assert_eq!(
        s.settings().phase_of(4).map(|p| p.selection),
        Some(Selection::Random)
    );
    assert_eq!(
        s.settings().phase_of(5).map(|p| p.selection.name()),
        Some("ei")
    );
    assert!(s.settings().phase_of(8).is_none());
}

/// Replaces `from` by `to` in the good scenario and expects an error whose
/// text names `key` and, when given, `line`.
fn bad(from: &str, to: &str, key: &str, line: Option<usize>) {
    assert!(GOOD.contains(from), "test setup: {from:?}");
    let text = GOOD.replacen(from, to, 1);
    let err =
        Scenario::parse(&text, "bad.toml").expect_err(&format!("{from:?} -> {to:?} must fail"));
    let msg = err.to_string();
    assert!(msg.contains(key), "{msg:?} should name {key:?}");
    if let Some(line) = line {
        let named = match &err {
            ScenarioError::Invalid { line: l, .. } | ScenarioError::Objective { line: l, .. } => {
                *l == line
            }
            ScenarioError::Syntax { message, .. } => message.contains(&format!("line {line}")),
            ScenarioError::Read { .. } => false,
        };
        assert!(named, "{msg:?} should name line {line}");
    }
}

#[test]
fn low_not_below_high() {
    bad(
        "low = -5.0\nhigh = 10.0",
        "low = 10.0\nhigh = 10.0",
        "parameters[0].low",
        Some(8),
    );
}

#[test]
fn empty_phases() {
    let text = GOOD
        .split("[[phases]]")
        .next()
        .map(|head| format!("{head}phases = []\n"))
        .expect("split");
    let err = Scenario::parse(&text, "bad.toml").expect_err("no phases");
    assert!(err.to_string().contains("`phases`"), "{err}");
}

#[test]
fn unknown_parameter_in_a_constraint() {
    bad(
        "a = { a = 1.0, b = -1.0 }",
        "a = { a = 1.0, c = -1.0 }",
        "constraints[0].a.c",
        Some(17),
    );
}

#[test]
fn infeasible_constraints() {
    bad(
        "b = 0.0\n\n[surrogate]",
        "b = -100.0\n\n[surrogate]",
        "constraints[0]",
        Some(18),
    );
}

#[test]
fn negative_counts() {
    bad("count = 5", "count = -5", "phases[0].count", Some(25));
}

#[test]
fn unknown_keys_anywhere() {
    bad(
        "[surrogate]\nkind = \"vhgp\"",
        "[surrogate]\nkind = \"vhgp\"\nrestart = 3",
        "restart",
        Some(22),
    );
    bad(
        "name = \"a\"\nlow",
        "name = \"a\"\nlo = 1.0\nlow",
        "lo",
        Some(8),
    );
    bad("name = \"t\"", "name = \"t\"\nseeds = 3", "seeds", Some(2));
    bad(
        "kind = \"branin\"",
        "kind = \"branin\"\nscale = 2",
        "scale",
        None,
    );
}

#[test]
fn unknown_kinds() {
    bad("kind = \"vhgp\"", "kind = \"vhgpp\"", "vhgpp", Some(21));
    bad("kind = \"ei\"", "kind = \"eii\"", "eii", None);
    bad(
        "kind = \"branin\"",
        "kind = \"brainin\"",
        "brainin",
        Some(4),
    );
}

#[test]
fn epsilon_outside_zero_one() {
    bad(
        "epsilon = 0.2",
        "epsilon = 1.2",
        "phases[1].epsilon",
        Some(31),
    );
}

#[test]
fn wrong_parameter_count_for_the_objective() {
    let text = GOOD.replacen("kind = \"branin\"", "kind = \"hartmann3\"", 1);
    let err = Scenario::parse(&text, "bad.toml").expect_err("hartmann3 takes 3");
    assert!(err.to_string().contains("`objective`"), "{err}");
    assert!(err.to_string().contains("takes 3 parameters"), "{err}");
}

#[test]
fn box_outside_the_objective_domain() {
    bad("low = -5.0", "low = -50.0", "`objective`", Some(3));
}

#[test]
fn duplicate_and_reserved_names() {
    bad(
        "name = \"b\"",
        "name = \"a\"",
        "parameters[1].name",
        Some(12),
    );
    bad("name = \"b\"", "name = \"cost\"", "reserved", None);
}

/// Issue #18: a parameter name is a CSV column header, so one with a comma
/// or a quote (which would write a malformed header) is refused at its line.
#[test]
fn a_parameter_name_that_would_break_the_csv_header_is_refused() {
    for name in ["x,y", "x\\\"y", "x y"] {
        bad(
            "name = \"b\"",
            &format!("name = \"{name}\""),
            "is not a name",
            Some(12),
        );
    }
}

#[test]
fn first_phase_must_be_random() {
    bad(
        "kind = \"random\"\ncount = 5",
        "kind = \"cb\"\nkappa = 1.0\ncount = 5",
        "phases[0].kind",
        None,
    );
}

#[test]
fn wrong_types_name_the_line() {
    bad("xi = 1.0", "xi = \"big\"", "xi", Some(30));
    bad(
        "kappas = [1.5, -1.5]",
        "kappas = [1.5, \"x\"]",
        "kappas",
        Some(34),
    );
}

#[test]
fn a_missing_file_is_an_error() {
    let err = Scenario::load(std::path::Path::new("/nonexistent/s.toml")).expect_err("missing");
    assert!(err.to_string().contains("/nonexistent/s.toml"));
}

#[test]
fn report_trials_must_not_be_negative() {
    bad(
        "kappas = [1.5, -1.5]",
        "kappas = [1.5, -1.5]\ntrials = -2",
        "report.trials",
        Some(35),
    );
    let s = Scenario::parse(
        &GOOD.replace("kappas = [1.5, -1.5]", "kappas = [1.5]\ntrials = 4"),
        "t",
    )
    .expect("valid");
    assert_eq!(s.report().trials, 4);
}

#[test]
fn max_points_needs_at_least_two() {
    bad(
        "kind = \"vhgp\"",
        "kind = \"vhgp\"\nmax_points = 1",
        "surrogate.max_points",
        Some(22),
    );
    let s = Scenario::parse(
        &GOOD.replace("kind = \"vhgp\"", "kind = \"vhgp\"\nmax_points = 40"),
        "t",
    )
    .expect("valid");
    assert_eq!(s.settings().surrogate().max_points, Some(40));
}

/// `lambda_scale` divides each `log λ_i` that SLSQP sees, from 0.001 to
/// 1000; a scenario without it fits as the paper does (1).
#[test]
fn lambda_scale_is_a_number_from_a_thousandth_to_a_thousand() {
    for v in ["0.0", "-0.1", "1000.5", "nan"] {
        bad(
            "kind = \"vhgp\"",
            &format!("kind = \"vhgp\"\nlambda_scale = {v}"),
            "surrogate.lambda_scale",
            Some(22),
        );
    }
    let s = Scenario::parse(GOOD, "t").expect("valid");
    assert_eq!(s.settings().surrogate().lambda_scale, 1.0);
    let s = Scenario::parse(
        &GOOD.replace("kind = \"vhgp\"", "kind = \"vhgp\"\nlambda_scale = 0.1"),
        "t",
    )
    .expect("valid");
    assert_eq!(s.settings().surrogate().lambda_scale, 0.1);
}

/// `screening_evals` caps each restart's screening run, from 1 to 1500
/// evaluations; a scenario without it screens in full.
#[test]
fn screening_evals_is_a_count_from_1_to_1500() {
    for v in ["0", "1501", "-3"] {
        bad(
            "kind = \"vhgp\"",
            &format!("kind = \"vhgp\"\nscreening_evals = {v}"),
            "surrogate.screening_evals",
            Some(22),
        );
    }
    let s = Scenario::parse(GOOD, "t").expect("valid");
    assert_eq!(s.settings().surrogate().screening_evals, None);
    let s = Scenario::parse(
        &GOOD.replace("kind = \"vhgp\"", "kind = \"vhgp\"\nscreening_evals = 30"),
        "t",
    )
    .expect("valid");
    assert_eq!(s.settings().surrogate().screening_evals, Some(30));
}

#[test]
fn flat_fit_is_keep_unless_a_scenario_says_prefer_structure() {
    let s = Scenario::parse(GOOD, "t").expect("valid");
    assert_eq!(
        s.settings().surrogate().flat_fit,
        vbo::surrogate::fit::FlatFit::Keep
    );
    let s = Scenario::parse(
        &GOOD.replace(
            "kind = \"vhgp\"",
            "kind = \"vhgp\"\nflat_fit = \"prefer_structure\"",
        ),
        "t",
    )
    .expect("valid");
    assert_eq!(
        s.settings().surrogate().flat_fit,
        vbo::surrogate::fit::FlatFit::PreferStructure
    );
    bad(
        "kind = \"vhgp\"",
        "kind = \"vhgp\"\nflat_fit = \"prefer\"",
        "prefer",
        Some(22),
    );
}

#[test]
fn design_applies_only_to_random_phases() {
    let s = Scenario::parse(
        &GOOD.replacen(
            "kind = \"random\"",
            "kind = \"random\"\ndesign = \"lhs\"",
            1,
        ),
        "t",
    )
    .expect("valid");
    assert_eq!(s.settings().phases()[0].design, vbo::design::Design::Lhs);
    assert_eq!(
        s.settings().phases()[1].design,
        vbo::design::Design::Uniform
    );
    bad(
        "kind = \"ei\"",
        "kind = \"ei\"\ndesign = \"lhs\"",
        "phases[1].design",
        None,
    );
    bad(
        "kind = \"random\"",
        "kind = \"random\"\ndesign = \"sobol\"",
        "sobol",
        None,
    );
}

/// The simulator's own error survives as a typed source (not a string):
/// from the scenario error down through `ObjectiveError` to the
/// `PendulumError` or `UbotError` that refused the setting, each found by
/// `downcast_ref` while walking `source()`.
#[test]
fn a_refused_simulator_setting_is_the_scenario_errors_typed_source() {
    use std::error::Error;
    use vbo::objective::ObjectiveError;
    use vbo::sim::pendulum::PendulumError;
    use vbo::sim::ubot::UbotError;

    /// Every error of the chain, the scenario error first.
    fn chain(err: &ScenarioError) -> Vec<&(dyn Error + 'static)> {
        let mut out: Vec<&(dyn Error + 'static)> = vec![err];
        while let Some(next) = out[out.len() - 1].source() {
            out.push(next);
        }
        out
    }
    let shipped = |name: &str| {
        std::fs::read_to_string(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("scenarios")
                .join(name),
        )
        .expect("a shipped scenario")
    };

    let pendulum = shipped("fig3-pendulum-vbo.toml").replacen("mass = 1.0", "mass = 1e-300", 1);
    let err = Scenario::parse(&pendulum, "pendulum.toml").expect_err("mass 1e-300 is refused");
    assert!(
        matches!(err, ScenarioError::Objective { line: 12, .. }),
        "{err:?}"
    );
    let causes = chain(&err);
    assert!(
        causes[1].downcast_ref::<ObjectiveError>().is_some(),
        "{causes:?}"
    );
    let setting = causes
        .iter()
        .find_map(|e| e.downcast_ref::<PendulumError>())
        .unwrap_or_else(|| panic!("no PendulumError in {causes:?}"));
    assert!(
        matches!(setting, PendulumError::Setting { name: "mass", value, .. } if *value == 1e-300),
        "{setting:?}"
    );

    let ubot =
        shipped("fig6-ubot.toml").replacen("kind = \"ubot\"", "kind = \"ubot\"\ndt = -1.0", 1);
    let err = Scenario::parse(&ubot, "ubot.toml").expect_err("dt = -1 is refused");
    let causes = chain(&err);
    assert!(
        causes[1].downcast_ref::<ObjectiveError>().is_some(),
        "{causes:?}"
    );
    let setting = causes
        .iter()
        .find_map(|e| e.downcast_ref::<UbotError>())
        .unwrap_or_else(|| panic!("no UbotError in {causes:?}"));
    assert!(
        matches!(setting, UbotError::Setting { key: "dt", value, .. } if *value == -1.0),
        "{setting:?}"
    );
}

#[test]
fn a_risk_ei_phase_takes_kappa_xi_and_epsilon() {
    let s = Scenario::parse(
        &GOOD.replace("kind = \"ei\"", "kind = \"risk_ei\"\nkappa = -1.5"),
        "t",
    )
    .expect("valid");
    assert_eq!(
        s.settings().phases()[1].selection,
        Selection::RiskEi {
            kappa: -1.5,
            xi: 1.0,
            epsilon: 0.2,
        }
    );
    // κ is required, `xi0` belongs to `eri`, and κ has eq. 19's range.
    bad(
        "kind = \"ei\"",
        "kind = \"risk_ei\"",
        "phases[1].kappa",
        None,
    );
    bad(
        "kind = \"ei\"",
        "kind = \"risk_ei\"\nkappa = 1.0\nxi0 = 0.1",
        "phases[1].xi0",
        None,
    );
    bad(
        "kind = \"ei\"",
        "kind = \"risk_ei\"\nkappa = 1000.0",
        "phases[1].kappa",
        None,
    );
}

#[test]
fn the_vbo_plus_preset_is_its_three_options_over_the_scenario() {
    let plain = Scenario::parse(GOOD, "t").expect("valid");
    let plus = Scenario::parse(&format!("preset = \"vbo-plus\"\n{GOOD}"), "t").expect("valid");
    let (p, q) = (plain.settings(), plus.settings());
    assert_eq!(
        q.surrogate().flat_fit,
        vbo::surrogate::fit::FlatFit::PreferStructure
    );
    assert_eq!(q.phases()[0].selection, Selection::Random);
    assert_eq!(q.phases()[0].design, vbo::design::Design::Uniform);
    assert_eq!(
        q.phases()[1].selection,
        Selection::RiskEi {
            kappa: vbo::optimizer::PLUS_KAPPA,
            xi: 1.0,
            epsilon: 0.2,
        }
    );
    assert_eq!(vbo::optimizer::PLUS_KAPPA, 1.5);
    // Everything else as written.
    assert_eq!(q.space(), p.space());
    assert_eq!(
        q.phases().iter().map(|p| p.count).collect::<Vec<_>>(),
        [5, 3]
    );
    assert_eq!(q.acquisition(), p.acquisition());
    assert_eq!(q.failures(), p.failures());
    assert_eq!(q.surrogate().kind, p.surrogate().kind);
    assert_eq!(q.surrogate().restarts, p.surrogate().restarts);
    assert_eq!(
        plus.settings(),
        &p.with_preset(vbo::optimizer::Preset::VboPlus)
    );
    assert_eq!(
        Scenario::parse(&format!("preset = \"none\"\n{GOOD}"), "t")
            .expect("valid")
            .settings(),
        p
    );
    bad(
        "name = \"t\"",
        "preset = \"vbo+\"\nname = \"t\"",
        "vbo+",
        Some(1),
    );
}
