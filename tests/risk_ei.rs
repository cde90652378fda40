//! The risk EI (`Criterion::RiskEi`): its value against a brute-force
//! integral over the latent mean with the incumbent found by hand (its
//! gradient is `tests/acquisition_ei.rs`'s, with the other criteria), and
//! the behaviour it exists for:
//! on two basins of equal mean and different noise, κ > 0 searches the
//! quiet one and κ < 0 the loud one, where eq. 12's EI is drawn to the
//! loud one whatever the user will select with.

#[allow(dead_code)]
mod support;

use vbo::acquisition::{maximize, Acquisition, Criterion};
use vbo::optim::Slsqp;
use vbo::surrogate::Surrogate;

/// `a`, `c²`, `μ*`, `σ*²` of the hand surrogate at `z`.
fn fields(z: f64) -> (f64, f64, f64, f64) {
    (
        0.2 + 0.9 * (z - 0.55).powi(2),
        0.03 + 1.2 * (0.5 - z).powi(2),
        -2.0 + 2.5 * z,
        0.1 + 0.2 * z,
    )
}

const SIGMA_F: f64 = 1.3;
const TRAINING: [f64; 4] = [0.05, 0.35, 0.6, 0.95];

fn hand_surrogate() -> support::FieldSurrogate {
    support::FieldSurrogate {
        dim: 1,
        latent_mean: Box::new(|z: &[f64]| (fields(z[0]).0, vec![1.8 * (z[0] - 0.55)])),
        latent_var: Box::new(|z: &[f64]| (fields(z[0]).1, vec![-2.4 * (0.5 - z[0])])),
        noise_log_mean: Box::new(|z: &[f64]| (fields(z[0]).2, vec![2.5])),
        noise_log_var: Box::new(|z: &[f64]| (fields(z[0]).3, vec![0.2])),
        sigma_f: SIGMA_F,
        training: TRAINING.iter().map(|&z| vec![z]).collect(),
    }
}

/// The noise std `n = √exp(μ* + σ*²/2)`, written out from eq. 10.
fn noise_std(z: f64) -> f64 {
    let (_, _, mu, s2) = fields(z);
    (0.5 * (mu + 0.5 * s2)).exp()
}

/// `E[max(0, J_best + ξ σ_f − f − κ n)]` for `f ~ N(a, c²)`, by composite
/// Simpson (20,000 panels) from `a − 14 c` to the kink at the bar (where
/// the improvement stops, so the integrand is smooth), with `J_best` the
/// least `a + κ n` over the training points.
fn brute_force(z: f64, kappa: f64, xi: f64) -> f64 {
    let target_best = TRAINING
        .iter()
        .map(|&t| fields(t).0 + kappa * noise_std(t))
        .fold(f64::INFINITY, f64::min);
    let (a, c2, _, _) = fields(z);
    let c = c2.sqrt();
    let bar = target_best + xi * SIGMA_F - kappa * noise_std(z);
    let h = |f: f64| {
        let density =
            (-0.5 * ((f - a) / c).powi(2)).exp() / (c * (2.0 * std::f64::consts::PI).sqrt());
        (bar - f) * density
    };
    let (lo, hi, n) = (a - 14.0 * c, bar.min(a + 14.0 * c), 20_000);
    assert!(
        hi > lo,
        "z {z}: the bar {bar} is beyond the integration range"
    );
    support::simpson(lo, hi, n, h)
}

#[test]
fn risk_ei_matches_a_brute_force_integral_with_the_incumbent_found_by_hand() {
    let surrogate = hand_surrogate();
    let mut worst = 0.0_f64;
    for (kappa, xi) in [
        (0.0, 0.0),
        (1.5, 0.0),
        (1.5, 0.2),
        (-1.5, 0.1),
        (2.0, 0.05),
        (-2.0, 0.0),
    ] {
        let acquisition =
            Acquisition::new(&surrogate, &Criterion::RiskEi { kappa, xi }).expect("valid");
        let incumbent = acquisition.incumbent().expect("the risk EI has one");
        let z = TRAINING[incumbent.index];
        assert_eq!(incumbent.mean, fields(z).0, "κ {kappa}");
        assert!((incumbent.std - noise_std(z)).abs() <= 1e-14, "κ {kappa}");
        for z in [0.0, 0.2, 0.45, 0.55, 0.8, 1.0] {
            let reference = brute_force(z, kappa, xi);
            let got = acquisition.score(&[z]).expect("scores");
            let rel = (got - reference).abs() / reference;
            worst = worst.max(rel);
            assert!(
                rel <= 1e-8,
                "κ {kappa} ξ {xi} z {z}: {got:e} vs {reference:e}"
            );
        }
    }
    println!("worst relative difference from the brute-force integral: {worst:.2e}");
}

