//! Property tests on the numerics (issue #10), over random well-posed data
//! sets: N = 5-30 policies in D = 1-3 dimensions kept apart by a minimum
//! distance, costs a smooth function plus heteroscedastic noise.
//!
//! 1. The VHGP bound F (eq. 7) and F̂ (eq. 18) are finite, and their
//!    analytic gradients match central finite differences (the GP log
//!    evidence's same property is in src/surrogate/gp/tests.rs).
//! 2. Fitted models of both kinds predict V ≥ 0 (the total, the latent c*²
//!    and the noise) inside the box, far outside it and at the training
//!    points.
//! 3. The transforms: a model fitted on (a∘X + b, c·y + d), with the bounds
//!    mapped the same way, predicts c·mean + d and c·std at the mapped
//!    points. What holds to 1e-8 and what does not is documented at
//!    [`fits_are_invariant_to_shifting_and_scaling`].
//! 4. CB (eq. 19) at κ = 0, 1.5, −2 equals its hand formula from the
//!    original-units prediction, and the policy `optimizer::select` returns is no worse
//!    than the best tried one.
//!
//! (EI's hand bounds are a property test in `tests/acquisition_ei.rs`.)
//!
//! Every property runs a fixed number of cases from a fixed proptest seed
//! and writes no failure files (`failure_persistence: None`): a failure
//! panics with the minimal failing input, which the fixed seed reproduces.
//! Each test prints the worst value of what it measured.

use std::cell::Cell;

use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vbo::acquisition::{Acquisition, Criterion};
use vbo::optimizer;
use vbo::surrogate::fit::{FitSettings, BASE_JITTER};
use vbo::surrogate::model::{Model, ModelError, SurrogateKind};
use vbo::surrogate::prior::Priors;
use vbo::surrogate::vhgp::{self, Layout};

mod common;
use common::property::{central_differences, check, dataset, shape, worst_relative_error, FD_REL};

// ---------------------------------------------------------------------------
// Property 1: the evidence and its gradient.

/// A VHGP parameter vector (see [`Layout`]) in the region a fit explores:
/// λ in [¼, 1] (around the homoscedastic ½), σ_f² in [e^{−1}, e], length
/// scales in [0.1, 1.5], σ_g² in [e^{−3}, 1], μ₀ in [−5, −1].
fn vhgp_parameters(n: usize, d: usize) -> impl Strategy<Value = Vec<f64>> {
    let half = 0.5_f64.ln();
    let len = 0.1_f64.ln()..1.5_f64.ln();
    (
        prop::collection::vec(half - 0.69..half + 0.69, n),
        -1.0..1.0f64,
        prop::collection::vec(len.clone(), d),
        -3.0..0.0f64,
        prop::collection::vec(len, d),
        -5.0..-1.0f64,
    )
        .prop_map(|(lambda, kfv, kfl, kgv, kgl, mu0)| {
            let mut p = lambda;
            p.push(kfv);
            p.extend(kfl);
            p.push(kgv);
            p.extend(kgl);
            p.push(mu0);
            p
        })
}

/// Cases of property 1 (each a few milliseconds).
const GRADIENT_CASES: u32 = 256;

