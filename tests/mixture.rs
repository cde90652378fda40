//! Falls modelled as falls (`surrogate::mixture`, `acquisition::mixture`,
//! `Model::fit_with_failures`): the mixture's mean, variance and expected
//! improvement against a brute-force integral of its density; the
//! moments' gradients against central differences; the risk-sensitive
//! selection against a dense grid of the same model and against the
//! known failure region; `model.json` round trips; bad input refused.

#[allow(dead_code)]
mod support;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use support::simpson;
use vbo::acquisition::mixture::{mixture_moments, select_mixture, Mixture};
use vbo::acquisition::HermiteRule;
use vbo::acquisition::SelectionRule;
use vbo::optim::Slsqp;
use vbo::surrogate::fit::FitSettings;
use vbo::surrogate::mixture::{FailureCost, MixturePrediction};
use vbo::surrogate::model::{Model, ModelError, OriginalPrediction, SurrogateKind};

const SQRT_2PI: f64 = 2.506_628_274_631_000_7;

fn normal(x: f64, mean: f64, var: f64) -> f64 {
    (-0.5 * (x - mean) * (x - mean) / var).exp() / (var.sqrt() * SQRT_2PI)
}

/// `[∫ J q, ∫ J² q, ∫ max(best − J, 0) q]` for `q = N(mean, var)`, the
/// improvement integrated up to its kink only.
fn gaussian_integrals(mean: f64, var: f64, best: f64) -> [f64; 3] {
    let (lo, hi) = (mean - 14.0 * var.sqrt(), mean + 14.0 * var.sqrt());
    let n = 2000;
    let first = simpson(lo, hi, n, |j| j * normal(j, mean, var));
    let second = simpson(lo, hi, n, |j| j * j * normal(j, mean, var));
    let gain = if best > lo {
        simpson(lo, best.min(hi), n, |j| (best - j) * normal(j, mean, var))
    } else {
        0.0
    };
    [first, second, gain]
}

/// The same integrals for the cost model's predictive, `J | g ~ N(a, c² +
/// e^g)`, `g ~ N(μ*, σ*²)`: Simpson over `g` of Simpson over `J`.
fn ok_integrals(p: &OriginalPrediction, best: f64) -> [f64; 3] {
    let sd = p.noise_log_var.sqrt();
    let (lo, hi) = (p.noise_log_mean - 12.0 * sd, p.noise_log_mean + 12.0 * sd);
    let mut out = [0.0; 3];
    for (k, slot) in out.iter_mut().enumerate() {
        *slot = simpson(lo, hi, 600, |g| {
            let inner = gaussian_integrals(p.latent_mean, p.latent_var + g.exp(), best);
            inner[k] * normal(g, p.noise_log_mean, p.noise_log_var)
        });
    }
    out
}

#[test]
fn the_moments_and_improvement_match_a_brute_force_integral() {
    let cases: [[f64; 8]; 4] = [
        // (p, a*, c*², μ*, σ*², μ_fail, v_fail, J_best)
        [0.3, 0.6, 0.01, -4.0, 0.5, 5.2, 0.09, 0.5],
        [0.02, 1.1, 0.2, -1.0, 1.5, 3.0, 0.25, 0.4],
        [0.85, -0.4, 0.003, -6.0, 0.2, 2.0, 0.01, 1.0],
        [0.5, 0.0, 0.5, 0.5, 2.0, 0.2, 0.4, -1.5],
    ];
    let rule = HermiteRule::new(80).expect("a rule");
    let mut worst = 0.0_f64;
    for [p, a, c2, mu, s2, mf, vf, best] in cases {
        let ok = OriginalPrediction {
            mean: a,
            var: c2 + (mu + 0.5 * s2).exp(),
            std: (c2 + (mu + 0.5 * s2).exp()).sqrt(),
            latent_mean: a,
            latent_var: c2,
            noise_log_mean: mu,
            noise_log_var: s2,
        };
        let m = MixturePrediction {
            fail_probability: p,
            ok,
            failure: FailureCost { mean: mf, var: vf },
        };
        let okq = ok_integrals(&ok, best);
        let failq = gaussian_integrals(mf, vf, best);
        let mix = |k: usize| p * failq[k] + (1.0 - p) * okq[k];
        let mean = mix(0);
        let var = mix(1) - mean * mean;
        let ei = mix(2);
        let errors = [
            (m.mean() - mean).abs() / mean.abs().max(1.0),
            (m.variance() - var).abs() / var,
            (m.expected_improvement(best, &rule) - ei).abs() / ei,
        ];
        for (what, e) in ["mean", "variance", "EI"].iter().zip(errors) {
            worst = worst.max(e);
            assert!(e <= 1e-6, "case {p} {a}: {what} off by {e:.2e} relative");
        }
        assert!((m.std() - var.sqrt()).abs() <= 1e-6 * var.sqrt());
    }
    println!("worst relative difference from the brute-force integrals: {worst:.2e}");
}

/// A prediction is usable only when both moments are finite: a failure
/// cost of 1e157 against costs near 0 overflows the variance's
/// `p (1 − p) (μ_fail − μ_ok)²` (to 2.5e313) while the mean (5e156) stays
/// finite, so checking either moment alone would let it through.
#[test]
fn a_prediction_whose_variance_overflows_is_not_finite() {
    let ok = OriginalPrediction {
        mean: 0.2,
        var: 0.01,
        std: 0.1,
        latent_mean: 0.2,
        latent_var: 0.005,
        noise_log_mean: 0.005_f64.ln(),
        noise_log_var: 0.0,
    };
    let at = |fail_probability: f64, mean: f64| MixturePrediction {
        fail_probability,
        ok,
        failure: FailureCost { mean, var: 0.0 },
    };
    let usable = at(0.5, 3.0);
    assert!(usable.is_finite());
    let overflowing = at(0.5, 1e157);
    assert!(overflowing.mean().is_finite());
    assert_eq!(overflowing.variance(), f64::INFINITY);
    assert!(!overflowing.is_finite());
}

/// The true failure probability of the synthetic robot: falls beyond
/// θ ≈ 0.55, where trials that do not fall are cheaper.
fn fall_rate(theta: f64) -> f64 {
    1.0 / (1.0 + (-12.0 * (theta - 0.55)).exp())
}

/// 40 trials of the synthetic robot: a fall costs 3 (± 0.1), a recovery
/// 1.2 − θ (± 0.05).
fn trials(seed: u64) -> (Vec<Vec<f64>>, Vec<f64>, Vec<bool>) {
    trials_falling_at(seed, 3.0)
}

/// [`trials`] with falls that cost `fall_cost` (± 0.1).
fn trials_falling_at(seed: u64, fall_cost: f64) -> (Vec<Vec<f64>>, Vec<f64>, Vec<bool>) {
    trials_falling_with(seed, fall_cost, 0.0)
}

/// [`trials`] with falls that cost `fall_cost + slope·θ` (± 0.1).
fn trials_falling_with(
    seed: u64,
    fall_cost: f64,
    slope: f64,
) -> (Vec<Vec<f64>>, Vec<f64>, Vec<bool>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut x = Vec::new();
    let mut y = Vec::new();
    let mut failed = Vec::new();
    for _ in 0..40 {
        let t: f64 = rng.gen();
        let fell = rng.gen::<f64>() < fall_rate(t);
        let noise = (rng.gen::<f64>() - 0.5) * if fell { 0.35 } else { 0.17 };
        x.push(vec![t]);
        y.push(if fell { fall_cost + slope * t } else { 1.2 - t } + noise);
        failed.push(fell);
    }
    (x, y, failed)
}

fn fitted(seed: u64) -> Model {
    fitted_falling_at(seed, 3.0)
}

fn fitted_falling_at(seed: u64, fall_cost: f64) -> Model {
    fitted_falling_with(seed, fall_cost, 0.0)
}

fn fitted_falling_with(seed: u64, fall_cost: f64, slope: f64) -> Model {
    let (x, y, failed) = trials_falling_with(seed, fall_cost, slope);
    fit_on(1.0, &x, &y, &failed, seed + 100)
}

/// The VHGP mixture of one parameter θ ∈ [0, `high`], default settings,
/// fitted on the stream of `seed`.
fn fit_on(high: f64, x: &[Vec<f64>], y: &[f64], failed: &[bool], seed: u64) -> Model {
    Model::fit_with_failures(
        None,
        SurrogateKind::Vhgp,
        vec!["theta".to_owned()],
        &[(0.0, high)],
        Vec::new(),
        x,
        y,
        failed,
        &FitSettings::default(),
        &mut ChaCha8Rng::seed_from_u64(seed),
    )
    .expect("the mixture fits")
}

