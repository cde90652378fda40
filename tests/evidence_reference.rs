//! The hyperpriors of eq. 18 and model.json's `bound_with_priors`, each
//! against a computation written out here: each prior's log density by
//! hand with the paper's assignment of priors to hyperparameters, and the
//! file's F̂ as the dense bound of its own fields plus those hand priors
//! (the GP evidence `log N(y; 0, K + σ_n² I)` from an explicit inverse and
//! an LU determinant). The evidence function itself is checked the same way
//! in src/surrogate/gp/tests.rs, and the length-scale prior's 95% region
//! against the paper's "20 times the policy parameter range" in
//! src/surrogate/prior.rs.

use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::Value;
use vbo::surrogate::fit::FitSettings;
use vbo::surrogate::gp;
use vbo::surrogate::model::{Model, SurrogateKind};
use vbo::surrogate::prior::{HyperPriors, LogNormal, Priors};
use vbo::surrogate::vhgp::{self, Layout};

mod common;
use common::dense::{dense_evidence, dense_log_density, gram, log_normal};

/// The VHGP bound F (eq. 7) from its definitions, as in
/// `tests/vhgp_bound_reference.rs`.
fn dense_bound(x: &[Vec<f64>], y: &[f64], p: &[f64], jitter: f64) -> f64 {
    let n = x.len();
    let d = x[0].len();
    let lambda = DVector::from_iterator(n, p[..n].iter().map(|v| v.exp()));
    let exp = |r: &[f64]| r.iter().map(|v| v.exp()).collect::<Vec<_>>();
    let kf = gram(p[n].exp(), &exp(&p[n + 1..n + 1 + d]), x, jitter);
    let g0 = n + 1 + d;
    let kg = gram(p[g0].exp(), &exp(&p[g0 + 1..g0 + 1 + d]), x, jitter);
    let mu0 = p[g0 + 1 + d];
    let kg_inv = kg.clone().try_inverse().expect("K_g invertible");
    let sigma = (&kg_inv + DMatrix::from_diagonal(&lambda))
        .try_inverse()
        .expect("Σ⁻¹ invertible");
    let ones = DVector::from_element(n, 1.0);
    let mu = &kg * (&lambda - &ones * 0.5) + &ones * mu0;
    let r = DVector::from_fn(n, |i, _| (mu[i] - sigma[(i, i)] / 2.0).exp());
    let log_n = dense_log_density(&(&kf + DMatrix::from_diagonal(&r)), y);
    let dm = &mu - &ones * mu0;
    let kl = 0.5
        * ((&kg_inv * &sigma).trace() + dm.dot(&(&kg_inv * &dm)) - n as f64
            + kg.determinant().ln()
            - sigma.determinant().ln());
    log_n - 0.25 * sigma.trace() - kl
}

/// Priors whose means and stds all differ, so a prior applied to the wrong
/// hyperparameter changes the sum.
fn distinct_priors() -> HyperPriors {
    let ln = |mean: f64, std: f64| LogNormal { mean, std };
    HyperPriors {
        kf_variance: ln(0.3, 1.1),
        kf_lengthscale: ln(-0.7, 0.6),
        kg_variance: ln(1.2, 2.3),
        kg_lengthscale: ln(-1.9, 0.45),
        noise_level: ln(-2.4, 3.7),
    }
}