/// F and F̂ are finite at the base jitter and their gradients are within
/// [`FD_REL`] of central differences with step [`FD_STEP`].
#[test]
fn vhgp_bound_is_finite_and_its_gradient_matches_finite_differences() {
    let strategy =
        shape().prop_flat_map(|(n, d, seed)| (Just(n), Just(d), Just(seed), vhgp_parameters(n, d)));
    let worst = check(GRADIENT_CASES, strategy, |(n, d, seed, p)| {
        let (x, y) = dataset(seed, n, d);
        let layout = Layout { n, d };
        let priors = Priors::default();
        let e = vhgp::bound(&x, &y, &p, BASE_JITTER)
            .ok_or_else(|| TestCaseError::fail(format!("F not computable at {p:?}")))?;
        prop_assert!(e.value.is_finite(), "F = {}", e.value);
        let f = |q: &[f64]| vhgp::bound(&x, &y, q, BASE_JITTER).map_or(f64::NAN, |e| e.value);
        let err_f = worst_relative_error(&e.gradient, &central_differences(f, &p));
        prop_assert!(
            err_f <= FD_REL,
            "F gradient off by {err_f:e} (N = {n}, D = {d})"
        );

        let mut g = e.gradient.clone();
        let f_hat = e.value + vhgp::log_prior(layout, &p, &priors, &mut g);
        prop_assert!(f_hat.is_finite(), "F̂ = {f_hat}");
        let with_priors = |q: &[f64]| {
            let mut scratch = vec![0.0; q.len()];
            f(q) + vhgp::log_prior(layout, q, &priors, &mut scratch)
        };
        let err_hat = worst_relative_error(&g, &central_differences(with_priors, &p));
        prop_assert!(
            err_hat <= FD_REL,
            "F̂ gradient off by {err_hat:e} (N = {n}, D = {d})"
        );
        Ok(err_f.max(err_hat))
    });
    println!("VHGP F, F̂: worst relative gradient error {worst:.2e} (tolerance {FD_REL:e})");
}

// ---------------------------------------------------------------------------
// Properties 2-4: fitted models.

/// Parameter bounds for D dimensions: lower in [−10, 10], width in
/// [0.1, 20] (log-uniform).
fn bounds(d: usize) -> impl Strategy<Value = Vec<(f64, f64)>> {
    prop::collection::vec((-10.0..10.0f64, 0.1_f64.ln()..20.0_f64.ln()), d)
        .prop_map(|b| b.into_iter().map(|(lo, w)| (lo, lo + w.exp())).collect())
}

/// A data set with bounds and a fit seed: (N, D, data seed, bounds, fit seed).
fn problem() -> impl Strategy<Value = (usize, usize, u64, Vec<(f64, f64)>, u64)> {
    shape().prop_flat_map(|(n, d, seed)| (Just(n), Just(d), Just(seed), bounds(d), any::<u64>()))
}

/// The unit-box data set mapped into `bounds`, costs scaled by 3 and
/// shifted by 7 (so original units are not model space).
fn original_units(x: &[Vec<f64>], y: &[f64], bounds: &[(f64, f64)]) -> (Vec<Vec<f64>>, Vec<f64>) {
    let theta = x
        .iter()
        .map(|z| {
            z.iter()
                .zip(bounds)
                .map(|(z, (lo, hi))| lo + (hi - lo) * z)
                .collect()
        })
        .collect();
    (theta, y.iter().map(|v| 3.0 * v + 7.0).collect())
}

/// `Model::fit` with the default settings (10 restarts, default priors and
/// tolerances: what `vbo fit` uses) and a ChaCha8 stream from `seed`.
fn fit(
    kind: SurrogateKind,
    bounds: &[(f64, f64)],
    x: &[Vec<f64>],
    y: &[f64],
    seed: u64,
) -> Result<Model, ModelError> {
    let names = (0..bounds.len()).map(|i| format!("theta{i}")).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    Model::fit(
        kind,
        names,
        bounds,
        Vec::new(),
        x,
        y,
        &FitSettings::default(),
        &mut rng,
    )
}

fn fit_or_fail(
    kind: SurrogateKind,
    bounds: &[(f64, f64)],
    x: &[Vec<f64>],
    y: &[f64],
    seed: u64,
) -> Result<Model, TestCaseError> {
    fit(kind, bounds, x, y, seed)
        .map_err(|e| TestCaseError::fail(format!("{kind:?} fit failed: {e}")))
}

/// Model-space test points: `inside` uniform in the unit box and `outside`
/// in [−3, 4]^D with at least one coordinate beyond [−1, 2] (a box width or
/// more away from the data).
fn test_points(seed: u64, d: usize, inside: usize, outside: usize) -> Vec<Vec<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x7e57);
    let mut points: Vec<Vec<f64>> = (0..inside)
        .map(|_| (0..d).map(|_| rng.gen::<f64>()).collect())
        .collect();
    while points.len() < inside + outside {
        let z: Vec<f64> = (0..d).map(|_| -3.0 + 7.0 * rng.gen::<f64>()).collect();
        if z.iter().any(|v| !(-1.0..=2.0).contains(v)) {
            points.push(z);
        }
    }
    points
}