#[test]
fn the_moment_gradients_match_central_differences() {
    let mut worst = 0.0_f64;
    // Falls of one cost, and falls whose cost grows with θ (the failure
    // cost's own gradients in the moments').
    for model in [fitted(1), fitted_falling_with(1, 2.0, 2.0)] {
        let failures = model.failures().expect("a failure part");
        for z in [0.05, 0.3, 0.5, 0.62, 0.9] {
            let (_, _, d_mean, d_var) =
                mixture_moments(&Mixture::fitted(&model, failures), &[z]).expect("finite");
            let h = 1e-6;
            let at = |delta: f64| {
                let (m, v, _, _) =
                    mixture_moments(&Mixture::fitted(&model, failures), &[z + delta])
                        .expect("finite");
                (m, v)
            };
            let (up, down) = (at(h), at(-h));
            let fd = [(up.0 - down.0) / (2.0 * h), (up.1 - down.1) / (2.0 * h)];
            for (got, fd) in [d_mean[0], d_var[0]].into_iter().zip(fd) {
                let error = (got - fd).abs() / fd.abs().max(1e-2);
                worst = worst.max(error);
                assert!(error <= 1e-5, "z {z}: {got} vs {fd}");
            }
            // The moments are the model's own mixture prediction.
            let m = model.predict_mixture(&[z]).expect("a mixture");
            let (mean, var, _, _) =
                mixture_moments(&Mixture::fitted(&model, failures), &[z]).expect("finite");
            assert!((m.mean() - mean).abs() <= 1e-12 * (1.0 + mean.abs()));
            assert!((m.variance() - var).abs() <= 1e-12 * (1.0 + var));
        }
    }
    println!("worst relative gradient error: {worst:.2e}");
}

/// Falls whose cost grows with θ (2 + 2θ, ± 0.1) are priced where they
/// happen: across the fall region the failure part predicts their cost
/// within 0.1, where the failed trials' average (3.62) misses the far
/// end's 3.9 by more than 0.25; its variance is at least the residual
/// spread.
#[test]
fn a_failure_cost_that_follows_the_policy_is_priced_where_it_happens() {
    let (x, y, failed) = trials_falling_with(1, 2.0, 2.0);
    let model = fitted_falling_with(1, 2.0, 2.0);
    let failures = model.failures().expect("a failure part");
    let fell: Vec<f64> = y
        .iter()
        .zip(&failed)
        .filter(|(_, &f)| f)
        .map(|(&c, _)| c)
        .collect();
    let average = fell.iter().sum::<f64>() / fell.len() as f64;
    println!(
        "{} falls over θ ∈ [{:.2}, {:.2}], average cost {average:.3}",
        fell.len(),
        x.iter()
            .zip(&failed)
            .filter(|(_, &f)| f)
            .map(|(t, _)| t[0])
            .fold(f64::INFINITY, f64::min),
        x.iter()
            .zip(&failed)
            .filter(|(_, &f)| f)
            .map(|(t, _)| t[0])
            .fold(f64::NEG_INFINITY, f64::max),
    );
    for theta in [0.6, 0.8, 0.95] {
        let truth = 2.0 + 2.0 * theta;
        let p = model.predict_mixture(&[theta]).expect("a mixture");
        println!(
            "θ {theta}: failure cost {:.3} ± {:.3} (true {truth:.3}), p {:.3}",
            p.failure.mean,
            p.failure.var.sqrt(),
            p.fail_probability
        );
        assert!((p.failure.mean - truth).abs() < 0.1, "θ {theta}: {p:?}");
        assert!(p.failure.var >= failures.cost().residual_var());
    }
    let far = 2.0 + 2.0 * 0.95;
    assert!((average - far).abs() > 0.25, "{average} vs {far}");
}

/// The mixture's variance split into risk and ignorance: the two add up
/// to the mixture's variance; `q = E[σ(f)²]` matches a 4000-interval
/// Simpson integral over the classifier's latent posterior; the ignorance
/// matches a Monte Carlo variance of `E[J | latents] = π μ_fail + (1 − π) a`
/// over independent draws of the latent `f`, the cost model's mean `a` and
/// the failure regression's mean; every gradient matches central
/// differences.
#[test]
fn the_risk_and_ignorance_of_the_mixture_add_up_match_a_direct_integral_and_their_gradients_check()
{
    use vbo::acquisition::mixture::mixture_spread;
    let sigmoid = |f: f64| 1.0 / (1.0 + (-f).exp());
    let mut worst = 0.0_f64;
    for model in [fitted(1), fitted_falling_with(1, 2.0, 2.0)] {
        let failures = model.failures().expect("a failure part");
        for z in [0.05, 0.3, 0.5, 0.62, 0.9, 1.3] {
            let s = mixture_spread(&Mixture::fitted(&model, failures), &[z]).expect("finite");
            let (_, var, _, _) =
                mixture_moments(&Mixture::fitted(&model, failures), &[z]).expect("finite");
            assert!(
                (s.risk_var + s.ignorance_var - var).abs() <= 1e-12 * var,
                "z {z}: {} + {} vs {var}",
                s.risk_var,
                s.ignorance_var
            );
            assert!(s.risk_var >= 0.0 && s.ignorance_var >= 0.0, "{s:?}");

            let classifier = failures.classifier();
            let (m, v) = classifier.latent(&[z]);
            let sd = v.sqrt();
            let density = |f: f64| (-0.5 * ((f - m) / sd).powi(2)).exp() / (sd * SQRT_2PI);
            let q_direct = simpson(m - 10.0 * sd, m + 10.0 * sd, 4000, |f| {
                sigmoid(f).powi(2) * density(f)
            });
            let ([p, q], _) = classifier
                .probability_moments_with_gradient(&[z])
                .expect("finite");
            assert!((q - q_direct).abs() <= 1e-9, "z {z}: q {q} vs {q_direct}");

            let ok = model.predict(&[z]);
            let fail = failures.cost().at(&[z]);
            let vw = fail.var - failures.cost().residual_var();
            let mut rng = ChaCha8Rng::seed_from_u64(17);
            let draws = 400_000;
            let (mut sum, mut sum2) = (0.0, 0.0);
            let gauss = |rng: &mut ChaCha8Rng| {
                let (u, w): (f64, f64) = (rng.gen(), rng.gen());
                (-2.0 * (1.0 - u).ln()).sqrt() * (2.0 * std::f64::consts::PI * w).cos()
            };
            for _ in 0..draws {
                let pi = sigmoid(m + sd * gauss(&mut rng));
                let a = ok.latent_mean + ok.latent_var.sqrt() * gauss(&mut rng);
                let mu_fail = fail.mean + vw.max(0.0).sqrt() * gauss(&mut rng);
                let e = pi * mu_fail + (1.0 - pi) * a;
                sum += e;
                sum2 += e * e;
            }
            let mc = sum2 / draws as f64 - (sum / draws as f64).powi(2);
            println!(
                "z {z}: p {p:.3}, risk var {:.4}, ignorance var {:.4} (Monte Carlo {mc:.4})",
                s.risk_var, s.ignorance_var
            );
            assert!(
                (s.ignorance_var - mc).abs() <= 0.02 * mc + 1e-6,
                "z {z}: {} vs {mc}",
                s.ignorance_var
            );

            let h = 1e-6;
            let up = mixture_spread(&Mixture::fitted(&model, failures), &[z + h]).expect("finite");
            let down =
                mixture_spread(&Mixture::fitted(&model, failures), &[z - h]).expect("finite");
            for (got, fd) in [
                (s.d_mean[0], (up.mean - down.mean) / (2.0 * h)),
                (s.d_risk_var[0], (up.risk_var - down.risk_var) / (2.0 * h)),
                (
                    s.d_ignorance_var[0],
                    (up.ignorance_var - down.ignorance_var) / (2.0 * h),
                ),
            ] {
                let error = (got - fd).abs() / fd.abs().max(1e-2);
                worst = worst.max(error);
                assert!(error <= 1e-5, "z {z}: {got} vs {fd}");
            }
        }
    }
    println!("worst relative gradient error: {worst:.2e}");
}

/// Where no trial has been, the fall probability is unknown, not a coin.
/// Trials on θ ≤ 0.5 of the box [0, 2], falling half the time on
/// [0.2, 0.4] and one time in twenty elsewhere: eq. 19 at κ = −2 on the
/// mixture selects beyond every trial, where part of the spread is
/// ignorance, while the risk rule (λ = 1) selects the gamble the trials
/// show. Each selection is the best of a 2001-point grid of its own score.
#[test]
fn the_risk_rule_on_the_mixture_gambles_where_the_trials_are_not_where_none_are() {
    use vbo::acquisition::mixture::mixture_spread;
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let (mut x, mut y, mut failed) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..30 {
        let t: f64 = 0.5 * rng.gen::<f64>();
        let rate = if (0.2..0.4).contains(&t) { 0.5 } else { 0.05 };
        let fell = rng.gen::<f64>() < rate;
        x.push(vec![t]);
        y.push(if fell { 3.0 } else { 1.0 } + 0.1 * (rng.gen::<f64>() - 0.5));
        failed.push(fell);
    }
    let model = fit_on(2.0, &x, &y, &failed, 3);
    let failures = model.failures().expect("a failure part");
    let select = |rule: SelectionRule| {
        vbo::optimizer::select_by(&model, rule, &[-2.0], 25, &mut ChaCha8Rng::seed_from_u64(4))
            .expect("selects")
            .remove(0)
    };
    let cb = select(SelectionRule::Cb);
    let risk = select(SelectionRule::Risk { ignorance: 1.0 });
    for (name, s) in [("eq. 19", &cb), ("risk", &risk)] {
        println!(
            "{name}: θ {:.3}, mean {:.3}, std {:.3} (risk {:.3}, ignorance {:.3}), p {:.3}",
            s.theta[0],
            s.mean,
            s.std,
            s.noise_std,
            s.latent_std,
            s.fail_probability.unwrap_or(f64::NAN)
        );
    }
    let last = x.iter().map(|t| t[0]).fold(f64::NEG_INFINITY, f64::max);
    assert!(
        cb.theta[0] > last + 0.2,
        "eq. 19 at {:?}, last trial {last}",
        cb.theta
    );
    assert!(
        (0.2..=0.4).contains(&risk.theta[0]),
        "risk at {:?}",
        risk.theta
    );
    assert!(risk.latent_std < cb.latent_std);
    // Each is its rule's maximum over a grid of the box.
    let score = |t: f64, lambda: Option<f64>| {
        let s = mixture_spread(
            &Mixture::fitted(&model, failures),
            &model.to_model_space(&[t]),
        )
        .expect("finite");
        match lambda {
            None => -(s.mean - 2.0 * (s.risk_var + s.ignorance_var).sqrt()),
            Some(l) => -(s.mean - 2.0 * s.risk_var.sqrt()) - l * s.ignorance_var.sqrt(),
        }
    };
    for (pick, lambda) in [(&cb, None), (&risk, Some(1.0))] {
        let grid = (0..=2000)
            .map(|i| score(2.0 * f64::from(i) / 2000.0, lambda))
            .fold(f64::NEG_INFINITY, f64::max);
        let at = score(pick.theta[0], lambda);
        assert!(at >= grid - 1e-9, "λ {lambda:?}: {at} vs grid {grid}");
    }
}

