//! The risk bound of issue #20 (`−E[Ĵ*] − κ n* − λ c*`): its value against
//! a hand computation from the four prediction fields, its gradient against
//! finite differences, and the selection it makes where eq. 19 picks the
//! model's blind spot; the scenario keys and `selections.csv`'s two stds.

#[allow(dead_code)]
mod support;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use support::{bumps, step, two_basins, wavy_2d, FieldSurrogate, KernelSurrogate};
use vbo::acquisition::{
    select_by, Acquisition, AcquisitionError, Criterion, SelectionRule, DEFAULT_IGNORANCE,
};
use vbo::optim::Slsqp;
use vbo::surrogate::Surrogate;
use vbo::Scenario;

fn unit_box(dim: usize) -> Slsqp {
    Slsqp::new(vec![0.0; dim], vec![1.0; dim]).expect("valid box")
}

/// The bound computed here from the surrogate's four fields, written out
/// independently of `acquisition::Spread`.
fn by_hand(surrogate: &dyn Surrogate, z: &[f64], kappa: f64, lambda: f64) -> f64 {
    let p = surrogate.predict(z);
    let noise_var = (p.noise_log_mean + p.noise_log_var / 2.0).exp();
    -p.latent_mean - kappa * noise_var.sqrt() - lambda * p.latent_var.sqrt()
}

#[test]
fn the_risk_bound_is_the_hand_computation_and_its_gradient_the_finite_difference() {
    let kernel = KernelSurrogate::new(12, 2, 5);
    let wavy = wavy_2d();
    let surrogates: [(&str, &dyn Surrogate); 2] = [("wavy", &wavy), ("kernel", &kernel)];
    let points = [[0.13, 0.71], [0.42, 0.37], [0.88, 0.09], [0.61, 0.93]];
    for (name, surrogate) in surrogates {
        for (kappa, lambda) in [(-2.0, 1.0), (2.0, 0.5), (-1.5, 0.0), (0.0, 4.0)] {
            let criterion = Criterion::Risk {
                kappa,
                ignorance: lambda,
            };
            let acquisition = Acquisition::new(surrogate, &criterion).expect("valid");
            for z in &points {
                let (value, gradient) = acquisition.score_with_gradient(z).expect("scores");
                let hand = by_hand(surrogate, z, kappa, lambda);
                assert!(
                    (value - hand).abs() <= 1e-12 * (1.0 + hand.abs()),
                    "{name} κ {kappa} λ {lambda} at {z:?}: {value} vs hand {hand}"
                );
                let fd =
                    support::finite_difference(|z| by_hand(surrogate, z, kappa, lambda), z, 1e-6);
                for (g, f) in gradient.iter().zip(&fd) {
                    assert!(
                        (g - f).abs() <= 1e-6 * (1.0 + f.abs()),
                        "{name} κ {kappa} λ {lambda} at {z:?}: gradient {gradient:?} vs {fd:?}"
                    );
                }
            }
        }
    }
}

#[test]
fn at_zero_ignorance_and_kappa_the_risk_bound_is_eq_19() {
    let surrogate = wavy_2d();
    let cb = Acquisition::new(&surrogate, &Criterion::Cb { kappa: 0.0 }).expect("valid");
    let risk = Acquisition::new(
        &surrogate,
        &Criterion::Risk {
            kappa: 0.0,
            ignorance: 0.0,
        },
    )
    .expect("valid");
    for z in [[0.2, 0.3], [0.9, 0.6]] {
        assert_eq!(cb.score(&z).expect("cb"), risk.score(&z).expect("risk"));
    }
}

/// Two basins of equal mean, the right one loud (noise variance 0.8), and
/// a blind spot at the left edge: the latent variance grows to 4 at z = 0,
/// where the mean is a little lower (as a fit far from the data may be).
fn blind_spot() -> FieldSurrogate {
    FieldSurrogate {
        latent_mean: bumps(0.0, -1.0, 0.08, vec![vec![0.25], vec![0.75], vec![0.0]]),
        latent_var: step(0, 4.0, 0.01, 0.06, 0.01),
        ..two_basins()
    }
}