/// Cases of property 2 (each fits both kinds).
const VARIANCE_CASES: u32 = 64;

/// V ≥ 0 at 20 points inside the box, 20 well outside it and at every
/// training point, for both kinds, through `Model::predict` (original
/// units) and the model-space surrogate (`predict` and
/// `predict_with_gradient`).
#[test]
fn fitted_models_predict_non_negative_variances() {
    let points_checked = Cell::new(0.0);
    check(
        VARIANCE_CASES,
        problem(),
        |(n, d, seed, bounds, fit_seed)| {
            let (x, y) = dataset(seed, n, d);
            let (theta_x, cost) = original_units(&x, &y, &bounds);
            for kind in [SurrogateKind::Vhgp, SurrogateKind::Gp] {
                let model = fit_or_fail(kind, &bounds, &theta_x, &cost, fit_seed)?;
                let mut points = test_points(seed, d, 20, 20);
                points.extend(model.surrogate().training_inputs().iter().cloned());
                for z in &points {
                    let p = model.predict(&model.from_model_space(z));
                    let noise_var = (p.noise_log_mean + 0.5 * p.noise_log_var).exp();
                    prop_assert!(
                        p.var.is_finite() && p.var >= 0.0 && p.std.is_finite(),
                        "{kind:?}: V = {} at z = {z:?}",
                        p.var
                    );
                    prop_assert!(
                        p.latent_var.is_finite() && p.latent_var >= 0.0,
                        "{kind:?}: c*² = {} at z = {z:?}",
                        p.latent_var
                    );
                    prop_assert!(
                        noise_var.is_finite() && noise_var >= 0.0 && p.noise_log_var >= 0.0,
                        "{kind:?}: noise variance {noise_var}, σ*² = {} at z = {z:?}",
                        p.noise_log_var
                    );
                    let (with_gradient, _) = model.surrogate().predict_with_gradient(z);
                    for m in [model.surrogate().predict(z), with_gradient] {
                        prop_assert!(
                            m.variance().is_finite() && m.variance() >= 0.0,
                            "{kind:?}: model-space V = {} at z = {z:?}",
                            m.variance()
                        );
                        prop_assert!(
                            m.latent_var >= 0.0 && m.noise_log_var >= 0.0,
                            "{kind:?}: model-space c*² = {}, σ*² = {} at z = {z:?}",
                            m.latent_var,
                            m.noise_log_var
                        );
                    }
                }
                points_checked.set(points_checked.get() + points.len() as f64);
            }
            Ok(0.0)
        },
    );
    println!(
        "V ≥ 0: {} predictions checked over {VARIANCE_CASES} data sets × 2 kinds",
        points_checked.get()
    );
}

/// A log-uniform draw in `[lo, hi]`.
fn log_uniform(lo: f64, hi: f64) -> impl Strategy<Value = f64> {
    (lo.ln()..hi.ln()).prop_map(f64::exp)
}

/// The model-space training data of a fitted model: (z rows flattened, y).
fn model_space_data(model: &Model) -> (Vec<f64>, Vec<f64>) {
    let z = model.surrogate().training_inputs().concat();
    let y = match (model.vhgp(), model.gp()) {
        (Some(v), _) => v.targets().to_vec(),
        (_, Some(g)) => g.targets().to_vec(),
        (None, None) => Vec::new(),
    };
    (z, y)
}

fn max_abs_difference(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max)
}

