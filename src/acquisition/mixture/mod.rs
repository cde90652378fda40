//! Acquisition on a model with a failure part (issue #17): the failure
//! mixture's expected improvement and ERI ([`MixtureImprovement`]), its
//! risk EI ([`MixtureRiskImprovement`]), and the runtime risk adjustment,
//! for each κ the policy maximizing eq. 19's CB of the mixture,
//! `−(E[J] + κ √V[J])` with its moments ([`crate::surrogate::mixture`]). A
//! κ > 0 then pays for the chance of a fall as for any other spread, and a
//! κ < 0 is drawn to it. Each reads the mixture through [`Mixture`], whose
//! cost model believes the pending trials of a batch.
//!
//! Risk and ignorance in the mixture (issue #20's rule, for falls): with
//! `q = E[π²]` of the fall probability `π = σ(f)` over the classifier's
//! latent posterior, `φᵀCφ` the failure cost's parameter variance
//! ([`crate::surrogate::failure_cost`]), `s²` its residual variance,
//! `n²` a recovery's noise variance and `c²` the cost model's latent
//! variance (each in cost units), the law of total variance over the
//! latents (`f`, the cost latent, the regression's weights) splits
//! `V[J]` into
//!
//! `V_ign = (q − p²) G + p² φᵀCφ + (1 − p)² c²`, what more trials would
//! settle, and `V_risk = p s² + (1 − p) n² + (p − q) G`, the rest, with
//! `G = (μ_fail − μ_ok)² + φᵀCφ + c²` and `p − q = E[π(1 − π)]`.
//!
//! Where no trial has been, `π` spreads over (0, 1): eq. 19's `p (1 − p)`
//! term is large and rewards a κ < 0, but it is `q − p²`, ignorance.
//! [`SelectionRule::Risk`] on a mixture maximizes
//! `−(E[J] + κ √V_risk) − λ √V_ign`, as it does on a VHGP.
//!
//! The moments' gradient in the model-space input `z`, with `p` the
//! classifier's probability, `g = μ_fail − μ_ok`:
//! `∂E = ∂p g + p ∂μ_fail + (1 − p) ∂μ_ok`,
//! `∂V = ∂p (v_fail − v_ok + (1 − 2p) g²) + p ∂v_fail + (1 − p) ∂v_ok
//! + 2 p (1 − p) g (∂μ_fail − ∂μ_ok)`,
//! where `μ_ok = m_y + s_y a*` and `v_ok = s_y² (c*² + e^{μ* + σ*²/2})`
//! (the output transform `m_y`, `s_y`), and `μ_fail`, `v_fail` are the
//! failure cost's regression ([`crate::surrogate::failure_cost`]).

mod improvement;

pub use improvement::{MixtureImprovement, MixtureRiskImprovement};

use rand::Rng;

use super::maximize::{best_starts, into_feasible, random_starts};
use super::penalty::{penalized_bound, Exclusion};
use super::{check_ignorance, AcquisitionError, SelectionRule, MAX_KAPPA};
use crate::optim::{self, Slsqp};
use crate::surrogate::mixture::MixturePrediction;
use crate::surrogate::model::{Failures, Model};
use crate::surrogate::Surrogate;

/// The failure mixture as the acquisition reads it: the fitted model (its
/// trials, output transform and failure part) and the cost model that the
/// mixture's recovery part comes from.
///
/// That cost model is the model's own VHGP or, beside trials still
/// pending (a batch, issue #19), its kriging believer
/// ([`crate::surrogate::believer`]). A pending policy's recovery cost is
/// believed at the cost model's mean, so the mixture's mean stays as it was
/// and the cost model's latent variance shrinks near the policy as a trial
/// there would shrink it. The classifier and the failure cost stay as
/// fitted: whether a pending trial falls is what it has not told yet, and
/// a believed fall probability is not a label a classifier can learn from.
/// So every criterion also takes the pending policies' local penalties
/// (`excluding`, and [`maximize_cb_excluding`] for CB;
/// [`crate::acquisition::penalty`]), which keep a batch's members apart
/// where the fall probability alone would pile them up.
#[derive(Clone, Copy)]
pub struct Mixture<'m> {
    model: &'m Model,
    failures: &'m Failures,
    cost: &'m dyn Surrogate,
    /// The pending policies `cost` believes (original units).
    pending: &'m [Vec<f64>],
}