#[test]
fn the_risk_averse_selection_avoids_falls_and_each_maximizes_its_cb() {
    let model = fitted(1);
    let failures = model.failures().expect("a failure part");
    println!(
        "{} trials did not fail, {} did; failure cost {:?}",
        model.x().len(),
        failures.x().len(),
        failures.cost()
    );
    let problem = Slsqp::new(vec![0.0], vec![1.0]).expect("a box");
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let chosen = select_mixture(
        &Mixture::fitted(&model, failures),
        &problem,
        SelectionRule::Cb,
        &[2.0, -2.0],
        25,
        &mut rng,
    )
    .expect("selects");
    for s in &chosen {
        let grid_best = (0..=2000)
            .map(|i| {
                let m = model
                    .predict_mixture(&[i as f64 / 2000.0])
                    .expect("a mixture");
                -(m.mean() + s.kappa * m.std())
            })
            .fold(f64::NEG_INFINITY, f64::max);
        println!(
            "κ = {}: θ = {:.4}, p = {:.3} (true {:.3}), mean {:.3}, std {:.3}, CB {:.5} (grid {:.5})",
            s.kappa,
            s.z[0],
            s.prediction.fail_probability,
            fall_rate(s.z[0]),
            s.prediction.mean(),
            s.prediction.std(),
            s.score,
            grid_best
        );
        assert!(
            s.score >= grid_best - 1e-9,
            "κ = {}: below the grid's best",
            s.kappa
        );
        // ... and no further above it than a 2001-point grid can miss, and
        // it is the CB of the prediction the selection reports.
        assert!(
            s.score <= grid_best + 1e-5,
            "κ = {}: above the grid's best",
            s.kappa
        );
        let cb = -(s.prediction.mean() + s.kappa * s.prediction.std());
        assert!(
            (s.score - cb).abs() <= 1e-12,
            "κ = {}: {} vs {cb}",
            s.kappa,
            s.score
        );
    }
    let (averse, seeking) = (&chosen[0], &chosen[1]);
    assert!(averse.prediction.fail_probability < 0.1);
    assert!(seeking.prediction.fail_probability > 0.2);
    assert!(fall_rate(averse.z[0]) < fall_rate(seeking.z[0]));
    assert!(seeking.prediction.mean() > averse.prediction.mean());
}

#[test]
fn model_json_keeps_the_failure_part() {
    let model = fitted(2);
    let text = model.to_json().expect("serializes");
    assert!(text.contains("\"failures\""));
    let back = Model::from_json(&text).expect("reads back");
    assert_eq!(back.to_json().expect("serializes"), text);
    for z in [0.0, 0.37, 0.81, 1.0] {
        assert_eq!(back.predict_mixture(&[z]), model.predict_mixture(&[z]));
    }
    let f = back.failures().expect("a failure part");
    assert_eq!(f.x().len() + back.x().len(), 40);
    // Without flags, the file has no failure part.
    let (x, y, _) = trials(2);
    let plain = Model::fit_with_failures(
        None,
        SurrogateKind::Gp,
        vec!["theta".to_owned()],
        &[(0.0, 1.0)],
        Vec::new(),
        &x,
        &y,
        &[false; 40],
        &FitSettings::default(),
        &mut ChaCha8Rng::seed_from_u64(3),
    )
    .expect("fits");
    assert!(plain.failures().is_none());
    assert!(!plain
        .to_json()
        .expect("serializes")
        .contains("\"failures\""));
}

#[test]
fn bad_flags_are_refused() {
    let (x, y, failed) = trials(3);
    let fit = |failed: &[bool]| {
        Model::fit_with_failures(
            None,
            SurrogateKind::Vhgp,
            vec!["theta".to_owned()],
            &[(0.0, 1.0)],
            Vec::new(),
            &x,
            &y,
            failed,
            &FitSettings::default(),
            &mut ChaCha8Rng::seed_from_u64(4),
        )
    };
    assert!(matches!(
        fit(&failed[1..]),
        Err(ModelError::FlagCount {
            flags: 39,
            trials: 40
        })
    ));
    let mut almost_all = vec![true; 40];
    almost_all[0] = false;
    assert!(matches!(
        fit(&almost_all),
        Err(ModelError::TooFewSuccesses { ok: 1, failed: 39 })
    ));
    // Two trials that did not fail are enough for the cost model.
    almost_all[1] = false;
    let two = fit(&almost_all).expect("two successes fit");
    assert_eq!(two.x().len(), 2);
    assert_eq!(two.failures().map(|f| f.y().len()), Some(38));
    // A failure part whose costs and policies do not pair up, or whose
    // policies have the wrong length, is refused.
    let v: serde_json::Value =
        serde_json::from_str(&fitted(3).to_json().expect("serializes")).expect("json");
    let mut short = v.clone();
    short["failures"]["y"]
        .as_array_mut()
        .expect("failure costs")
        .pop();
    let mut ragged = v;
    ragged["failures"]["x"][0] = serde_json::json!([0.5, 0.5]);
    for edited in [short, ragged] {
        match Model::from_json(&edited.to_string()) {
            Err(ModelError::Inconsistent(message)) => {
                assert!(message.contains("as many costs as policies"), "{message}");
            }
            other => panic!("{other:?}"),
        }
    }
    let text = fitted(3).to_json().expect("serializes");
    let broken = text.replacen(
        "\"kernel\": {\n      \"variance\": ",
        "\"kernel\": {\n      \"variance\": -",
        1,
    );
    assert_ne!(broken, text);
    assert!(matches!(
        Model::from_json(&broken),
        Err(ModelError::Inconsistent(_))
    ));
}

fn vbo(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_vbo"))
        .args(args)
        .output()
        .expect("runs vbo")
}

/// The rows of a CSV as fields (header first).
fn rows(text: &str) -> Vec<Vec<String>> {
    text.lines()
        .map(|l| l.split(',').map(str::to_owned).collect())
        .collect()
}

