//! The runtime risk adjustment on a model with a failure part (issue #17):
//! for each κ, the policy maximizing eq. 19's CB of the failure mixture,
//! `−(E[J] + κ √V[J])` with the mixture's moments
//! ([`crate::surrogate::mixture`]). A κ > 0 then pays for the chance of a
//! fall as for any other spread, and a κ < 0 is drawn to it.
//!
//! The moments' gradient in the model-space input `z`, with `p` the
//! classifier's probability, `g = μ_fail − μ_ok`:
//! `∂E = ∂p g + (1 − p) ∂μ_ok`,
//! `∂V = ∂p (v_fail − v_ok + (1 − 2p) g²) + (1 − p) ∂v_ok − 2 p (1 − p) g ∂μ_ok`,
//! where `μ_ok = m_y + s_y a*` and `v_ok = s_y² (c*² + e^{μ* + σ*²/2})`
//! (the output transform `m_y`, `s_y`).

use rand::Rng;

use super::maximize::{into_feasible, random_starts, BEST_STARTS};
use super::{AcquisitionError, MAX_KAPPA};
use crate::optim::{self, Slsqp};
use crate::surrogate::mixture::MixturePrediction;
use crate::surrogate::model::{Failures, Model};

/// One selection of [`select_mixture_cb`].
#[derive(Debug, Clone, PartialEq)]
pub struct MixtureSelection {
    pub kappa: f64,
    /// The maximizing policy, in model space.
    pub z: Vec<f64>,
    /// The mixture's predictive there (original units).
    pub prediction: MixturePrediction,
    /// `CB = −E[J] − κ √V[J]` there.
    pub score: f64,
    /// How many starts failed.
    pub failed: usize,
}

/// The mixture's mean and variance at `z` (model space) and their
/// gradients, or `None` where a part is not finite.
pub fn mixture_moments(
    model: &Model,
    failures: &Failures,
    z: &[f64],
) -> Option<(f64, f64, Vec<f64>, Vec<f64>)> {
    let (p, dp) = failures.classifier().probability_with_gradient(z);
    let (pred, grad) = model.surrogate().predict_with_gradient(z);
    let out = model.output_transform();
    let s2 = out.std * out.std;
    let e = pred.noise_variance();
    let mu_ok = out.mean + out.std * pred.latent_mean;
    let v_ok = s2 * (pred.latent_var + e);
    let fail = failures.cost();
    let gap = fail.mean - mu_ok;
    let mean = p * fail.mean + (1.0 - p) * mu_ok;
    let var = p * fail.var + (1.0 - p) * v_ok + p * (1.0 - p) * gap * gap;
    let mut d_mean = vec![0.0; z.len()];
    let mut d_var = vec![0.0; z.len()];
    for d in 0..z.len() {
        let d_mu_ok = out.std * grad.latent_mean[d];
        let d_v_ok =
            s2 * (grad.latent_var[d] + e * (grad.noise_log_mean[d] + 0.5 * grad.noise_log_var[d]));
        d_mean[d] = dp[d] * gap + (1.0 - p) * d_mu_ok;
        d_var[d] = dp[d] * (fail.var - v_ok + (1.0 - 2.0 * p) * gap * gap) + (1.0 - p) * d_v_ok
            - 2.0 * p * (1.0 - p) * gap * d_mu_ok;
    }
    let finite =
        mean.is_finite() && var.is_finite() && d_mean.iter().chain(&d_var).all(|v| v.is_finite());
    finite.then_some((mean, var, d_mean, d_var))
}

/// `−(E[J] + κ √V[J])` at `z` and its gradient in `z` (`NaN` where the
/// mixture is not finite, which makes SLSQP drop the start).
fn cb(model: &Model, failures: &Failures, kappa: f64, z: &[f64], g: &mut [f64]) -> f64 {
    let Some((mean, var, d_mean, d_var)) = mixture_moments(model, failures, z) else {
        return f64::NAN;
    };
    let std = var.max(0.0).sqrt();
    for ((g, dm), dv) in g.iter_mut().zip(&d_mean).zip(&d_var) {
        let d_std = if std > 0.0 { dv / (2.0 * std) } else { 0.0 };
        *g = -(dm + kappa * d_std);
    }
    -(mean + kappa * std)
}

/// For each κ, the policy maximizing the mixture's CB over `problem`
/// (model space), from `restarts` uniformly random starts (the same for
/// every κ) plus the [`BEST_STARTS`] trials, failed ones included, that
/// score best.
pub fn select_mixture_cb<R: Rng + ?Sized>(
    model: &Model,
    failures: &Failures,
    problem: &Slsqp,
    kappas: &[f64],
    restarts: usize,
    rng: &mut R,
) -> Result<Vec<MixtureSelection>, AcquisitionError> {
    if problem.dim() != model.parameters().len() {
        return Err(AcquisitionError::Dimension {
            what: "the optimization problem",
            expected: model.parameters().len(),
            got: problem.dim(),
        });
    }
    if let Some(&kappa) = kappas
        .iter()
        .find(|k| !k.is_finite() || k.abs() > MAX_KAPPA)
    {
        return Err(AcquisitionError::KappaRange {
            criterion: "the failure mixture's CB",
            kappa,
        });
    }
    let random = random_starts(problem, restarts, rng)?;
    let trials: Vec<Vec<f64>> = model
        .x()
        .iter()
        .chain(failures.x())
        .map(|t| model.to_model_space(t))
        .filter(|z| problem.violation(z) <= 0.0)
        .collect();
    let mut scratch = vec![0.0; problem.dim()];
    kappas
        .iter()
        .map(|&kappa| {
            let mut ranked: Vec<(f64, &Vec<f64>)> = trials
                .iter()
                .map(|z| (cb(model, failures, kappa, z, &mut scratch), z))
                .filter(|(v, _)| v.is_finite())
                .collect();
            ranked.sort_by(|a, b| b.0.total_cmp(&a.0));
            let mut starts: Vec<Vec<f64>> = ranked
                .into_iter()
                .take(BEST_STARTS)
                .map(|(_, z)| z.clone())
                .collect();
            starts.extend_from_slice(&random);
            let negated = |z: &[f64], g: &mut [f64]| {
                let value = cb(model, failures, kappa, z, g);
                g.iter_mut().for_each(|g| *g = -*g);
                -value
            };
            let outcome = optim::multistart(problem, negated, &starts, 0, rng)?;
            let z = into_feasible(problem, outcome.best.x);
            let theta = model.from_model_space(&z);
            let prediction = model
                .predict_mixture(&theta)
                .filter(|p| p.mean().is_finite() && p.std().is_finite())
                .ok_or_else(|| AcquisitionError::NonFinitePrediction {
                    quantity: "failure mixture",
                    at: z.clone(),
                })?;
            Ok(MixtureSelection {
                kappa,
                score: -(prediction.mean() + kappa * prediction.std()),
                prediction,
                z,
                failed: outcome.failed,
            })
        })
        .collect()
}