#[test]
fn the_incumbent_moves_with_kappa() {
    // The risk target ranks the training points differently at each sign
    // of κ: a risk EI that used eq. 19's s, or κ = 0's incumbent, fails.
    let surrogate = hand_surrogate();
    let index = |kappa: f64| {
        Acquisition::new(&surrogate, &Criterion::RiskEi { kappa, xi: 0.0 })
            .expect("valid")
            .incumbent()
            .expect("one")
            .index
    };
    let (neutral, averse, seeking) = (index(0.0), index(2.0), index(-2.0));
    assert_eq!(TRAINING[neutral], 0.6);
    // With eq. 19's s the κ = 2 incumbent would be 0.35 (c² is large at
    // 0.05): 1.517 against 1.744.
    assert_eq!(TRAINING[averse], 0.05);
    assert_eq!(TRAINING[seeking], 0.95);
}

/// The maximizer of `criterion` on `[0, 1]` for the two-basin surrogate.
fn argmax(surrogate: &dyn Surrogate, criterion: &Criterion) -> f64 {
    let problem = Slsqp::new(vec![0.0], vec![1.0]).expect("a box");
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(5);
    maximize(surrogate, criterion, &problem, 25, &mut rng)
        .expect("maximizes")
        .z[0]
}

#[test]
fn risk_ei_searches_the_basin_its_kappa_prefers() {
    // Equal means at 0.25 (noise variance 0.02) and 0.75 (0.8).
    let surrogate = support::two_basins();
    let averse = argmax(
        &surrogate,
        &Criterion::RiskEi {
            kappa: 1.5,
            xi: 0.0,
        },
    );
    let seeking = argmax(
        &surrogate,
        &Criterion::RiskEi {
            kappa: -1.5,
            xi: 0.0,
        },
    );
    let plain = argmax(&surrogate, &Criterion::vhgp_ei(0.0));
    println!("risk EI κ = 1.5: {averse:.3}, κ = −1.5: {seeking:.3}; VHGP EI: {plain:.3}");
    assert!((averse - 0.25).abs() < 0.1, "κ = 1.5 went to {averse}");
    assert!((seeking - 0.75).abs() < 0.1, "κ = −1.5 went to {seeking}");
    assert!((plain - 0.75).abs() < 0.1, "eq. 12's EI went to {plain}");
}

#[test]
fn bad_settings_are_refused() {
    let surrogate = hand_surrogate();
    for criterion in [
        Criterion::RiskEi {
            kappa: f64::NAN,
            xi: 0.0,
        },
        Criterion::RiskEi {
            kappa: 101.0,
            xi: 0.0,
        },
        Criterion::RiskEi {
            kappa: 1.0,
            xi: f64::INFINITY,
        },
    ] {
        let error = Acquisition::new(&surrogate, &criterion)
            .err()
            .expect("refused");
        assert!(error.to_string().starts_with("risk EI: "), "{error}");
    }
}

/// Where `m / s` overflows (a subnormal `s`), as at `s = 0`, the
/// improvement is certain: `ln EI = ln max(m, 0)`, not `ln s + ln ψ(∞)`.
#[test]
fn a_std_too_small_for_the_ratio_is_a_certain_improvement() {
    for (m, s) in [(1.0, 1e-310), (2.5, 0.0), (0.3, 4e-320)] {
        let g = vbo::acquisition::log_gaussian_improvement(m, s);
        assert_eq!(g.ln, f64::ln(m), "m {m} s {s:e}");
        assert_eq!(g.d_margin, 1.0 / m);
        assert_eq!(g.d_std, 0.0);
    }
    // No improvement: m < 0 with m / s overflowing, or m = 0 with s = 0.
    for (m, s) in [(-1.0, 1e-310), (0.0, 0.0)] {
        let g = vbo::acquisition::log_gaussian_improvement(m, s);
        assert_eq!(g.ln, f64::NEG_INFINITY, "m {m}");
        assert_eq!((g.d_margin, g.d_std), (0.0, 0.0), "m {m}");
    }
}