#[test]
fn eq_19_seeks_the_blind_spot_and_the_risk_bound_the_loud_basin() {
    let surrogate = blind_spot();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let cb = select_by(
        &surrogate,
        &unit_box(1),
        SelectionRule::Cb,
        &[-2.0, 2.0],
        25,
        &mut rng,
    )
    .expect("selects");
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let risk = select_by(
        &surrogate,
        &unit_box(1),
        SelectionRule::Risk {
            ignorance: DEFAULT_IGNORANCE,
        },
        &[-2.0, 2.0],
        25,
        &mut rng,
    )
    .expect("selects");
    for s in cb.iter().chain(&risk) {
        println!(
            "κ {:+}: z {:.4} mean {:.4} std {:.4} noise {:.4} latent {:.4}",
            s.kappa, s.z[0], s.mean, s.std, s.noise_std, s.latent_std
        );
        // The two parts make up the std, and are the hand's.
        assert!((s.std * s.std - s.noise_std.powi(2) - s.latent_std.powi(2)).abs() < 1e-12);
        let p = surrogate.predict(&s.z);
        assert!((s.latent_std - p.latent_var.sqrt()).abs() < 1e-15);
    }
    assert!(cb[0].z[0] < 0.05, "eq. 19 at κ = −2 chose {:?}", cb[0].z);
    assert!(
        (risk[0].z[0] - 0.75).abs() < 0.05,
        "the risk bound at κ = −2 chose {:?}",
        risk[0].z
    );
    assert!(
        (risk[1].z[0] - 0.25).abs() < 0.05,
        "the risk bound at κ = +2 chose {:?}",
        risk[1].z
    );
    assert!(risk[0].noise_std > 5.0 * risk[1].noise_std);
}

#[test]
fn a_negative_or_non_finite_ignorance_is_refused() {
    let surrogate = two_basins();
    for lambda in [-0.1, f64::NAN, f64::INFINITY, 101.0] {
        let criterion = Criterion::Risk {
            kappa: -2.0,
            ignorance: lambda,
        };
        assert!(matches!(
            Acquisition::new(&surrogate, &criterion),
            Err(AcquisitionError::Ignorance(_))
        ));
    }
    assert!(matches!(
        Acquisition::new(
            &surrogate,
            &Criterion::Risk {
                kappa: 1e9,
                ignorance: 1.0
            }
        ),
        Err(AcquisitionError::KappaRange { .. })
    ));
}

fn scenario(report: &str) -> Result<Scenario, vbo::ScenarioError> {
    Scenario::parse(
        &format!(
            "name = \"risk\"\n[objective]\nkind = \"two_minima\"\n[[parameters]]\nname = \"x\"\nlow = 0.0\nhigh = 1.0\n[surrogate]\nkind = \"vhgp\"\n[[phases]]\nkind = \"random\"\ncount = 8\n[report]\nkappas = [2.0, -2.0]\n{report}"
        ),
        "risk.toml",
    )
}

#[test]
fn the_scenario_names_the_rule_and_its_weight() {
    let rule = |report: &str| scenario(report).expect("valid").report().selection;
    assert_eq!(rule(""), SelectionRule::Cb);
    assert_eq!(rule("selection = \"cb\""), SelectionRule::Cb);
    assert_eq!(
        rule("selection = \"risk\""),
        SelectionRule::Risk {
            ignorance: DEFAULT_IGNORANCE
        }
    );
    assert_eq!(
        rule("selection = \"risk\"\nignorance = 0.25"),
        SelectionRule::Risk { ignorance: 0.25 }
    );
    for (report, key) in [
        ("selection = \"ucb\"", "report.selection"),
        ("ignorance = 1.0", "report.ignorance"),
        ("selection = \"risk\"\nignorance = -1.0", "report.ignorance"),
        ("selection = \"risk\"\nignorance = 1e3", "report.ignorance"),
    ] {
        match scenario(report) {
            Err(vbo::ScenarioError::Invalid { key: k, line, .. }) => {
                assert_eq!(k, key, "{report}");
                assert!(line >= 15, "{report}: line {line}");
            }
            other => panic!("{report}: {other:?}"),
        }
    }
}

/// |κ| = `MAX_KAPPA` and λ at either end of `[0, MAX_IGNORANCE]` are
/// accepted by every criterion that takes them; one step beyond is refused.
#[test]
fn the_kappa_and_ignorance_limits_are_inclusive() {
    use vbo::acquisition::{MAX_IGNORANCE, MAX_KAPPA};
    let surrogate = two_basins();
    let beyond = f64::from_bits(MAX_KAPPA.to_bits() + 1);
    let criteria = |kappa: f64| {
        [
            Criterion::Cb { kappa },
            Criterion::Risk {
                kappa,
                ignorance: 1.0,
            },
            Criterion::eri(kappa, 0.0),
            Criterion::RiskEi { kappa, xi: 0.0 },
        ]
    };
    for sign in [1.0, -1.0] {
        for criterion in criteria(sign * MAX_KAPPA) {
            assert!(
                Acquisition::new(&surrogate, &criterion).is_ok(),
                "{criterion:?}"
            );
        }
        for criterion in criteria(sign * beyond) {
            assert!(
                matches!(
                    Acquisition::new(&surrogate, &criterion),
                    Err(AcquisitionError::KappaRange { .. })
                ),
                "{criterion:?}"
            );
        }
    }
    for ignorance in [0.0, MAX_IGNORANCE] {
        let criterion = Criterion::Risk {
            kappa: 1.0,
            ignorance,
        };
        assert!(Acquisition::new(&surrogate, &criterion).is_ok());
    }
}