impl<'m> Mixture<'m> {
    /// The fitted model's mixture.
    pub fn fitted(model: &'m Model, failures: &'m Failures) -> Self {
        Self {
            model,
            failures,
            cost: model.surrogate(),
            pending: &[],
        }
    }

    /// The mixture whose cost model is `believer`, the believer of
    /// `model`'s cost model with the policies `pending` (original units,
    /// [`Model::believer`]).
    pub fn believing(
        model: &'m Model,
        failures: &'m Failures,
        believer: &'m dyn Surrogate,
        pending: &'m [Vec<f64>],
    ) -> Self {
        Self {
            model,
            failures,
            cost: believer,
            pending,
        }
    }

    /// Every policy whose outcome the mixture knows or believes, in
    /// original units: the trials, failed ones included, then the pending
    /// ones.
    fn policies(&self) -> impl Iterator<Item = &'m Vec<f64>> {
        let (model, failures) = (self.model, self.failures);
        model.x().iter().chain(failures.x()).chain(self.pending)
    }

    /// Every trial, failed ones included, in model space, that `problem`'s
    /// constraints admit.
    fn feasible_trials(&self, problem: &Slsqp) -> Vec<Vec<f64>> {
        self.model
            .x()
            .iter()
            .chain(self.failures.x())
            .map(|t| self.model.to_model_space(t))
            .filter(|z| problem.violation(z) <= 0.0)
            .collect()
    }
}

/// One selection of [`select_mixture`].
#[derive(Debug, Clone, PartialEq)]
pub struct MixtureSelection {
    pub kappa: f64,
    /// The maximizing policy, in model space.
    pub z: Vec<f64>,
    /// The mixture's predictive there (original units).
    pub prediction: MixturePrediction,
    /// What the rule scores there: `CB = −E[J] − κ √V[J]`, or the risk
    /// bound.
    pub score: f64,
    /// How many starts failed.
    pub failed: usize,
}

/// The mixture's mean and variance at `z` (model space) and their
/// gradients, or `None` where a part is not finite.
pub fn mixture_moments(mixture: &Mixture, z: &[f64]) -> Option<(f64, f64, Vec<f64>, Vec<f64>)> {
    let failures = mixture.failures;
    let (p, dp) = failures.classifier().probability_with_gradient(z);
    let (pred, grad) = mixture.cost.predict_with_gradient(z);
    let out = mixture.model.output_transform();
    let s2 = out.std * out.std;
    let e = pred.noise_variance();
    let mu_ok = out.mean + out.std * pred.latent_mean;
    let v_ok = s2 * (pred.latent_var + e);
    let (fail, d_mean_fail, d_var_fail) = failures.cost().at_with_gradient(z);
    let gap = fail.mean - mu_ok;
    let mean = p * fail.mean + (1.0 - p) * mu_ok;
    let var = p * fail.var + (1.0 - p) * v_ok + p * (1.0 - p) * gap * gap;
    let mut d_mean = vec![0.0; z.len()];
    let mut d_var = vec![0.0; z.len()];
    for d in 0..z.len() {
        let d_mu_ok = out.std * grad.latent_mean[d];
        let d_v_ok =
            s2 * (grad.latent_var[d] + e * (grad.noise_log_mean[d] + 0.5 * grad.noise_log_var[d]));
        d_mean[d] = dp[d] * gap + p * d_mean_fail[d] + (1.0 - p) * d_mu_ok;
        d_var[d] = dp[d] * (fail.var - v_ok + (1.0 - 2.0 * p) * gap * gap)
            + p * d_var_fail[d]
            + (1.0 - p) * d_v_ok
            + 2.0 * p * (1.0 - p) * gap * (d_mean_fail[d] - d_mu_ok);
    }
    let finite =
        mean.is_finite() && var.is_finite() && d_mean.iter().chain(&d_var).all(|v| v.is_finite());
    finite.then_some((mean, var, d_mean, d_var))
}

/// κ finite and within ±[`MAX_KAPPA`], for `criterion`.
fn check_kappa(kappa: f64, criterion: &'static str) -> Result<(), AcquisitionError> {
    if kappa.is_finite() && kappa.abs() <= MAX_KAPPA {
        Ok(())
    } else {
        Err(AcquisitionError::KappaRange { criterion, kappa })
    }
}