/// `mapped`'s data, bounds and transforms with `original`'s model-space
/// hyperparameters, Λ and jitter: what `Model::fit` on the mapped data
/// would return if its optimizer had ended exactly where the original
/// fit's did. Built through `model.json`, the only public way to give a
/// model its hyperparameters.
fn with_fitted_state_of(original: &Model, mapped: &Model) -> Result<Model, TestCaseError> {
    let parse = |m: &Model| -> Result<serde_json::Value, TestCaseError> {
        let text = m
            .to_json()
            .map_err(|e| TestCaseError::fail(e.to_string()))?;
        serde_json::from_str(&text).map_err(|e| TestCaseError::fail(e.to_string()))
    };
    let from = parse(original)?;
    let mut file = parse(mapped)?;
    for field in ["kf", "kg", "mu0", "noise_variance", "lambda", "jitter"] {
        file[field] = from[field].clone();
    }
    Model::from_json(&file.to_string()).map_err(|e| TestCaseError::fail(e.to_string()))
}

/// The worst gap of `mapped` from `c·original + shift` over `points`
/// (model space of `original`): max over points of
/// `|mean' − (c·mean + d)|` and `|std' − c·std|`, both over `c·std`.
fn worst_gap(
    original: &Model,
    mapped: &Model,
    map: impl Fn(&[f64]) -> Vec<f64>,
    c: f64,
    shift: f64,
    points: &[Vec<f64>],
) -> f64 {
    points
        .iter()
        .map(|z| {
            let theta = original.from_model_space(z);
            let p = original.predict(&theta);
            let q = mapped.predict(&map(&theta));
            let unit = c * p.std;
            ((q.mean - (c * p.mean + shift)).abs() / unit).max((q.std - c * p.std).abs() / unit)
        })
        .fold(0.0, f64::max)
}

/// Cases of property 3 (each two fits of one kind).
const INVARIANCE_CASES: u32 = 192;
/// The invariance tolerance of the issue, relative to c·std.
const INVARIANCE_REL: f64 = 1e-8;
/// How many rounding scales the model-space data of the two fits may
/// differ by (see below).
const DATA_ROUNDING: f64 = 16.0;
/// What a whole VHGP fit is held to instead (see below).
const VHGP_FIT_REL: f64 = 1e-2;

