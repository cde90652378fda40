//! The selection phases of Algorithm 1 run through the ask/tell optimizer:
//! `cb`, `eri` and `risk_ei` pick the maximizer of their criterion (checked against a
//! dense grid of the criterion on the same fitted model, not against
//! SLSQP); `randomized_cb` draws κ ~ N(0, 1) (mean, variance and a
//! Kolmogorov-Smirnov distance over many seeds); `ei`'s ε coin lands random
//! at rate ε (a binomial interval over many seeds); the scenario's priors
//! reach the fit.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use vbo::acquisition::{Acquisition, Criterion, DEFAULT_NODES};
use vbo::optimizer::{
    stream, AcquisitionSettings, PriorChoice, Stream, SurrogateKind, SurrogateSettings,
};
use vbo::surrogate::fit::{FitSettings, FlatFit};
use vbo::{Model, Optimizer, OptimizerSettings, Selection};

/// A 1-D cost on [−1, 2] with a quiet and a loud basin.
fn cost(x: f64, noise: f64) -> f64 {
    let quiet = (-(x - 0.0).powi(2) / 0.18).exp();
    let loud = 1.1 * (-(x - 1.3).powi(2) / 0.1).exp();
    let std = 0.05 + 0.4 / (1.0 + (-(x - 0.7) / 0.1).exp());
    1.0 - quiet - loud + std * noise
}

fn settings(
    phases: &[(Selection, usize)],
    kind: SurrogateKind,
    restarts: usize,
) -> OptimizerSettings {
    let mut b = OptimizerSettings::builder()
        .parameter("x", -1.0, 2.0)
        .surrogate(SurrogateSettings {
            kind,
            restarts,
            priors: PriorChoice::Default,
            max_points: None,
            flat_fit: FlatFit::Keep,
            ..SurrogateSettings::default()
        })
        .acquisition(AcquisitionSettings {
            restarts: 10,
            nodes: DEFAULT_NODES,
        });
    for &(selection, count) in phases {
        b = b.phase(selection, count);
    }
    b.build().expect("valid settings")
}

/// The best of the criterion on a dense grid of the model's unit box.
fn grid_max(model: &Model, criterion: &Criterion) -> f64 {
    let acquisition = Acquisition::new(model.surrogate(), criterion).expect("valid");
    (0..=4000)
        .map(|i| acquisition.score(&[i as f64 / 4000.0]).expect("scores"))
        .fold(f64::NEG_INFINITY, f64::max)
}

/// The criterion at the suggestion, scored on the model the optimizer used.
fn score_at(model: &Model, criterion: &Criterion, theta: &[f64]) -> f64 {
    Acquisition::new(model.surrogate(), criterion)
        .expect("valid")
        .score(&model.to_model_space(theta))
        .expect("scores")
}