#[test]
fn fit_predict_and_select_from_the_command_line() {
    let dir = tempfile::tempdir().expect("temp dir");
    let data = dir.path().join("trials.csv");
    let model = dir.path().join("model.json");
    let at = dir.path().join("at.csv");
    let (x, y, failed) = trials(1);
    let mut csv = String::from("iteration,theta,cost,failed\n");
    for (i, ((x, y), f)) in x.iter().zip(&y).zip(&failed).enumerate() {
        csv.push_str(&format!("{i},{},{y},{f}\n", x[0]));
    }
    std::fs::write(&data, &csv).expect("writes");
    std::fs::write(&at, "theta\n0.1\n0.5\n0.9\n").expect("writes");
    let path = |p: &std::path::Path| p.to_str().expect("utf-8").to_owned();
    let fit = vbo(&[
        "fit",
        "--data",
        &path(&data),
        "--params",
        "theta",
        "--bounds",
        "0:1",
        "--failed-column",
        "failed",
        "--out",
        &path(&model),
    ]);
    let log = String::from_utf8_lossy(&fit.stderr);
    assert!(fit.status.success(), "{log}");
    assert!(log.contains("failures: 17 of 40 trials failed"), "{log}");

    let saved = Model::load(&model).expect("loads");
    let predict = vbo(&["predict", "--model", &path(&model), "--at", &path(&at)]);
    assert!(predict.status.success());
    let table = rows(&String::from_utf8_lossy(&predict.stdout));
    let header = &table[0];
    let column = |name: &str| header.iter().position(|h| h == name).expect(name);
    let (p, mean, std) = (
        column("fail_probability"),
        column("mixture_mean"),
        column("mixture_std"),
    );
    assert_eq!(table.len(), 4);
    for row in &table[1..] {
        let theta: f64 = row[0].parse().expect("a number");
        let m = saved.predict_mixture(&[theta]).expect("a mixture");
        let field = |i: usize| row[i].parse::<f64>().expect("a number");
        assert_eq!(field(p), m.fail_probability);
        assert_eq!(field(mean), m.mean());
        assert_eq!(field(std), m.std());
        assert_eq!(field(column("mean")), m.ok.mean);
    }

    let select = vbo(&["select", "--model", &path(&model), "--kappa", "2,-2"]);
    assert!(
        select.status.success(),
        "{}",
        String::from_utf8_lossy(&select.stderr)
    );
    let table = rows(&String::from_utf8_lossy(&select.stdout));
    let p = table[0]
        .iter()
        .position(|h| h == "fail_probability")
        .expect("the column");
    let prob = |r: usize| table[r][p].parse::<f64>().expect("a number");
    assert!(prob(1) < 0.1 && prob(2) > 0.2, "{table:?}");
    let ignorance = vbo(&[
        "select",
        "--model",
        &path(&model),
        "--kappa",
        "2",
        "--ignorance",
        "1",
    ]);
    // The risk rule splits the mixture's std into its risk and ignorance
    // parts (`std² = noise_std² + latent_std²`).
    assert!(
        ignorance.status.success(),
        "{}",
        String::from_utf8_lossy(&ignorance.stderr)
    );
    let split = rows(&String::from_utf8_lossy(&ignorance.stdout));
    let column = |name: &str| {
        let i = split[0].iter().position(|h| h == name).expect("a column");
        split[1][i].parse::<f64>().expect("a number")
    };
    let (std, noise, latent) = (column("std"), column("noise_std"), column("latent_std"));
    assert!((std * std - noise * noise - latent * latent).abs() <= 1e-9 * std * std);
    assert!(column("fail_probability") < 0.5, "{split:?}");

    std::fs::write(&data, csv.replacen(",false\n", ",maybe\n", 1)).expect("writes");
    let bad = vbo(&[
        "fit",
        "--data",
        &path(&data),
        "--params",
        "theta",
        "--failed-column",
        "failed",
        "--out",
        &path(&model),
    ]);
    let message = String::from_utf8_lossy(&bad.stderr);
    assert!(!bad.status.success());
    assert!(
        message.contains("column \"failed\"")
            && message.contains("\"maybe\" is not a failure flag"),
        "{message}"
    );
}

/// A hand-run robot whose falls are recorded with the scenario's penalty.
const HAND_RUN: &str = r#"
name = "falls-by-hand"

[objective]
kind = "external"

[[parameters]]
name = "theta"
low = 0.0
high = 1.0

[surrogate]
kind = "vhgp"
restarts = 10

[[phases]]
kind = "random"
count = 40

[acquisition]
restarts = 25

[failures]
policy = "penalty"
penalty = 3.0
"#;