/// `∂√v = ∂v / (2 √v)` from `∂v` and `√v`, 0 where `√v` is 0 (a spread
/// that vanishes has no slope SLSQP can follow).
fn std_derivative(d_var: f64, std: f64) -> f64 {
    if std > 0.0 {
        d_var / (2.0 * std)
    } else {
        0.0
    }
}

/// `−(E[J] + κ √V[J])` at `z` and its gradient in `z` (`NaN` where the
/// mixture is not finite, which makes SLSQP drop the start).
fn cb(mixture: &Mixture, kappa: f64, z: &[f64], g: &mut [f64]) -> f64 {
    let Some((mean, var, d_mean, d_var)) = mixture_moments(mixture, z) else {
        return f64::NAN;
    };
    let std = var.max(0.0).sqrt();
    for ((g, dm), dv) in g.iter_mut().zip(&d_mean).zip(&d_var) {
        *g = -(dm + kappa * std_derivative(*dv, std));
    }
    -(mean + kappa * std)
}

/// The mixture's mean and its variance split into risk and ignorance (see
/// the module doc), each with its gradient in `z`.
#[derive(Debug, Clone, PartialEq)]
pub struct MixtureSpread {
    pub mean: f64,
    /// `V_risk`.
    pub risk_var: f64,
    /// `V_ign`.
    pub ignorance_var: f64,
    pub d_mean: Vec<f64>,
    pub d_risk_var: Vec<f64>,
    pub d_ignorance_var: Vec<f64>,
}

/// [`MixtureSpread`] at `z` (model space), or `None` where a part is not
/// finite.
pub fn mixture_spread(mixture: &Mixture, z: &[f64]) -> Option<MixtureSpread> {
    let failures = mixture.failures;
    let ([p, q], [dp, dq]) = failures.classifier().probability_moments_with_gradient(z)?;
    let (pred, grad) = mixture.cost.predict_with_gradient(z);
    let out = mixture.model.output_transform();
    let s2y = out.std * out.std;
    let e = pred.noise_variance();
    let mu_ok = out.mean + out.std * pred.latent_mean;
    let c2 = s2y * pred.latent_var;
    let noise = s2y * e;
    let cost = failures.cost();
    let (fail, d_mean_fail, d_var_fail) = cost.at_with_gradient(z);
    let s2 = cost.residual_var();
    let vw = (fail.var - s2).max(0.0);
    let gap = fail.mean - mu_ok;
    let big_g = gap * gap + vw + c2;
    let mut spread = MixtureSpread {
        mean: p * fail.mean + (1.0 - p) * mu_ok,
        risk_var: p * s2 + (1.0 - p) * noise + (p - q) * big_g,
        ignorance_var: (q - p * p) * big_g + p * p * vw + (1.0 - p) * (1.0 - p) * c2,
        d_mean: vec![0.0; z.len()],
        d_risk_var: vec![0.0; z.len()],
        d_ignorance_var: vec![0.0; z.len()],
    };
    for d in 0..z.len() {
        let d_mu_ok = out.std * grad.latent_mean[d];
        let d_c2 = s2y * grad.latent_var[d];
        let d_noise = s2y * e * (grad.noise_log_mean[d] + 0.5 * grad.noise_log_var[d]);
        let d_vw = d_var_fail[d];
        let d_g = 2.0 * gap * (d_mean_fail[d] - d_mu_ok) + d_vw + d_c2;
        spread.d_mean[d] = dp[d] * gap + p * d_mean_fail[d] + (1.0 - p) * d_mu_ok;
        spread.d_risk_var[d] =
            dp[d] * (s2 - noise) + (1.0 - p) * d_noise + (dp[d] - dq[d]) * big_g + (p - q) * d_g;
        spread.d_ignorance_var[d] = (dq[d] - 2.0 * p * dp[d]) * big_g
            + (q - p * p) * d_g
            + 2.0 * p * dp[d] * vw
            + p * p * d_vw
            - 2.0 * (1.0 - p) * dp[d] * c2
            + (1.0 - p) * (1.0 - p) * d_c2;
    }
    let finite = [spread.mean, spread.risk_var, spread.ignorance_var]
        .iter()
        .chain(&spread.d_mean)
        .chain(&spread.d_risk_var)
        .chain(&spread.d_ignorance_var)
        .all(|v| v.is_finite());
    finite.then_some(spread)
}