#[test]
fn cb_eri_and_risk_ei_phases_suggest_the_maximizer_of_their_criterion() {
    let phases = [
        (Selection::Random, 8),
        (Selection::Cb { kappa: 1.5 }, 2),
        (
            Selection::Eri {
                kappa: 1.0,
                xi0: 0.05,
            },
            2,
        ),
        (Selection::Cb { kappa: -1.0 }, 1),
        (
            Selection::Eri {
                kappa: -1.5,
                xi0: 0.0,
            },
            1,
        ),
        (
            Selection::RiskEi {
                kappa: 1.5,
                xi: 0.1,
                epsilon: 0.0,
            },
            2,
        ),
        (
            Selection::RiskEi {
                kappa: -1.0,
                xi: 0.0,
                epsilon: 0.0,
            },
            1,
        ),
    ];
    let mut optimizer = Optimizer::new(settings(&phases, SurrogateKind::Vhgp, 3), 11);
    let mut noise = ChaCha8Rng::seed_from_u64(3);
    let expected: Vec<Selection> = phases
        .iter()
        .flat_map(|&(s, n)| std::iter::repeat_n(s, n))
        .collect();
    let mut checked = 0;
    for (i, selection) in expected.iter().enumerate() {
        let suggestion = optimizer.suggest().expect("suggests");
        assert_eq!(suggestion.phase, selection.name(), "trial {i}");
        assert!((-1.0..=2.0).contains(&suggestion.theta[0]));
        let criterion = match *selection {
            Selection::Random => {
                assert!(suggestion.random && suggestion.kappa.is_none());
                None
            }
            Selection::Cb { kappa } => Some((Criterion::Cb { kappa }, kappa)),
            Selection::Eri { kappa, xi0 } => Some((Criterion::eri(kappa, xi0), kappa)),
            Selection::RiskEi { kappa, xi, .. } => Some((Criterion::RiskEi { kappa, xi }, kappa)),
            _ => unreachable!("not in this schedule"),
        };
        if let Some((criterion, kappa)) = criterion {
            assert!(!suggestion.random, "trial {i}");
            assert_eq!(suggestion.kappa, Some(kappa), "trial {i}");
            // `fit` uses trial i's stream, as `suggest` did (no draw before
            // the fit for cb and eri): the very model the suggestion used.
            let model = optimizer.fit().expect("fits");
            let (again, used) = optimizer.suggest_with_model().expect("suggests");
            assert_eq!(again, suggestion, "trial {i}");
            let bound = |m: &Model| m.vhgp().expect("a vhgp").bound_with_priors().to_bits();
            // No coin is drawn at ε = 0, so the fit is the suggestion's own.
            assert_eq!(
                bound(&model),
                bound(&used.expect("a model chose it")),
                "trial {i}: the suggestion was chosen on another fit"
            );
            let best = grid_max(&model, &criterion);
            let got = score_at(&model, &criterion, &suggestion.theta);
            println!(
                "trial {i} {}: θ = {:.5}, criterion {got:.8e}, dense-grid max {best:.8e}",
                suggestion.phase, suggestion.theta[0]
            );
            assert!(
                got >= best - 1e-6 * best.abs().max(1e-3),
                "trial {i} {}: the suggestion scores {got:e}, the grid reaches {best:e}",
                criterion.name()
            );
            checked += 1;
        }
        let x = suggestion.theta[0];
        optimizer
            .observe(&suggestion.theta, cost(x, noise.sample(StandardNormal)))
            .expect("observes");
    }
    assert_eq!(checked, 9);
}

/// Φ, the standard normal CDF.
fn normal_cdf(x: f64) -> f64 {
    0.5 * libm::erfc(-x / std::f64::consts::SQRT_2)
}

/// The optimizer of `seed` after `n0` random trials of [`cost`].
fn warmed_up(settings: &OptimizerSettings, seed: u64, n0: usize) -> Optimizer {
    let mut optimizer = Optimizer::new(settings.clone(), seed);
    let mut noise = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed);
    for _ in 0..n0 {
        let s = optimizer.suggest().expect("suggests");
        optimizer
            .observe(&s.theta, cost(s.theta[0], noise.sample(StandardNormal)))
            .expect("observes");
    }
    optimizer
}

#[test]
fn randomized_cb_draws_kappa_from_a_standard_normal() {
    let settings = settings(
        &[(Selection::Random, 4), (Selection::RandomizedCb, 1)],
        SurrogateKind::Gp,
        1,
    );
    let n = 2000;
    let mut kappas = Vec::with_capacity(n);
    let mut checks = Vec::new();
    for seed in 0..n as u64 {
        let optimizer = warmed_up(&settings, seed, 4);
        let s = optimizer.suggest().expect("suggests");
        assert_eq!(s.phase, "randomized_cb");
        assert!(!s.random);
        let kappa = s.kappa.expect("randomized CB reports its κ");
        if seed < 4 {
            checks.push((seed, optimizer.clone(), s.clone(), kappa));
        }
        kappas.push(kappa);
    }
    let nf = n as f64;
    let mean = kappas.iter().sum::<f64>() / nf;
    let var = kappas.iter().map(|k| (k - mean).powi(2)).sum::<f64>() / (nf - 1.0);
    kappas.sort_by(f64::total_cmp);
    let ks = kappas
        .iter()
        .enumerate()
        .map(|(i, &k)| {
            let f = normal_cdf(k);
            (f - i as f64 / nf)
                .abs()
                .max(((i + 1) as f64 / nf - f).abs())
        })
        .fold(0.0, f64::max);
    println!("{n} draws: mean {mean:.4}, variance {var:.4}, KS distance {ks:.4}");
    // 4 standard errors: the mean's is 1/√n, the variance's √(2/(n−1)).
    assert!(mean.abs() <= 4.0 / nf.sqrt(), "mean {mean}");
    assert!(
        (var - 1.0).abs() <= 4.0 * (2.0 / (nf - 1.0)).sqrt(),
        "variance {var}"
    );
    // The KS distance's 0.1% critical value is 1.95/√n.
    assert!(ks <= 1.95 / nf.sqrt(), "KS distance {ks}");
    for (seed, optimizer, s, kappa) in checks {
        // The policy is the CB maximizer at the drawn κ, on the model
        // fitted with what is left of trial 4's stream after the κ draw
        // (rebuilt here from the optimizer's documented streams).
        let mut rng = stream(seed, 4, Stream::Suggest);
        let first: f64 = rng.sample(StandardNormal);
        assert_eq!(first, kappa, "κ is the first draw of the trial's stream");
        let model = Model::fit(
            SurrogateKind::Gp,
            vec!["x".into()],
            &[(-1.0, 2.0)],
            Vec::new(),
            optimizer.x(),
            optimizer.y(),
            &FitSettings {
                restarts: 1,
                ..FitSettings::default()
            },
            &mut rng,
        )
        .expect("fits");
        let criterion = Criterion::Cb { kappa };
        let best = grid_max(&model, &criterion);
        let got = score_at(&model, &criterion, &s.theta);
        assert!(
            got >= best - 1e-6 * best.abs().max(1e-3),
            "seed {seed}: {got} vs {best}"
        );
    }
}