#[test]
fn each_prior_applies_to_its_own_hyperparameter() {
    let h = distinct_priors();
    let priors = Priors::LogNormal(h);
    let ln = |v: f64, p: LogNormal| log_normal(v, p.mean, p.std);
    let d_ln = |v: f64, p: LogNormal| -(v - p.mean) / (p.std * p.std);
    // The GP: p = (log σ_f², log ℓ_1, log ℓ_2, log σ_n²).
    let p = [0.9, -0.2, 0.4, -3.1];
    let mut grad = vec![0.0; 4];
    let got = gp::log_prior(&p, &priors, &mut grad);
    let hand = ln(p[0], h.kf_variance)
        + ln(p[1], h.kf_lengthscale)
        + ln(p[2], h.kf_lengthscale)
        + ln(p[3], h.noise_level);
    assert!((got - hand).abs() <= 1e-13, "GP: {got} vs {hand}");
    let hand_grad = [
        d_ln(p[0], h.kf_variance),
        d_ln(p[1], h.kf_lengthscale),
        d_ln(p[2], h.kf_lengthscale),
        d_ln(p[3], h.noise_level),
    ];
    for (g, e) in grad.iter().zip(hand_grad) {
        assert!(
            (g - e).abs() <= 1e-13,
            "GP gradient {grad:?} vs {hand_grad:?}"
        );
    }
    assert_eq!(gp::log_prior(&p, &Priors::None, &mut [0.0; 4]), 0.0);

    // The VHGP (N = 3, D = 2): (log Λ ×3, log σ_f², log ℓ_f ×2,
    // log σ_g², log ℓ_g ×2, μ₀); Λ has no prior.
    let layout = Layout { n: 3, d: 2 };
    let p = [
        0.5, -1.0, 2.0, // log Λ
        0.8, -0.3, 0.1, // k_f
        -0.6, -1.4, 0.7,  // k_g
        -2.0, // μ₀
    ];
    let mut grad = vec![0.0; p.len()];
    let got = vhgp::log_prior(layout, &p, &priors, &mut grad);
    let hand = ln(p[3], h.kf_variance)
        + ln(p[4], h.kf_lengthscale)
        + ln(p[5], h.kf_lengthscale)
        + ln(p[6], h.kg_variance)
        + ln(p[7], h.kg_lengthscale)
        + ln(p[8], h.kg_lengthscale)
        + ln(p[9], h.noise_level);
    assert!((got - hand).abs() <= 1e-13, "VHGP: {got} vs {hand}");
    let hand_grad = [
        0.0,
        0.0,
        0.0,
        d_ln(p[3], h.kf_variance),
        d_ln(p[4], h.kf_lengthscale),
        d_ln(p[5], h.kf_lengthscale),
        d_ln(p[6], h.kg_variance),
        d_ln(p[7], h.kg_lengthscale),
        d_ln(p[8], h.kg_lengthscale),
        d_ln(p[9], h.noise_level),
    ];
    for (g, e) in grad.iter().zip(hand_grad) {
        assert!(
            (g - e).abs() <= 1e-13,
            "VHGP gradient {grad:?} vs {hand_grad:?}"
        );
    }
}

fn f64s(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|e| e.as_f64().expect("number"))
        .collect()
}

/// Σ of the hand log priors of the file's `priors` object at `p`, given
/// which kind of prior each entry of `p` takes (`None`: no prior).
fn file_priors(v: &Value, p: &[f64], kinds: &[Option<&str>]) -> f64 {
    p.iter()
        .zip(kinds)
        .filter_map(|(x, kind)| {
            kind.map(|k| {
                let prior = &v["priors"][k];
                log_normal(
                    *x,
                    prior["mean"].as_f64().expect("mean"),
                    prior["std"].as_f64().expect("std"),
                )
            })
        })
        .sum()
}

/// Both log priors refuse a parameter or gradient vector of the wrong
/// length with NaN, leaving the gradient untouched, rather than index past
/// it or read another layout's parameter.
#[test]
fn a_log_prior_of_the_wrong_shape_is_nan() {
    let priors = Priors::LogNormal(distinct_priors());
    let layout = Layout { n: 3, d: 2 };
    assert!(!layout.is_empty());
    let p = vec![0.1; layout.len()];
    for (p_len, g_len) in [(p.len(), p.len() - 1), (p.len() - 1, p.len() - 1)] {
        let mut grad = vec![0.0; g_len];
        let v = vhgp::log_prior(layout, &p[..p_len], &priors, &mut grad);
        assert!(v.is_nan(), "VHGP p {p_len}, grad {g_len}: {v}");
        assert!(grad.iter().all(|g| *g == 0.0), "{grad:?}");
    }
    let mut grad = vec![0.0; 3];
    assert!(gp::log_prior(&[0.1; 4], &priors, &mut grad).is_nan());
    assert!(gp::log_prior(&[0.1; 2], &priors, &mut [0.0; 2]).is_nan());
    assert!(grad.iter().all(|g| *g == 0.0), "{grad:?}");
}