/// `−(E[J] + κ √V_risk) − λ √V_ign` at `z` and its gradient in `z` (`NaN`
/// where the mixture is not finite).
fn risk_bound(mixture: &Mixture, kappa: f64, ignorance: f64, z: &[f64], g: &mut [f64]) -> f64 {
    let Some(s) = mixture_spread(mixture, z) else {
        return f64::NAN;
    };
    let risk = s.risk_var.max(0.0).sqrt();
    let ign = s.ignorance_var.max(0.0).sqrt();
    for (d, g) in g.iter_mut().enumerate() {
        *g = -(s.d_mean[d]
            + kappa * std_derivative(s.d_risk_var[d], risk)
            + ignorance * std_derivative(s.d_ignorance_var[d], ign));
    }
    -(s.mean + kappa * risk + ignorance * ign)
}

/// What `rule` scores at `z` on the mixture, with its gradient.
fn score(mixture: &Mixture, rule: SelectionRule, kappa: f64, z: &[f64], g: &mut [f64]) -> f64 {
    match rule {
        SelectionRule::Cb => cb(mixture, kappa, z, g),
        SelectionRule::Risk { ignorance } => risk_bound(mixture, kappa, ignorance, z, g),
    }
}

/// For each κ, the policy maximizing `rule` on the mixture (eq. 19's CB,
/// or the risk bound above) over `problem` (model space), from `restarts`
/// uniformly random starts (the same for every κ) plus the
/// [`BEST_STARTS`](super::BEST_STARTS) trials, failed ones included, that
/// score best.
pub fn select_mixture<R: Rng + ?Sized>(
    mixture: &Mixture,
    problem: &Slsqp,
    rule: SelectionRule,
    kappas: &[f64],
    restarts: usize,
    rng: &mut R,
) -> Result<Vec<MixtureSelection>, AcquisitionError> {
    let model = mixture.model;
    if problem.dim() != model.parameters().len() {
        return Err(AcquisitionError::Dimension {
            what: "the optimization problem",
            expected: model.parameters().len(),
            got: problem.dim(),
        });
    }
    for &kappa in kappas {
        check_kappa(kappa, "the failure mixture's CB")?;
    }
    if let SelectionRule::Risk { ignorance } = rule {
        check_ignorance(ignorance)?;
    }
    let random = random_starts(problem, restarts, rng)?;
    let trials = mixture.feasible_trials(problem);
    let mut scratch = vec![0.0; problem.dim()];
    kappas
        .iter()
        .map(|&kappa| {
            let mut starts = best_starts(&trials, |z| score(mixture, rule, kappa, z, &mut scratch));
            starts.extend_from_slice(&random);
            let negated = |z: &[f64], g: &mut [f64]| {
                let value = score(mixture, rule, kappa, z, g);
                g.iter_mut().for_each(|g| *g = -*g);
                -value
            };
            let outcome = optim::multistart(problem, negated, &starts, 0, rng)?;
            let z = into_feasible(problem, outcome.best.x);
            let theta = model.from_model_space(&z);
            let prediction = model
                .predict_mixture(&theta)
                .filter(MixturePrediction::is_finite)
                .ok_or_else(|| AcquisitionError::NonFinitePrediction {
                    quantity: "failure mixture",
                    at: z.clone(),
                })?;
            Ok(MixtureSelection {
                kappa,
                score: match rule {
                    SelectionRule::Cb => -(prediction.mean() + kappa * prediction.std()),
                    SelectionRule::Risk { .. } => {
                        score(mixture, rule, kappa, &z, &mut vec![0.0; z.len()])
                    }
                },
                prediction,
                z,
                failed: outcome.failed,
            })
        })
        .collect()
}