/// Over `n` seeds at ε = 0.3 (60 at ε = 0 and 1), the share of `phase`'s
/// first trial that is random lies within 4 binomial stds of ε.
fn random_at_rate_epsilon(selection: impl Fn(f64) -> Selection, phase: &str, n: usize) {
    for epsilon in [0.3, 0.0, 1.0] {
        let settings = settings(
            &[(Selection::Random, 3), (selection(epsilon), 1)],
            SurrogateKind::Gp,
            1,
        );
        let seeds = if epsilon == 0.3 { n } else { 60 };
        let mut random = 0usize;
        for seed in 0..seeds as u64 {
            let s = warmed_up(&settings, seed, 3).suggest().expect("suggests");
            assert_eq!(s.phase, phase);
            assert!((-1.0..=2.0).contains(&s.theta[0]));
            // Only a model-based risk EI trial aims at a κ.
            assert_eq!(s.kappa.is_some(), phase == "risk_ei" && !s.random);
            random += usize::from(s.random);
        }
        let rate = random as f64 / seeds as f64;
        let half_width = 4.0 * (epsilon * (1.0 - epsilon) / seeds as f64).sqrt();
        println!(
            "{phase} ε = {epsilon}: {random}/{seeds} random ({rate:.4}), allowed ±{half_width:.4}"
        );
        assert!(
            (rate - epsilon).abs() <= half_width,
            "{phase} ε = {epsilon}: {random}/{seeds} random"
        );
    }
}

#[test]
fn epsilon_random_ei_is_random_at_rate_epsilon() {
    random_at_rate_epsilon(|epsilon| Selection::Ei { xi: 0.1, epsilon }, "ei", 3000);
    random_at_rate_epsilon(
        |epsilon| Selection::RiskEi {
            kappa: 1.5,
            xi: 0.1,
            epsilon,
        },
        "risk_ei",
        1000,
    );
    // The coin is the first draw of each trial's stream: a fixed seed and
    // trial give the same decision and policy every time.
    let settings = settings(
        &[
            (Selection::Random, 3),
            (
                Selection::Ei {
                    xi: 0.1,
                    epsilon: 0.5,
                },
                1,
            ),
        ],
        SurrogateKind::Gp,
        1,
    );
    for seed in 0..5 {
        let a = warmed_up(&settings, seed, 3).suggest().expect("suggests");
        let b = warmed_up(&settings, seed, 3).suggest().expect("suggests");
        assert_eq!(a, b);
    }
}

#[test]
fn the_scenarios_priors_reach_the_fit() {
    for (choice, none) in [(PriorChoice::Default, false), (PriorChoice::None, true)] {
        let model = fitted_to_random_trials(
            SurrogateSettings {
                kind: SurrogateKind::Vhgp,
                restarts: 2,
                priors: choice,
                ..SurrogateSettings::default()
            },
            6,
        );
        let vhgp = model.vhgp().expect("a vhgp");
        assert_eq!(
            *vhgp.priors() == vbo::surrogate::prior::Priors::None,
            none,
            "{choice:?}"
        );
        // Without priors F̂ is F; with them the log priors are added.
        assert_eq!(vhgp.bound_with_priors() == vhgp.bound(), none, "{choice:?}");
    }
}