#[test]
fn model_json_bound_with_priors_is_the_dense_bound_plus_the_hand_priors() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let bounds = [(-2.0, 3.0), (10.0, 12.0)];
    let x: Vec<Vec<f64>> = (0..14)
        .map(|_| {
            bounds
                .iter()
                .map(|(lo, hi)| rng.gen_range(*lo..*hi))
                .collect()
        })
        .collect();
    let y: Vec<f64> = x
        .iter()
        .map(|t| 20.0 + 3.0 * t[0].sin() - t[1] + (0.2 + 0.3 * t[0].abs()) * rng.gen::<f64>())
        .collect();
    for kind in [SurrogateKind::Vhgp, SurrogateKind::Gp] {
        let model = Model::fit(
            kind,
            vec!["a".into(), "b".into()],
            &bounds,
            Vec::new(),
            &x,
            &y,
            &FitSettings {
                restarts: 2,
                ..FitSettings::default()
            },
            &mut ChaCha8Rng::seed_from_u64(9),
        )
        .expect("fits");
        let v: Value = serde_json::from_str(&model.to_json().expect("serializes")).expect("json");
        // Model space from the file's own transforms.
        let offset = f64s(&v["input_transform"]["offset"]);
        let scale = f64s(&v["input_transform"]["scale"]);
        let (mean, std) = (
            v["output_transform"]["mean"].as_f64().expect("mean"),
            v["output_transform"]["std"].as_f64().expect("std"),
        );
        let z: Vec<Vec<f64>> = x
            .iter()
            .map(|t| (0..2).map(|d| (t[d] - offset[d]) / scale[d]).collect())
            .collect();
        let ym: Vec<f64> = y.iter().map(|c| (c - mean) / std).collect();
        let jitter = v["jitter"].as_f64().expect("jitter");
        let kf_var = v["kf"]["variance"].as_f64().expect("variance").ln();
        let kf_ls: Vec<f64> = f64s(&v["kf"]["lengthscales"])
            .iter()
            .map(|l| l.ln())
            .collect();
        let (dense, priors) = match kind {
            SurrogateKind::Vhgp => {
                let mut p: Vec<f64> = f64s(&v["lambda"]).iter().map(|l| l.ln()).collect();
                let n = p.len();
                p.push(kf_var);
                p.extend(&kf_ls);
                p.push(v["kg"]["variance"].as_f64().expect("variance").ln());
                p.extend(f64s(&v["kg"]["lengthscales"]).iter().map(|l| l.ln()));
                p.push(v["mu0"].as_f64().expect("mu0"));
                let mut kinds = vec![None; n];
                kinds.extend([
                    Some("kf_variance"),
                    Some("kf_lengthscale"),
                    Some("kf_lengthscale"),
                    Some("kg_variance"),
                    Some("kg_lengthscale"),
                    Some("kg_lengthscale"),
                    Some("noise_level"),
                ]);
                (
                    dense_bound(&z, &ym, &p, jitter),
                    file_priors(&v, &p, &kinds),
                )
            }
            SurrogateKind::Gp => {
                let mut p = vec![kf_var];
                p.extend(&kf_ls);
                p.push(v["noise_variance"].as_f64().expect("noise").ln());
                let kinds = [
                    Some("kf_variance"),
                    Some("kf_lengthscale"),
                    Some("kf_lengthscale"),
                    Some("noise_level"),
                ];
                (
                    dense_evidence(&z, &ym, &p, jitter),
                    file_priors(&v, &p, &kinds),
                )
            }
        };
        let bound = v["bound"].as_f64().expect("bound");
        let with_priors = v["bound_with_priors"].as_f64().expect("bound_with_priors");
        println!(
            "{kind:?}: bound {bound} (dense {dense}), F̂ {with_priors} (dense + priors {})",
            dense + priors
        );
        assert!(
            (bound - dense).abs() <= 1e-7 * dense.abs().max(1.0),
            "{kind:?}: bound"
        );
        assert!(
            (with_priors - (dense + priors)).abs() <= 1e-7 * dense.abs().max(1.0),
            "{kind:?}: bound_with_priors {with_priors} vs {}",
            dense + priors
        );
        // The priors matter here, so a file that dropped them would fail.
        assert!(priors.abs() > 1e-3, "{kind:?}: priors {priors}");
        // And a reloaded model reports the same numbers.
        let again: Value = serde_json::from_str(
            &Model::from_json(&model.to_json().expect("serializes"))
                .expect("reloads")
                .to_json()
                .expect("serializes"),
        )
        .expect("json");
        assert_eq!(again["bound_with_priors"], v["bound_with_priors"]);
    }
}