/// A member of a `cb` batch on the mixture beside pending policies: the
/// maximizer of `ln softplus((CB + m_y) / s_y) + Σ_j ln φ_j` over `problem`
/// (model space), the mixture's CB being in cost units and `m_y`, `s_y`
/// the training costs' mean and std, so that the softplus sees the CB of
/// standardized costs as on a VHGP ([`crate::acquisition::penalty`]), from
/// the best-scoring trials and `restarts` random starts.
pub fn maximize_cb_excluding<R: Rng + ?Sized>(
    mixture: &Mixture,
    kappa: f64,
    exclusions: &[Exclusion],
    problem: &Slsqp,
    restarts: usize,
    rng: &mut R,
) -> Result<Vec<f64>, AcquisitionError> {
    check_kappa(kappa, "the failure mixture's CB")?;
    let out = mixture.model.output_transform();
    let (z, _) = improvement::maximize_ln(mixture, problem, restarts, rng, |z, g| {
        let v = cb(mixture, kappa, z, g) + out.mean;
        penalized_bound(exclusions, v, out.std, z, g)
    })?;
    Ok(z)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::surrogate::fit::FitSettings;
    use crate::surrogate::model::SurrogateKind;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// The VHGP mixture of one parameter θ ∈ [0, 1] fitted to the trials.
    fn fit_on_unit_interval(
        x: &[Vec<f64>],
        y: &[f64],
        failed: &[bool],
        rng: &mut ChaCha8Rng,
    ) -> Model {
        Model::fit_with_failures(
            None,
            SurrogateKind::Vhgp,
            vec!["theta".to_owned()],
            &[(0.0, 1.0)],
            Vec::new(),
            x,
            y,
            failed,
            &FitSettings::default(),
            rng,
        )
        .expect("the mixture fits")
    }

    /// A failure cost so large that the mixture's variance overflows,
    /// `p (1 − p) (μ_fail − μ_ok)² = ∞`, far from every trial, where the
    /// mean stays finite and every gradient is exactly 0 (no kernel reaches
    /// there): the moments are refused, not handed to SLSQP with an
    /// infinite variance.
    #[test]
    fn moments_whose_variance_overflows_are_refused() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let x: Vec<Vec<f64>> = (0..16).map(|i| vec![f64::from(i) / 15.0]).collect();
        let failed: Vec<bool> = (0..16).map(|i| i % 4 == 3).collect();
        let y: Vec<f64> = x
            .iter()
            .zip(&failed)
            .map(|(t, &fell)| if fell { 1e157 } else { (t[0] - 0.4).powi(2) })
            .collect();
        let model = fit_on_unit_interval(&x, &y, &failed, &mut rng);
        let failures = model.failures().expect("a failure part");
        let far = [1e4];
        let prediction = model
            .predict_mixture(&model.from_model_space(&far))
            .expect("a failure part");
        assert!(prediction.mean().is_finite(), "{prediction:?}");
        assert_eq!(prediction.variance(), f64::INFINITY, "{prediction:?}");
        let (_, dp) = failures.classifier().probability_with_gradient(&far);
        assert_eq!(dp, [0.0]);
        assert_eq!(
            mixture_moments(&Mixture::fitted(&model, failures), &far),
            None
        );
    }

    /// The CB's gradient, which SLSQP follows, against central differences
    /// of its value, for κ of both signs, where the mixture's std (and the
    /// falls' cost, `3 + 1.5θ`) has a gradient of its own (the moments' gradients are checked in
    /// tests/mixture.rs; this checks how `cb` combines them).
    #[test]
    fn the_cb_gradient_matches_central_differences() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut x = Vec::new();
        let mut y = Vec::new();
        let mut failed = Vec::new();
        for i in 0..30 {
            let t = (f64::from(i) + rng.gen::<f64>()) / 30.0;
            let fell = rng.gen::<f64>() < 1.0 / (1.0 + (-12.0 * (t - 0.55)).exp());
            x.push(vec![t]);
            y.push(if fell { 3.0 + 1.5 * t } else { 1.2 - t } + 0.1 * (rng.gen::<f64>() - 0.5));
            failed.push(fell);
        }
        let model = fit_on_unit_interval(&x, &y, &failed, &mut rng);
        let mixture = Mixture::fitted(&model, model.failures().expect("a failure part"));
        let mut g = [0.0];
        let mut scratch = [0.0];
        let h = 1e-6;
        for kappa in [2.0, 0.5, -1.5] {
            for z in [0.1, 0.4, 0.55, 0.7, 0.9] {
                let value = cb(&mixture, kappa, &[z], &mut g);
                assert!(value.is_finite());
                let fd = (cb(&mixture, kappa, &[z + h], &mut scratch)
                    - cb(&mixture, kappa, &[z - h], &mut scratch))
                    / (2.0 * h);
                assert!(
                    (g[0] - fd).abs() <= 1e-5 * fd.abs().max(1.0),
                    "κ {kappa}, z {z}: {} vs {fd}",
                    g[0]
                );
            }
        }
    }
}