/// The model fitted with `surrogate` to `trials` random trials of `cost`
/// on [−1, 2], the run's seed 5 and the noise's seed 8.
fn fitted_to_random_trials(surrogate: SurrogateSettings, trials: usize) -> vbo::Model {
    let settings = OptimizerSettings::builder()
        .parameter("x", -1.0, 2.0)
        .surrogate(surrogate)
        .phase(Selection::Random, trials)
        .build()
        .expect("valid settings");
    let mut optimizer = Optimizer::new(settings, 5);
    let mut noise = ChaCha8Rng::seed_from_u64(8);
    for _ in 0..trials {
        let s = optimizer.suggest().expect("suggests");
        let y = cost(s.theta[0], noise.sample(StandardNormal));
        optimizer.observe(&s.theta, y).expect("observes");
    }
    optimizer.fit().expect("fits")
}

/// F̂ of a VHGP with `surrogate`'s fit settings (3 restarts) fitted to
/// 12 random trials.
fn bound_of_twelve_trials(surrogate: SurrogateSettings) -> f64 {
    let model = fitted_to_random_trials(
        SurrogateSettings {
            kind: SurrogateKind::Vhgp,
            restarts: 3,
            ..surrogate
        },
        12,
    );
    model.vhgp().expect("a vhgp").bound_with_priors()
}

/// Whether the settings builder refuses `surrogate`.
fn refused(surrogate: SurrogateSettings) -> bool {
    OptimizerSettings::builder()
        .parameter("x", 0.0, 1.0)
        .surrogate(surrogate)
        .phase(Selection::Random, 2)
        .build()
        .is_err()
}

/// `screening_evals` reaches the fit: the same trials and seed fitted with
/// each restart's screening capped at 2 evaluations end at another
/// optimum than the full screening does.
#[test]
fn the_scenarios_screening_cap_reaches_the_fit() {
    let bound = |screening_evals| {
        bound_of_twelve_trials(SurrogateSettings {
            screening_evals,
            ..SurrogateSettings::default()
        })
    };
    let (full, capped) = (bound(None), bound(Some(2)));
    println!("F̂ screened in full {full:.6}, capped at 2 evaluations {capped:.6}");
    assert_ne!(full, capped);
    assert!(refused(SurrogateSettings {
        screening_evals: Some(0),
        ..SurrogateSettings::default()
    }));
}

/// `lambda_scale` reaches the fit: the same trials and seed fitted with
/// SLSQP seeing `log λ_i / 0.1` end on another path, at a bound within a
/// nat of the unscaled fit's (the optimum is the same problem's); a scale
/// of 0, NaN or 10⁴ is refused by the settings.
#[test]
fn the_scenarios_lambda_scale_reaches_the_fit() {
    let bound = |lambda_scale| {
        bound_of_twelve_trials(SurrogateSettings {
            lambda_scale,
            ..SurrogateSettings::default()
        })
    };
    let (plain, scaled) = (bound(1.0), bound(0.1));
    println!("F̂ unscaled {plain:.6}, with log λ / 0.1 {scaled:.6}");
    assert_ne!(plain, scaled);
    assert!((plain - scaled).abs() < 1.0, "{plain} vs {scaled}");
    for c in [0.0, f64::NAN, 1e4] {
        assert!(refused(SurrogateSettings {
            lambda_scale: c,
            ..SurrogateSettings::default()
        }));
    }
}

#[test]
fn the_random_baseline_runs_the_same_budget_at_random() {
    let phases = [
        (Selection::Random, 4),
        (
            Selection::Ei {
                xi: 0.1,
                epsilon: 0.0,
            },
            5,
        ),
        (Selection::Cb { kappa: 1.0 }, 2),
    ];
    let settings = settings(&phases, SurrogateKind::Vhgp, 2);
    let random = settings.random_only();
    assert_eq!(random.planned_trials(), 11);
    assert_eq!(random.phases().len(), 1);
    assert_eq!(random.phases()[0].selection, Selection::Random);
    assert_eq!(random.phases()[0].count, 11);
}