#[test]
fn select_from_a_hand_kept_journal_models_the_penalized_failures_as_falls() {
    let dir = tempfile::tempdir().expect("temp dir");
    let scenario = dir.path().join("falls.toml");
    let data = dir.path().join("trials.csv");
    std::fs::write(&scenario, HAND_RUN).expect("writes");
    let path = |p: &std::path::Path| p.to_str().expect("utf-8").to_owned();
    let (x, y, failed) = trials(1);
    for ((x, y), fell) in x.iter().zip(&y).zip(&failed) {
        let at = format!("{}", x[0]);
        let cost = format!("{y}");
        let mut args = vec![
            "observe",
            "--scenario",
            &path(&scenario),
            "--data",
            &path(&data),
        ]
        .into_iter()
        .map(str::to_owned)
        .collect::<Vec<_>>();
        args.extend(["--at".to_owned(), at]);
        if *fell {
            args.extend(["--failed".to_owned(), "fell".to_owned()]);
        } else {
            args.extend(["--cost".to_owned(), cost]);
        }
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = vbo(&refs);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let select = |extra: &[&str]| {
        let mut args = vec![
            "select".to_owned(),
            "--scenario".to_owned(),
            path(&scenario),
            "--data".to_owned(),
            path(&data),
            "--kappa".to_owned(),
            "2,-2".to_owned(),
        ];
        args.extend(extra.iter().map(|s| (*s).to_owned()));
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = vbo(&refs);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        rows(&String::from_utf8_lossy(&o.stdout))
    };
    let model_out = dir.path().join("model.json");
    let mixture = select(&[
        "--failed-column",
        "failure",
        "--model-out",
        &path(&model_out),
    ]);
    let p = mixture[0]
        .iter()
        .position(|h| h == "fail_probability")
        .expect("the column");
    let prob = |r: usize| mixture[r][p].parse::<f64>().expect("a number");
    assert!(prob(1) < 0.1 && prob(2) > 0.2, "{mixture:?}");
    // The penalty is the only failure cost, so the failure part has no
    // spread of its own; without the flags the penalty is just a cost.
    let saved = Model::load(&model_out).expect("loads");
    let failures = saved.failures().expect("a failure part");
    assert_eq!(failures.x().len(), failed.iter().filter(|&&f| f).count());
    assert_eq!(
        failures.cost().at(&[0.5]),
        FailureCost {
            mean: 3.0,
            var: 0.0
        }
    );
    let plain = select(&[]);
    assert!(!plain[0].iter().any(|h| h == "fail_probability"));
}

/// `(f(z + h) − f(z − h)) / 2h` at h = 1e-6.
fn central_difference(f: impl Fn(f64) -> f64, z: f64) -> f64 {
    let h = 1e-6;
    (f(z + h) - f(z - h)) / (2.0 * h)
}

/// The largest `e^ln` over the model's trials, failed ones included (in
/// model space): what SLSQP started from those trials cannot fall below.
fn best_trial_ei(model: &Model, ln: impl Fn(&[f64]) -> f64) -> f64 {
    let failures = model.failures().expect("a failure part");
    model
        .x()
        .iter()
        .chain(failures.x())
        .map(|t| ln(&model.to_model_space(t)).exp())
        .fold(f64::NEG_INFINITY, f64::max)
}

/// At six z across (0, 1): `ln` (a log EI with its gradient) against
/// `direct(z)`, an independent value, to `tol` relative, and its gradient
/// against central differences to 1e-5; the worst relative gradient error.
fn check_ln_ei(
    ln: &dyn Fn(&[f64], &mut [f64]) -> f64,
    direct: &dyn Fn(f64) -> f64,
    tol: f64,
    label: &str,
) -> f64 {
    let mut worst = 0.0_f64;
    for z in [0.02, 0.25, 0.5, 0.58, 0.8, 0.97] {
        let mut g = [0.0];
        let value = ln(&[z], &mut g).exp();
        let reference = direct(z);
        assert!(
            (value - reference).abs() <= tol * reference + 1e-300,
            "{label}, z {z}: {value} vs {reference}"
        );
        let fd = central_difference(|z| ln(&[z], &mut [0.0]), z);
        let error = (g[0] - fd).abs() / fd.abs().max(1e-2);
        worst = worst.max(error);
        assert!(error <= 1e-5, "{label}, z {z}: {} vs {fd}", g[0]);
    }
    worst
}

#[test]
fn the_mixture_ei_is_the_predictives_its_gradient_checks_and_its_maximizer_beats_a_grid() {
    use vbo::acquisition::mixture::MixtureImprovement;
    // Falls costing 3 add nothing to the EI; falls costing about what a
    // recovery does add a share that the log-sum of the two parts must
    // carry (at least 5% of the EI at some z, measured by a brute-force
    // integral of the failure's Gaussian).
    let rule = HermiteRule::new(80).expect("a rule");
    let mut g = [0.0];
    let mut worst = 0.0_f64;
    // Seed 4's EI has a second, lower maximum at the box's corner θ = 1,
    // which a start there would not leave.
    for (seed, fall_cost, slope) in [(1, 3.0, 0.0), (1, 0.8, 0.0), (4, 3.0, 0.0), (1, 0.2, 1.0)] {
        let model = fitted_falling_with(seed, fall_cost, slope);
        let failures = model.failures().expect("a failure part");
        let ei =
            MixtureImprovement::new(&Mixture::fitted(&model, failures), 0.1, 80).expect("prepares");
        let mut largest_share = 0.0_f64;
        for z in [0.02, 0.25, 0.5, 0.58, 0.8, 0.97] {
            let ln = ei.ln_ei(&[z], &mut g);
            // The value is the predictive's EI over the same bar (checked
            // against a brute-force integral above).
            let mixture = model.predict_mixture(&[z]).expect("a mixture");
            let direct = mixture.expected_improvement(ei.bar(), &rule);
            assert!(
                (ln.exp() - direct).abs() <= 1e-12 * direct,
                "falls at {fall_cost}, z {z}: {} vs {direct}",
                ln.exp()
            );
            let fail = gaussian_integrals(mixture.failure.mean, mixture.failure.var, ei.bar())[2];
            largest_share = largest_share.max(mixture.fail_probability * fail / direct);
            let fd = central_difference(|z| ei.ln_ei(&[z], &mut [0.0]), z);
            let error = (g[0] - fd).abs() / fd.abs().max(1e-2);
            worst = worst.max(error);
            assert!(
                error <= 1e-5,
                "falls at {fall_cost}, z {z}: ∂ ln EI {} vs {fd}",
                g[0]
            );
        }
        // With no random restarts SLSQP starts from the evaluated policies
        // that score best, failed ones included, and can only improve on them.
        let evaluated_best = best_trial_ei(&model, |z| ei.ln_ei(z, &mut [0.0]));
        let (_, from_trials) = ei
            .maximize(
                &Slsqp::new(vec![0.0], vec![1.0]).expect("a box"),
                0,
                &mut ChaCha8Rng::seed_from_u64(9),
            )
            .expect("maximizes from the trials alone");
        println!("seed {seed}, falls at {fall_cost}, from the trials alone: EI {from_trials:.6} (best trial {evaluated_best:.6})");
        assert!(from_trials >= evaluated_best * (1.0 - 1e-12));
        println!(
            "falls at {fall_cost}: the failure part's largest share of the EI {largest_share:.3}"
        );
        if fall_cost < 1.0 {
            assert!(largest_share >= 0.05, "share {largest_share}");
        }
    }
    let model = fitted(1);
    let failures = model.failures().expect("a failure part");
    let ei =
        MixtureImprovement::new(&Mixture::fitted(&model, failures), 0.1, 80).expect("prepares");
    let problem = Slsqp::new(vec![0.0], vec![1.0]).expect("a box");
    let (z, value) = ei
        .maximize(&problem, 25, &mut ChaCha8Rng::seed_from_u64(9))
        .expect("maximizes");
    let grid_best = (0..=2000)
        .map(|i| ei.ln_ei(&[i as f64 / 2000.0], &mut g).exp())
        .fold(f64::NEG_INFINITY, f64::max);
    println!(
        "worst relative gradient error {worst:.2e}; maximizer {:.4}, EI {value:.6} (grid {grid_best:.6})",
        z[0]
    );
    assert!(value >= grid_best * (1.0 - 1e-9));
    // What it returns is a policy in the box and the EI there.
    assert!((0.0..=1.0).contains(&z[0]), "{z:?}");
    let there = ei.ln_ei(&z, &mut g).exp();
    assert!((there - value).abs() <= 1e-12 * value, "{there} vs {value}");
    assert!(matches!(
        MixtureImprovement::new(&Mixture::fitted(&model, failures), f64::NAN, 80),
        Err(vbo::acquisition::AcquisitionError::InvalidSetting { .. })
    ));
}

/// The paper's ERI on the mixture is its EI over a bar that moves with the
/// std: at κ = 0 it is the mixture's EI, value and gradient, bit for bit;
/// at κ ≠ 0 it is the mixture predictive's EI over `t_best + ξ₀ σ_f s_y −
/// κ s(z)` (`t_best` the least `E[J] + κ s` among the trials, by a loop),
/// its gradient checks against central differences, its maximizer beats a
/// grid, and a bad κ or ξ₀ is refused.
#[test]
fn the_mixture_eri_is_the_ei_over_a_bar_that_moves_with_the_std() {
    use vbo::acquisition::mixture::MixtureImprovement;
    let rule = HermiteRule::new(80).expect("a rule");
    let problem = Slsqp::new(vec![0.0], vec![1.0]).expect("a box");
    let mut g = [0.0];
    let mut worst = 0.0_f64;
    for (seed, fall_cost, slope, kappa) in [
        (1, 3.0, 0.0, 1.5),
        (1, 0.8, 0.0, -1.0),
        (4, 3.0, 0.0, 2.0),
        (1, 0.2, 1.0, -2.0),
    ] {
        let model = fitted_falling_with(seed, fall_cost, slope);
        let failures = model.failures().expect("a failure part");
        let mixture = Mixture::fitted(&model, failures);
        let xi0 = 0.1;
        let eri = MixtureImprovement::eri(&mixture, kappa, xi0, 80).expect("prepares");
        let predict = |z: f64| {
            model
                .predict_mixture(&model.from_model_space(&[z]))
                .expect("a mixture")
        };
        let least = model
            .x()
            .iter()
            .chain(failures.x())
            .map(|t| {
                let m = predict(model.to_model_space(t)[0]);
                m.mean() + kappa * m.std()
            })
            .fold(f64::INFINITY, f64::min);
        let bar = least + xi0 * model.surrogate().cost_signal_std() * model.output_transform().std;
        assert!(
            (eri.bar() - bar).abs() <= 1e-12 * bar.abs(),
            "{} vs {bar}",
            eri.bar()
        );
        let direct = |z: f64| {
            let m = predict(z);
            m.expected_improvement(bar - kappa * m.std(), &rule)
        };
        let label = format!("seed {seed}, κ {kappa}");
        worst = worst.max(check_ln_ei(&|z, g| eri.ln_ei(z, g), &direct, 1e-10, &label));
        let (z, value) = eri
            .maximize(&problem, 25, &mut ChaCha8Rng::seed_from_u64(9))
            .expect("maximizes");
        let grid_best = (0..=2000)
            .map(|i| eri.ln_ei(&[f64::from(i) / 2000.0], &mut g).exp())
            .fold(f64::NEG_INFINITY, f64::max);
        println!(
            "seed {seed}, falls at {fall_cost} + {slope}θ, κ {kappa}: maximizer {:.4}, ERI {value:.3e} (grid {grid_best:.3e})",
            z[0]
        );
        assert!(value >= grid_best * (1.0 - 1e-9));
    }
    println!("worst relative gradient error {worst:.2e}");
    let model = fitted(1);
    let mixture = Mixture::fitted(&model, model.failures().expect("a failure part"));
    let ei = MixtureImprovement::new(&mixture, 0.1, 80).expect("prepares");
    let eri = MixtureImprovement::eri(&mixture, 0.0, 0.1, 80).expect("prepares");
    assert_eq!(eri.bar(), ei.bar());
    for i in 0..=20 {
        let z = [f64::from(i) / 20.0];
        let (mut ge, mut gr) = ([0.0], [0.0]);
        assert_eq!(eri.ln_ei(&z, &mut gr), ei.ln_ei(&z, &mut ge), "z {z:?}");
        assert_eq!(gr, ge, "z {z:?}");
    }
    for (kappa, xi0) in [(f64::NAN, 0.1), (1e9, 0.1), (1.5, f64::INFINITY)] {
        assert!(
            MixtureImprovement::eri(&mixture, kappa, xi0, 80).is_err(),
            "κ {kappa}, ξ₀ {xi0}"
        );
    }
}

/// The risk EI on the mixture is the Gaussian improvement of the target
/// `t = E[J] + κ √V_risk` over the least target among the trials (plus
/// `ξ σ_f s_y`), with `√V_ign` as its std: against that bar found by a
/// loop over the trials here and a brute-force integral of the
/// improvement; its gradient against central differences; its maximizer
/// against the trials it starts from and a 2001-point grid.
#[test]
fn the_mixture_risk_ei_is_its_targets_gaussian_improvement_and_its_maximizer_beats_a_grid() {
    use vbo::acquisition::mixture::{mixture_spread, MixtureRiskImprovement};
    let problem = Slsqp::new(vec![0.0], vec![1.0]).expect("a box");
    let mut g = [0.0];
    let mut worst = 0.0_f64;
    for (seed, fall_cost, slope, kappa) in [
        (1, 3.0, 0.0, 1.5),
        (1, 0.8, 0.0, 1.5),
        (4, 3.0, 0.0, -1.0),
        (1, 0.2, 1.0, 2.0),
    ] {
        let model = fitted_falling_with(seed, fall_cost, slope);
        let failures = model.failures().expect("a failure part");
        let xi = 0.1;
        let ei = MixtureRiskImprovement::new(&Mixture::fitted(&model, failures), kappa, xi)
            .expect("prepares");
        let target = |z: f64| {
            let s = mixture_spread(&Mixture::fitted(&model, failures), &[z]).expect("finite");
            (s.mean + kappa * s.risk_var.sqrt(), s.ignorance_var)
        };
        let least = model
            .x()
            .iter()
            .chain(failures.x())
            .map(|t| target(model.to_model_space(t)[0]).0)
            .fold(f64::INFINITY, f64::min);
        let bar = least + xi * model.surrogate().cost_signal_std() * model.output_transform().std;
        assert!(
            (ei.bar() - bar).abs() <= 1e-12 * bar.abs(),
            "{} vs {bar}",
            ei.bar()
        );
        let direct = |z: f64| {
            let (t, v_ign) = target(z);
            gaussian_integrals(t, v_ign, bar)[2]
        };
        let label = format!("seed {seed}, κ {kappa}");
        worst = worst.max(check_ln_ei(&|z, g| ei.ln_ei(z, g), &direct, 1e-8, &label));
        let best_trial = best_trial_ei(&model, |z| ei.ln_ei(z, &mut [0.0]));
        let (_, from_trials) = ei
            .maximize(&problem, 0, &mut ChaCha8Rng::seed_from_u64(9))
            .expect("maximizes from the trials alone");
        assert!(from_trials >= best_trial * (1.0 - 1e-12));
        let (z, value) = ei
            .maximize(&problem, 25, &mut ChaCha8Rng::seed_from_u64(9))
            .expect("maximizes");
        let grid_best = (0..=2000)
            .map(|i| ei.ln_ei(&[f64::from(i) / 2000.0], &mut g).exp())
            .fold(f64::NEG_INFINITY, f64::max);
        println!(
            "seed {seed}, falls at {fall_cost} + {slope}θ, κ {kappa}: maximizer {:.4}, EI {value:.3e} (grid {grid_best:.3e})",
            z[0]
        );
        assert!(value >= grid_best * (1.0 - 1e-9));
        assert!((0.0..=1.0).contains(&z[0]), "{z:?}");
    }
    println!("worst relative gradient error {worst:.2e}");
    let model = fitted(1);
    let failures = model.failures().expect("a failure part");
    for (kappa, xi) in [(f64::NAN, 0.1), (1e9, 0.1), (1.5, f64::INFINITY)] {
        assert!(
            MixtureRiskImprovement::new(&Mixture::fitted(&model, failures), kappa, xi).is_err(),
            "κ {kappa}, ξ {xi}"
        );
    }
}

/// Beside a pending policy the mixture's cost model is its believer: the
/// mixture's mean stays the fitted one's everywhere (a cost believed at
/// the mean moves no mean) and its variance shrinks, most at the pending
/// policy; the bars take in the pending policy, here the least mean of
/// all; the pending policy's ball takes the EIs more than 20 nats down at
/// its centre; and the penalized EIs' gradients check against central
/// differences, inside the ball and beyond it.
#[test]
fn the_believing_mixture_keeps_its_mean_and_its_penalized_eis_check() {
    use vbo::acquisition::exclusions;
    use vbo::acquisition::mixture::{mixture_spread, MixtureImprovement, MixtureRiskImprovement};
    let model = fitted(1);
    let failures = model.failures().expect("a failure part");
    let fitted_mixture = Mixture::fitted(&model, failures);
    let mean = |t: &[f64]| model.predict_mixture(t).expect("a mixture").mean();
    // The pending policy: the fitted mixture's least mean on a grid, below
    // every trial's, so that the EI's bar must come from it.
    let theta_p = (0..=1000)
        .map(|i| f64::from(i) / 1000.0)
        .min_by(|a, b| mean(&[*a]).total_cmp(&mean(&[*b])))
        .expect("a grid");
    let pending = vec![vec![theta_p]];
    let least_trial = model
        .x()
        .iter()
        .chain(failures.x())
        .map(|t| mean(t))
        .fold(f64::INFINITY, f64::min);
    assert!(mean(&pending[0]) < least_trial, "{theta_p}");
    let believer = model.believer(&pending).expect("believes");
    let believing = Mixture::believing(&model, failures, &believer, &pending);
    let zp = model.to_model_space(&pending[0])[0];
    for i in 0..=200 {
        let z = f64::from(i) / 200.0;
        let (m0, v0, _, _) = mixture_moments(&fitted_mixture, &[z]).expect("finite");
        let (m1, v1, _, _) = mixture_moments(&believing, &[z]).expect("finite");
        assert!(
            (m1 - m0).abs() <= 1e-9 * m0.abs().max(1.0),
            "z {z}: {m1} vs {m0}"
        );
        assert!(v1 <= v0 * (1.0 + 1e-12), "z {z}: {v1} vs {v0}");
    }
    let (_, v0, _, _) = mixture_moments(&fitted_mixture, &[zp]).expect("finite");
    let (_, v1, _, _) = mixture_moments(&believing, &[zp]).expect("finite");
    println!("at the pending policy θ = {theta_p}: variance {v0:.6} → {v1:.6}");
    assert!(v1 < v0 * (1.0 - 1e-6), "{v1} vs {v0}");

    let balls = exclusions(model.surrogate(), &[vec![zp]]);
    let scale = 0.1 * model.surrogate().cost_signal_std() * model.output_transform().std;
    let open = MixtureImprovement::new(&believing, 0.1, 80).expect("prepares");
    let ei = MixtureImprovement::new(&believing, 0.1, 80)
        .expect("prepares")
        .excluding(balls.clone());
    let bar = mean(&pending[0]) + scale;
    assert!(
        (ei.bar() - bar).abs() <= 1e-12 * bar.abs(),
        "{} vs {bar}",
        ei.bar()
    );
    let kappa = 1.5;
    let target = |z: &[f64]| {
        let s = mixture_spread(&believing, z).expect("finite");
        s.mean + kappa * s.risk_var.max(0.0).sqrt()
    };
    let risk_open = MixtureRiskImprovement::new(&believing, kappa, 0.1).expect("prepares");
    let risk = MixtureRiskImprovement::new(&believing, kappa, 0.1)
        .expect("prepares")
        .excluding(balls.clone());
    let least_target = model
        .x()
        .iter()
        .chain(failures.x())
        .chain(&pending)
        .map(|t| target(&model.to_model_space(t)))
        .fold(f64::INFINITY, f64::min);
    let risk_bar = least_target + scale;
    assert!(
        (risk.bar() - risk_bar).abs() <= 1e-12 * risk_bar.abs(),
        "{} vs {risk_bar}",
        risk.bar()
    );
    let mut g = [0.0];
    let centre = [
        (ei.ln_ei(&[zp], &mut g), open.ln_ei(&[zp], &mut g)),
        (risk.ln_ei(&[zp], &mut g), risk_open.ln_ei(&[zp], &mut g)),
    ];
    for (penalized, free) in centre {
        assert!(penalized <= free - 20.0, "{penalized} vs {free}");
    }
    let radius = balls[0].radius;
    println!("ball radius {radius:.4} about z = {zp:.4}");
    // The relative error of `ln`'s gradient at `z` against central
    // differences of its value.
    let gradient_error = |ln: &dyn Fn(&[f64], &mut [f64]) -> f64, z: f64| {
        let mut g = [0.0];
        assert!(ln(&[z], &mut g).is_finite(), "z {z}");
        let fd = central_difference(|z| ln(&[z], &mut [0.0]), z);
        (g[0] - fd).abs() / fd.abs().max(1e-2)
    };
    let mut worst = 0.0_f64;
    for offset in [-3.0, -1.0, -0.5, -0.1, 0.1, 0.5, 1.0, 3.0] {
        let z = zp + offset * radius;
        if !(0.0..=1.0).contains(&z) {
            continue;
        }
        for error in [
            gradient_error(&|z, g| ei.ln_ei(z, g), z),
            gradient_error(&|z, g| risk.ln_ei(z, g), z),
        ] {
            worst = worst.max(error);
            assert!(error <= 1e-5, "z {z}: relative error {error}");
        }
    }
    println!("worst relative gradient error {worst:.2e}");
}

/// A simulated objective whose trials fail one time in three, recorded
/// with the penalty, and a scenario that models those failures as falls.
const MIXTURE_RUN: &str = r#"
name = "mixture-run"

[objective]
kind = "two_minima"
failure_rate = 0.3

[[parameters]]
name = "x"
low = 0.0
high = 1.0

[surrogate]
kind = "vhgp"
restarts = 3
failures = "mixture"

[[phases]]
kind = "random"
count = 10

[[phases]]
kind = "ei"
count = 6
xi = 0.1

[[phases]]
kind = "cb"
count = 2
kappa = 1.0

[acquisition]
restarts = 5

[report]
kappas = [2.0, -2.0]

[failures]
policy = "penalty"
penalty = 3.0
"#;

fn run(scenario: &vbo::Scenario, dir: &std::path::Path, resume: bool) {
    let options = vbo::experiment::RunOptions {
        seed: 4,
        out: dir.to_owned(),
        resume,
        force: false,
        stop: None,
    };
    vbo::experiment::run(scenario, &options, &mut |_| {}).expect("runs");
}

/// The mixture fitted to the journal's first `n` trials (failed when the
/// `failure` column is set) on trial `n + 1`'s suggestion stream, as the
/// optimizer fits it (after the ε coin of an `ei` trial), and that stream.
fn refit(rows: &[Vec<String>], n: usize, coin: bool) -> (Model, ChaCha8Rng) {
    let before = &rows[1..=n];
    let x: Vec<Vec<f64>> = before
        .iter()
        .map(|r| vec![r[2].parse().expect("x")])
        .collect();
    let y: Vec<f64> = before.iter().map(|r| r[3].parse().expect("cost")).collect();
    let flags: Vec<bool> = before.iter().map(|r| !r[4].is_empty()).collect();
    let mut rng = vbo::optimizer::stream(4, n, vbo::optimizer::Stream::Suggest);
    if coin {
        let _epsilon_coin: f64 = rng.gen();
    }
    let settings = FitSettings {
        restarts: 3,
        ..FitSettings::default()
    };
    let fitted = Model::fit_with_failures(
        None,
        SurrogateKind::Vhgp,
        vec!["x".to_owned()],
        &[(0.0, 1.0)],
        Vec::new(),
        &x,
        &y,
        &flags,
        &settings,
        &mut rng,
    )
    .expect("fits");
    (fitted, rng)
}

#[test]
fn a_run_with_failures_mixture_searches_and_selects_on_the_mixture() {
    use vbo::acquisition::mixture::MixtureImprovement;
    let scenario = vbo::Scenario::parse(MIXTURE_RUN, "mixture-run.toml").expect("scenario");
    let dir = tempfile::tempdir().expect("temp dir");
    run(&scenario, dir.path(), false);
    let journal = std::fs::read_to_string(dir.path().join("evaluations.csv")).expect("journal");
    let rows = rows(&journal);
    let model = Model::load(&dir.path().join("model.json")).expect("model.json");
    let failed_rows = rows[1..].iter().filter(|r| !r[4].is_empty()).count();
    assert!(failed_rows >= 2, "{journal}");
    assert_eq!(
        model.failures().expect("a failure part").x().len(),
        failed_rows
    );
    let selections =
        std::fs::read_to_string(dir.path().join("selections.csv")).expect("selections");
    assert!(selections.starts_with("kappa,x,mean,std,noise_std,latent_std,fail_probability\n"));

    // Trial 11 (the first of EI) is the maximizer of the mixture's EI on
    // the mixture fitted to the 10 random trials, on trial 11's stream.
    let problem = Slsqp::new(vec![0.0], vec![1.0]).expect("a box");
    let (fitted, mut rng) = refit(&rows, 10, true);
    let ei = MixtureImprovement::new(
        &Mixture::fitted(&fitted, fitted.failures().expect("a failure part")),
        0.1,
        vbo::acquisition::DEFAULT_NODES,
    )
    .expect("prepares");
    let (z, _) = ei.maximize(&problem, 5, &mut rng).expect("maximizes");
    let trial_11: f64 = rows[11][2].parse().expect("x");
    assert_eq!(fitted.from_model_space(&z)[0], trial_11);

    // Trial 17 (the first of CB) maximizes the mixture's CB at κ = 1 on
    // the mixture fitted to the 16 trials before it.
    let (fitted, mut rng) = refit(&rows, 16, false);
    let f = fitted.failures().expect("a failure part");
    let chosen = select_mixture(
        &Mixture::fitted(&fitted, f),
        &problem,
        SelectionRule::Cb,
        &[1.0],
        5,
        &mut rng,
    )
    .expect("selects");
    let trial_17: f64 = rows[17][2].parse().expect("x");
    assert_eq!(fitted.from_model_space(&chosen[0].z)[0], trial_17);

    // A run cut after 12 trials resumes to the same files: the journal's
    // failures are replayed as falls.
    let cut = tempfile::tempdir().expect("temp dir");
    let lines: Vec<&str> = journal.lines().collect();
    std::fs::write(
        cut.path().join("evaluations.csv"),
        lines[..13].join("\n") + "\n",
    )
    .expect("writes");
    std::fs::copy(
        dir.path().join("vbo-run.json"),
        cut.path().join("vbo-run.json"),
    )
    .expect("copies");
    run(&scenario, cut.path(), true);
    for file in ["evaluations.csv", "model.json", "selections.csv"] {
        assert_eq!(
            std::fs::read(cut.path().join(file)).expect("resumed"),
            std::fs::read(dir.path().join(file)).expect("whole"),
            "{file}"
        );
    }

    // The paper's treatment of the same scenario searches differently.
    let noise = vbo::Scenario::parse(
        &MIXTURE_RUN.replace("failures = \"mixture\"", "failures = \"noise\""),
        "noise.toml",
    )
    .expect("scenario");
    let other = tempfile::tempdir().expect("temp dir");
    run(&noise, other.path(), false);
    let noise_journal =
        std::fs::read_to_string(other.path().join("evaluations.csv")).expect("journal");
    assert_ne!(noise_journal, journal);
    // The risk rule selects on the same mixture: a run with it searches as
    // this one did and its selections carry the fall probability.
    let with_risk = MIXTURE_RUN.replace("[report]\n", "[report]\nselection = \"risk\"\n");
    let risk = vbo::Scenario::parse(&with_risk, "risk.toml").expect("parses");
    let risk_dir = tempfile::tempdir().expect("temp dir");
    run(&risk, risk_dir.path(), false);
    let risk_journal =
        std::fs::read_to_string(risk_dir.path().join("evaluations.csv")).expect("journal");
    assert_eq!(risk_journal, journal);
    let picks = std::fs::read_to_string(risk_dir.path().join("selections.csv")).expect("picks");
    assert!(
        picks
            .lines()
            .next()
            .is_some_and(|h| h.ends_with("fail_probability")),
        "{picks}"
    );
}

/// MIXTURE_RUN with its `ei` phase replaced by `phase`, run: trial 11 (the
/// phase's first), the mixture fitted to the 10 random trials on its
/// stream, and that stream.
fn first_trial_of(phase: &str) -> (f64, Model, ChaCha8Rng) {
    let text = MIXTURE_RUN.replace("kind = \"ei\"\ncount = 6\nxi = 0.1\n", phase);
    assert_ne!(text, MIXTURE_RUN);
    let scenario = vbo::Scenario::parse(&text, "phase.toml").expect("scenario");
    let dir = tempfile::tempdir().expect("temp dir");
    run(&scenario, dir.path(), false);
    let journal = std::fs::read_to_string(dir.path().join("evaluations.csv")).expect("journal");
    let rows = rows(&journal);
    let (fitted, rng) = refit(&rows, 10, false);
    (rows[11][2].parse().expect("x"), fitted, rng)
}

/// Trial 11 of a run whose `ei` phase is `phase` is where `pick` (the
/// maximizer of the mixture's criterion, model space) goes on the mixture
/// refitted on its stream, and the cost model's own `criterion` (on the
/// same stream) would have sent it elsewhere.
fn assert_the_mixture_chose(phase: &str, criterion: &vbo::acquisition::Criterion, pick: Pick) {
    let (trial_11, fitted, rng) = first_trial_of(phase);
    let problem = Slsqp::new(vec![0.0], vec![1.0]).expect("a box");
    let mixture = Mixture::fitted(&fitted, fitted.failures().expect("a failure part"));
    let z = pick(&mixture, &problem, &mut rng.clone());
    assert_eq!(fitted.from_model_space(&z)[0], trial_11);
    let cost_model_only =
        vbo::acquisition::maximize(fitted.surrogate(), criterion, &problem, 5, &mut rng.clone())
            .expect("maximizes");
    let elsewhere = fitted.from_model_space(&cost_model_only.z)[0];
    println!("trial 11 at {trial_11:.4}; the cost model's own criterion at {elsewhere:.4}");
    assert!(
        (elsewhere - trial_11).abs() > 1e-3,
        "{elsewhere} vs {trial_11}"
    );
}

/// The mixture criterion's maximizer over a problem, from a stream.
type Pick = fn(&Mixture, &Slsqp, &mut ChaCha8Rng) -> Vec<f64>;

/// An `eri` phase on a mixture scenario searches the mixture: trial 11 is
/// the maximizer of the mixture's ERI on the mixture fitted to the 10
/// random trials, on trial 11's stream, not the ERI of the cost model of
/// the trials that did not fail.
#[test]
fn an_eri_phase_on_a_mixture_scenario_searches_the_mixtures_eri() {
    use vbo::acquisition::mixture::MixtureImprovement;
    assert_the_mixture_chose(
        "kind = \"eri\"\ncount = 6\nkappa = 1.0\nxi0 = 0.1\n",
        &vbo::acquisition::Criterion::eri(1.0, 0.1),
        |mixture, problem, rng| {
            let nodes = vbo::acquisition::DEFAULT_NODES;
            let eri = MixtureImprovement::eri(mixture, 1.0, 0.1, nodes).expect("prepares");
            eri.maximize(problem, 5, rng).expect("maximizes").0
        },
    );
}

/// A `risk_ei` phase on a mixture scenario (what `vbo-plus` runs where
/// falls are modelled as falls) searches the mixture: trial 11 is the
/// maximizer of the mixture's risk EI on the mixture fitted to the 10
/// random trials, on trial 11's stream, not the risk EI of the cost model
/// of the trials that did not fail.
#[test]
fn a_risk_ei_phase_on_a_mixture_scenario_searches_the_mixtures_risk_ei() {
    use vbo::acquisition::mixture::MixtureRiskImprovement;
    assert_the_mixture_chose(
        "kind = \"risk_ei\"\ncount = 6\nkappa = 1.5\nxi = 0.1\nepsilon = 0.0\n",
        &vbo::acquisition::Criterion::RiskEi {
            kappa: 1.5,
            xi: 0.1,
        },
        |mixture, problem, rng| {
            let ei = MixtureRiskImprovement::new(mixture, 1.5, 0.1).expect("prepares");
            ei.maximize(problem, 5, rng).expect("maximizes").0
        },
    );
}

/// A batch on a mixture scenario searches the mixture beside its pending
/// trials. In `vbo run --workers 2`, the second member of each batch is the
/// maximizer of the mixture's criterion on the mixture fitted to the trials
/// before the batch, its cost model believing the first member, with the
/// first member's local penalty: for an `ei` batch (trials 11-12) the
/// mixture's EI, for a `cb` batch (17-18) its CB through the softplus. The
/// cost model's own believer would have picked elsewhere, so the test fails
/// without the mixture's batch path.
#[test]
fn a_batch_on_a_mixture_scenario_searches_the_mixture_believing_its_pending_trials() {
    use vbo::acquisition::mixture::MixtureImprovement;
    use vbo::acquisition::{exclusions, maximize_excluding, Criterion};
    let scenario = vbo::Scenario::parse(MIXTURE_RUN, "mixture-run.toml").expect("scenario");
    let dir = tempfile::tempdir().expect("temp dir");
    let options = vbo::experiment::RunOptions {
        seed: 4,
        out: dir.path().to_owned(),
        resume: false,
        force: false,
        stop: None,
    };
    vbo::experiment::run_batched(&scenario, &options, 2, &mut |_| {}).expect("runs");
    let journal = std::fs::read_to_string(dir.path().join("evaluations.csv")).expect("journal");
    let rows = rows(&journal);
    let x = |trial: usize| -> f64 { rows[trial][2].parse().expect("x") };
    let problem = Slsqp::new(vec![0.0], vec![1.0]).expect("a box");
    for (first, coin) in [(11, true), (17, false)] {
        // The batch's model: fitted on the first member's stream.
        let (fitted, _) = refit(&rows, first - 1, coin);
        let failures = fitted.failures().expect("a failure part");
        let pending = vec![vec![x(first)]];
        let believer = fitted.believer(&pending).expect("believes");
        let mixture = Mixture::believing(&fitted, failures, &believer, &pending);
        let balls = exclusions(fitted.surrogate(), &[fitted.to_model_space(&pending[0])]);
        let mut rng = vbo::optimizer::stream(4, first, vbo::optimizer::Stream::Suggest);
        if coin {
            let _epsilon_coin: f64 = rng.gen();
        }
        let (z, cost_only) = if coin {
            let ei = MixtureImprovement::new(&mixture, 0.1, vbo::acquisition::DEFAULT_NODES)
                .expect("prepares")
                .excluding(balls.clone());
            let (z, _) = ei
                .maximize(&problem, 5, &mut rng.clone())
                .expect("maximizes");
            let criterion = Criterion::vhgp_ei(0.1);
            let other = maximize_excluding(&believer, &criterion, &problem, 5, balls, &mut rng)
                .expect("maximizes");
            (z, other.z)
        } else {
            let chosen = vbo::acquisition::mixture::maximize_cb_excluding(
                &mixture,
                1.0,
                &balls,
                &problem,
                5,
                &mut rng.clone(),
            )
            .expect("maximizes");
            let criterion = Criterion::Cb { kappa: 1.0 };
            let other = maximize_excluding(&believer, &criterion, &problem, 5, balls, &mut rng)
                .expect("maximizes");
            (chosen, other.z)
        };
        let second = x(first + 1);
        assert_eq!(
            fitted.from_model_space(&z)[0],
            second,
            "trial {}",
            first + 1
        );
        assert_ne!(second, x(first), "the batch's members differ");
        let elsewhere = fitted.from_model_space(&cost_only)[0];
        println!(
            "trial {}: {second:.4}, beside {:.4}; the cost model's believer: {elsewhere:.4}",
            first + 1,
            x(first)
        );
        assert!((elsewhere - second).abs() > 1e-3, "{elsewhere} vs {second}");
    }
}

/// The constant failure cost (too few failures for a regression) is the
/// sample mean and unbiased variance of the failed trials' costs; one
/// failure has no spread, and none (or a non-finite cost) gives no failure
/// cost at all.
#[test]
fn the_failure_cost_is_the_failed_trials_sample_moments() {
    assert_eq!(
        FailureCost::of(&[2.5]),
        Some(FailureCost {
            mean: 2.5,
            var: 0.0
        })
    );
    // (1, 2, 4): mean 7/3, squared deviations 16/9 + 1/9 + 25/9 over 2.
    let three = FailureCost::of(&[1.0, 2.0, 4.0]).expect("three costs");
    assert!((three.mean - 7.0 / 3.0).abs() <= 1e-15);
    assert!((three.var - 7.0 / 3.0).abs() <= 1e-15);
    assert_eq!(FailureCost::of(&[]), None);
    assert_eq!(FailureCost::of(&[1.0, f64::NAN]), None);
    assert_eq!(FailureCost::of(&[1.0, f64::INFINITY]), None);
}

/// The mixture's CB takes κ up to ±[`MAX_KAPPA`] inclusive, as eq. 19's
/// CB does, and refuses a κ past it or not finite, naming it.
///
/// [`MAX_KAPPA`]: vbo::acquisition::MAX_KAPPA
#[test]
fn the_mixture_cb_takes_kappa_up_to_its_limit() {
    use vbo::acquisition::{AcquisitionError, MAX_KAPPA};
    let model = fitted(1);
    let failures = model.failures().expect("a failure part");
    let problem = Slsqp::new(vec![0.0], vec![1.0]).expect("a box");
    let select = |kappa: f64| {
        select_mixture(
            &Mixture::fitted(&model, failures),
            &problem,
            SelectionRule::Cb,
            &[kappa],
            2,
            &mut ChaCha8Rng::seed_from_u64(1),
        )
    };
    for kappa in [MAX_KAPPA, -MAX_KAPPA] {
        let chosen = select(kappa).expect("at the limit");
        assert_eq!(chosen[0].kappa, kappa);
    }
    for kappa in [
        MAX_KAPPA * (1.0 + 1e-15),
        -MAX_KAPPA - 1.0,
        f64::NAN,
        f64::INFINITY,
    ] {
        match select(kappa) {
            Err(AcquisitionError::KappaRange { kappa: got, .. }) => {
                assert!(got.to_bits() == kappa.to_bits(), "{got} vs {kappa}")
            }
            other => panic!("κ = {kappa}: {other:?}"),
        }
    }
}

/// The study's `vbo-mixture` method is the scenario's search with
/// `failures = "mixture"`: on a scenario that leaves the failures as noise,
/// its journal is byte for byte that of `vbo run` of the same scenario with
/// the setting written in, its model holds a failure part and its
/// selections a fall probability, while the `vbo` method's do not.
#[test]
fn the_studys_vbo_mixture_method_runs_the_scenario_with_the_failure_mixture() {
    use vbo::study::{self, Method, Settings};
    let noise = MIXTURE_RUN.replace("failures = \"mixture\"\n", "");
    assert_ne!(noise, MIXTURE_RUN);
    let scenario = vbo::Scenario::parse(&noise, "noise.toml").expect("scenario");
    let dir = tempfile::tempdir().expect("temp dir");
    let settings = Settings {
        seeds: vec![4],
        methods: vec![Method::Vbo, Method::VboMixture, Method::VboPlusMixture],
        truth: vbo::study::truth::TruthSettings::default(),
        rules: vec![vbo::acquisition::SelectionRule::Cb],
        workers: 1,
    };
    let outcome = study::run(&[scenario], &settings, dir.path(), None, &|_| {}).expect("study");
    assert_eq!(outcome.ran, 3);
    let folder = |method: &str| dir.path().join(format!("runs/mixture-run/{method}/seed4"));

    let with_setting = vbo::Scenario::parse(MIXTURE_RUN, "mixture-run.toml").expect("scenario");
    let direct = tempfile::tempdir().expect("temp dir");
    run(&with_setting, direct.path(), false);
    let journal = |d: &std::path::Path| std::fs::read(d.join("evaluations.csv")).expect("journal");
    assert_eq!(journal(&folder("vbo-mixture")), journal(direct.path()));
    assert_ne!(journal(&folder("vbo")), journal(direct.path()));
    // vbo-plus-mixture is the preset on the mixture scenario.
    let plus = format!("preset = \"vbo-plus\"\n{MIXTURE_RUN}");
    let plus = vbo::Scenario::parse(&plus, "mixture-run.toml").expect("scenario");
    let plus_direct = tempfile::tempdir().expect("temp dir");
    run(&plus, plus_direct.path(), false);
    assert_eq!(
        journal(&folder("vbo-plus-mixture")),
        journal(plus_direct.path())
    );
    assert_ne!(journal(&folder("vbo-plus-mixture")), journal(direct.path()));

    let mixture = Model::load(&folder("vbo-mixture").join("model.json")).expect("model");
    assert!(mixture.failures().is_some());
    let plain = Model::load(&folder("vbo").join("model.json")).expect("model");
    assert!(plain.failures().is_none());
    let header = |method: &str| {
        let text = std::fs::read_to_string(folder(method).join("selections.csv")).expect("csv");
        text.lines().next().expect("a header").to_owned()
    };
    assert!(header("vbo-mixture").ends_with(",fail_probability"));
    assert!(!header("vbo").contains("fail_probability"));
    let markdown = std::fs::read_to_string(dir.path().join("summary.md")).expect("summary.md");
    assert!(markdown.contains("Paired by seed: vbo-mixture's regret minus the other method's"));
    let plus_table = markdown
        .split("Paired by seed: vbo-plus-mixture's regret")
        .nth(1)
        .and_then(|rest| rest.split("\n\n").nth(1))
        .expect("a vbo-plus-mixture table");
    for other in ["| vbo-mixture |", "| vbo |"] {
        assert!(plus_table.contains(other), "{other} in {plus_table}");
    }
}