/// The GP fit maximizes the evidence *plus* the log priors (eq. 18): at the
/// fitted hyperparameters ∂F̂ vanishes (central differences of
/// `evidence_with_priors`, rebuilt at each point), while the priors alone
/// pull hard. The priors are made tight (std 0.3) and put away from where
/// the data want the length scale, so a fit that got the priors' sign or
/// weight wrong would leave a gradient of the priors' size.
#[test]
fn the_gp_fit_is_a_stationary_point_of_the_evidence_plus_the_priors() {
    let tight = |mean: f64| LogNormal { mean, std: 0.3 };
    let h = HyperPriors {
        kf_variance: tight(0.0),
        kf_lengthscale: tight(0.0),
        kg_variance: tight(0.0),
        kg_lengthscale: tight(0.0),
        noise_level: tight(-3.0),
    };
    let priors = Priors::LogNormal(h);
    let x: Vec<Vec<f64>> = (0..12).map(|i| vec![i as f64 / 11.0]).collect();
    let y: Vec<f64> = x.iter().map(|z| (9.0 * z[0]).sin()).collect();
    let settings = FitSettings {
        priors,
        ..FitSettings::default()
    };
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let fitted = gp::Gp::fit(&x, &y, &settings, &mut rng).expect("a GP");
    let mut p = vec![fitted.kernel().variance().ln()];
    p.extend(fitted.kernel().lengthscales().iter().map(|l| l.ln()));
    p.push(fitted.noise_variance().ln());
    let f_hat = |q: &[f64]| {
        gp::Gp::from_log_parameters(&x, &y, q, priors)
            .expect("a GP")
            .evidence_with_priors()
    };
    let mut prior_grad = vec![0.0; p.len()];
    gp::log_prior(&p, &priors, &mut prior_grad);
    let step = 1e-5;
    for i in 0..p.len() {
        let (mut up, mut down) = (p.clone(), p.clone());
        up[i] += step;
        down[i] -= step;
        let d = (f_hat(&up) - f_hat(&down)) / (2.0 * step);
        // Measured: |∂F̂| ≤ 1e-3 against priors' 2 to 15; with the priors'
        // sign flipped in the fit's objective, 1e2 to 2e3.
        assert!(
            d.abs() <= 1e-2 * prior_grad[i].abs().max(1.0),
            "{i}: ∂F̂ {d:e} at the fit, ∂ log prior {:e}",
            prior_grad[i]
        );
    }
    assert!(prior_grad.iter().any(|g| g.abs() > 1.0), "{prior_grad:?}");
}