/// Property 3. Fits `Model` on (X, y) with bounds B and on
/// (a∘X + b, c·y + d) with bounds a∘B + b, same seed and settings
/// (a_d, c log-uniform in [0.01, 100], b_d in [−100, 100], d in
/// [−1000, 1000]), and compares predictions at 10 points inside the box, 10
/// outside and the training points. Checked:
///
/// - the model-space data of the two fits agree to [`DATA_ROUNDING`] times
///   their rounding scale, `ε max|θ'| / (hi' − lo')` for z and
///   `ε max|y'| / std(y')` for y: they are not bit-identical, since
///   `(θ' − lo') / (hi' − lo')` and the standardization round after the
///   shift (up to ~1e-11 absolute when the shift dwarfs the range);
/// - with the original fit's hyperparameters, Λ and jitter on the mapped
///   data and transforms ([`with_fitted_state_of`]), predictions agree to
///   [`INVARIANCE_REL`]: the transforms, factorizations and predictions are
///   invariant;
/// - the whole GP fits agree to [`INVARIANCE_REL`];
/// - the whole VHGP fits agree only to [`VHGP_FIT_REL`]: here 12 of the
///   103 VHGP cases exceed 1e-8, the worst by 1.0e-3 (the GP's worst is
///   2.5e-9). In the worst case (N = 25, D = 2) the two SLSQP runs take the
///   same winning start with the same screening evaluations, but the final
///   polish stops (`ftol_abs` = 1e-5) after 68 evaluations in one and 59 in
///   the other, on an optimum that is flat in log Λ (F̂ differs by 1e-4,
///   the hyperparameters by 0.08). Changing one model-space cost by one
///   ulp moves the fit as much (6.7e-4), and polishing to `ftol_abs` =
///   1e-12 still leaves 8e-7: a VHGP fit is reproducible only to its
///   optimizer's precision, not to 1e-8 under any rounding of its data.
#[test]
fn fits_are_invariant_to_shifting_and_scaling() {
    let strategy = (
        problem(),
        prop::collection::vec(log_uniform(0.01, 100.0), 3),
        prop::collection::vec(-100.0..100.0f64, 3),
        log_uniform(0.01, 100.0),
        -1000.0..1000.0f64,
        any::<bool>(),
    );
    let worst = Cell::new([0.0_f64; 4]);
    // VHGP cases, and those whose whole fits differ by more than 1e-8.
    let vhgp_cases = Cell::new((0, 0));
    check(
        INVARIANCE_CASES,
        strategy,
        |((n, d, seed, bounds, fit_seed), a, b, c, shift, vhgp_kind)| {
            let kind = if vhgp_kind {
                SurrogateKind::Vhgp
            } else {
                SurrogateKind::Gp
            };
            let (x, y) = dataset(seed, n, d);
            let (theta_x, cost) = original_units(&x, &y, &bounds);
            let map = |t: &[f64]| -> Vec<f64> {
                t.iter()
                    .zip(a.iter().zip(&b))
                    .map(|(v, (a, b))| a * v + b)
                    .collect()
            };
            let mapped_bounds: Vec<(f64, f64)> = bounds
                .iter()
                .zip(a.iter().zip(&b))
                .map(|((lo, hi), (a, b))| (a * lo + b, a * hi + b))
                .collect();
            let mapped_x: Vec<Vec<f64>> = theta_x.iter().map(|t| map(t)).collect();
            let mapped_cost: Vec<f64> = cost.iter().map(|v| c * v + shift).collect();
            let original = fit_or_fail(kind, &bounds, &theta_x, &cost, fit_seed)?;
            let mapped = fit_or_fail(kind, &mapped_bounds, &mapped_x, &mapped_cost, fit_seed)?;

            let (z0, y0) = model_space_data(&original);
            let (z1, y1) = model_space_data(&mapped);
            // The rounding the mapped data carry into model space: an ulp
            // of the largest mapped value, over the mapped range.
            let ulp = f64::EPSILON;
            let z_round = (0..d)
                .map(|i| {
                    let (lo, hi) = mapped_bounds[i];
                    ulp * lo.abs().max(hi.abs()) / (hi - lo)
                })
                .fold(0.0, f64::max);
            let y_scale = mapped_cost.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
            let y_round = ulp * y_scale / mapped.output_transform().std;
            let data_ratio = (max_abs_difference(&z0, &z1) / z_round)
                .max(max_abs_difference(&y0, &y1) / y_round);
            prop_assert!(
                data_ratio <= DATA_ROUNDING,
                "model-space data differ by {data_ratio} times their rounding scale"
            );

            let mut points = test_points(seed, d, 10, 10);
            points.extend(original.surrogate().training_inputs().iter().cloned());
            let same_state = with_fitted_state_of(&original, &mapped)?;
            let state_gap = worst_gap(&original, &same_state, map, c, shift, &points);
            prop_assert!(
                state_gap <= INVARIANCE_REL,
                "{kind:?}, same fitted state: predictions differ by {state_gap:e} of c·std"
            );

            let fit_gap = worst_gap(&original, &mapped, map, c, shift, &points);
            let tolerance = match kind {
                SurrogateKind::Gp => INVARIANCE_REL,
                SurrogateKind::Vhgp => VHGP_FIT_REL,
            };
            prop_assert!(
                fit_gap <= tolerance,
                "{kind:?} fits: predictions differ by {fit_gap:e} of c·std"
            );
            if vhgp_kind {
                let (all, above) = vhgp_cases.get();
                vhgp_cases.set((all + 1, above + usize::from(fit_gap > INVARIANCE_REL)));
            }
            let mut w = worst.get();
            w[0] = w[0].max(data_ratio);
            w[1] = w[1].max(state_gap);
            let slot = if vhgp_kind { 3 } else { 2 };
            w[slot] = w[slot].max(fit_gap);
            worst.set(w);
            Ok(0.0)
        },
    );
    let [data, state, gp_fit, vhgp_fit] = worst.get();
    let (all, above) = vhgp_cases.get();
    println!(
        "invariance over {INVARIANCE_CASES} cases: model-space data {data:.1} rounding scales, \
         same fitted state {state:.1e}, GP fits {gp_fit:.1e}, VHGP fits {vhgp_fit:.1e} \
         ({above} of {all} VHGP cases above {INVARIANCE_REL:e})"
    );
}

/// Random restarts of the CB maximizer in property 4.
const SELECT_RESTARTS: usize = 10;
/// Cases of property 4 (each fits both kinds and runs `optimizer::select`).
const CB_CASES: u32 = 64;

/// Property 4. For fitted models of both kinds and κ = 0, 1.5, −2:
/// (a) CB's score at every training policy (model space) equals eq. 19
///     written by hand from `Model::predict` (original units):
///     `−(mean − m_y)/s_y − κ std/s_y`;
/// (b) the policy `optimizer::select` returns has mean + κ·std no higher
///     than the best tried policy's, plus 1e-9 of max(|best|, cost std),
///     since the maximizer starts from the best evaluated policies.
///
/// It prints how far (b) improved on the best tried mean, in cost std.
#[test]
fn cb_at_zero_kappa_selects_the_best_predicted_mean() {
    let improvement = check(CB_CASES, problem(), |(n, d, seed, bounds, fit_seed)| {
        let (x, y) = dataset(seed, n, d);
        let (theta_x, cost) = original_units(&x, &y, &bounds);
        let mut largest = 0.0_f64;
        for kind in [SurrogateKind::Vhgp, SurrogateKind::Gp] {
            let model = fit_or_fail(kind, &bounds, &theta_x, &cost, fit_seed)?;
            let out = model.output_transform();
            let cost_std = out.std;
            let means: Vec<f64> = model.x().iter().map(|t| model.predict(t).mean).collect();
            let best = means.iter().copied().fold(f64::INFINITY, f64::min);
            let mut mean = best;
            for kappa in [0.0, 1.5, -2.0] {
                // (a) CB's score is eq. 19 in model space: by hand from the
                // original-units prediction, −(mean − m_y)/s_y − κ std/s_y
                // (at κ = 0 this alone would rank as the means do by
                // construction; κ ≠ 0 checks the std and the sign).
                let cb = Acquisition::new(model.surrogate(), &Criterion::Cb { kappa })
                    .map_err(|e| TestCaseError::fail(e.to_string()))?;
                let mut best_risk = f64::INFINITY;
                for (t, z) in model.x().iter().zip(model.surrogate().training_inputs()) {
                    let p = model.predict(t);
                    let hand = -(p.mean - out.mean) / out.std - kappa * p.std / out.std;
                    let got = cb
                        .score(z)
                        .map_err(|e| TestCaseError::fail(e.to_string()))?;
                    prop_assert!(
                        (got - hand).abs() <= 1e-9 * hand.abs().max(1.0),
                        "{kind:?} κ {kappa}: CB {got} vs hand {hand}"
                    );
                    best_risk = best_risk.min(p.mean + kappa * p.std);
                }
                // (b) the selection is no worse in mean + κ·std than the best
                // tried policy (the maximizer starts from them).
                let mut rng = ChaCha8Rng::seed_from_u64(fit_seed ^ 0xcb);
                let selected = optimizer::select(&model, &[kappa], SELECT_RESTARTS, &mut rng)
                    .map_err(|e| TestCaseError::fail(e.to_string()))?;
                let risk = selected[0].mean + kappa * selected[0].std;
                let slack = 1e-9 * best_risk.abs().max(cost_std);
                prop_assert!(
                    risk <= best_risk + slack,
                    "{kind:?}: optimizer::select at κ = {kappa} returns risk {risk}, above the best tried {best_risk}"
                );
                if kappa == 0.0 {
                    mean = selected[0].mean;
                }
            }
            largest = largest.max((best - mean) / cost_std);
        }
        Ok(largest)
    });
    println!(
        "CB at κ = 0: over {CB_CASES} data sets × 2 kinds the selection improved on the \
         best tried mean by up to {improvement:.3} cost std"
    );
}
