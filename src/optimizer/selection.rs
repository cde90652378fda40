//! The runtime risk adjustment on a fitted model (section III.B): for each
//! κ the policy maximizing eq. 19's CB, or the risk bound that keeps noise
//! and ignorance apart, in original units; on a model with a failure part,
//! either rule on its failure mixture. No new trials.

use rand::Rng;

use super::{model_space, BoError};
use crate::acquisition::mixture::Mixture;
use crate::acquisition::{self, SelectionRule, Spread};
use crate::surrogate::model::{Failures, Model};

/// A risk-sensitive selection in original units (eq. 19, or the risk bound
/// of [`SelectionRule::Risk`], at one κ).
#[derive(Debug, Clone, PartialEq)]
pub struct RiskSelection {
    pub kappa: f64,
    pub theta: Vec<f64>,
    /// E\[Ĵ*\] at θ.
    pub mean: f64,
    /// s* = √V\[Ĵ*\] at θ.
    pub std: f64,
    /// The cost's own noise std √exp(μ* + σ*²/2) at θ (risk).
    pub noise_std: f64,
    /// The latent std c* at θ (the model's ignorance of the mean); with
    /// `noise_std`, `std² = noise_std² + latent_std²`.
    pub latent_std: f64,
    /// The probability that a trial here fails, for a model with a failure
    /// part (whose mean and stds are then the failure mixture's).
    pub fail_probability: Option<f64>,
}

/// For each κ, the CB-maximizing policy of a fitted model (what `vbo
/// select` runs), in original units.
pub fn select<R: Rng + ?Sized>(
    model: &Model,
    kappas: &[f64],
    restarts: usize,
    rng: &mut R,
) -> Result<Vec<RiskSelection>, BoError> {
    select_by(model, SelectionRule::Cb, kappas, restarts, rng)
}

/// For each κ, the policy of a fitted model maximizing `rule` (`vbo select
/// --ignorance` runs the risk bound), in original units.
pub fn select_by<R: Rng + ?Sized>(
    model: &Model,
    rule: SelectionRule,
    kappas: &[f64],
    restarts: usize,
    rng: &mut R,
) -> Result<Vec<RiskSelection>, BoError> {
    if let Some(failures) = model.failures() {
        return select_mixture(model, failures, rule, kappas, restarts, rng);
    }
    let chosen = acquisition::select_by(
        model.surrogate(),
        &model_space(model)?,
        rule,
        kappas,
        restarts,
        rng,
    )?;
    Ok(chosen
        .into_iter()
        .map(|s| {
            let theta = in_box(model, &s.z);
            let p = model.predict(&theta);
            // The two stds in original units: V[Ĵ*] scales by std_y², so
            // each std by std_y (model.json's output transform).
            let (noise_std, latent_std) = Spread::of(&crate::surrogate::Prediction {
                latent_mean: p.latent_mean,
                latent_var: p.latent_var,
                noise_log_mean: p.noise_log_mean,
                noise_log_var: p.noise_log_var,
            });
            RiskSelection {
                kappa: s.kappa,
                theta,
                mean: p.mean,
                std: p.std,
                noise_std,
                latent_std,
                fail_probability: None,
            }
        })
        .collect())
}

/// The policy in original units, clipped to the box against round-off.
fn in_box(model: &Model, z: &[f64]) -> Vec<f64> {
    model
        .from_model_space(z)
        .into_iter()
        .zip(model.bounds())
        .map(|(t, (lo, hi))| t.clamp(*lo, *hi))
        .collect()
}

/// [`select_by`] on a model with a failure part: `rule` on the failure
/// mixture ([`acquisition::mixture`]). Its variance splits into ignorance
/// (the spread of the fall probability itself, of the failure cost's
/// weights and of the cost model's mean), reported as `latent_std`, and
/// risk (the chance of a fall once that is settled, the spread of a fall's
/// cost about its regression and a recovery's noise), reported as
/// `noise_std` ([`acquisition::mixture::MixtureSpread`]).
fn select_mixture<R: Rng + ?Sized>(
    model: &Model,
    failures: &Failures,
    rule: SelectionRule,
    kappas: &[f64],
    restarts: usize,
    rng: &mut R,
) -> Result<Vec<RiskSelection>, BoError> {
    let mixture = Mixture::fitted(model, failures);
    let chosen = acquisition::mixture::select_mixture(
        &mixture,
        &model_space(model)?,
        rule,
        kappas,
        restarts,
        rng,
    )?;
    Ok(chosen
        .into_iter()
        .map(|s| {
            let theta = in_box(model, &s.z);
            let m = model.predict_mixture(&theta).unwrap_or(s.prediction);
            let spread =
                acquisition::mixture::mixture_spread(&mixture, &model.to_model_space(&theta));
            let (noise_var, latent_var) =
                spread.map_or((f64::NAN, f64::NAN), |s| (s.risk_var, s.ignorance_var));
            RiskSelection {
                kappa: s.kappa,
                theta,
                mean: m.mean(),
                std: m.std(),
                noise_std: noise_var.max(0.0).sqrt(),
                latent_std: latent_var.max(0.0).sqrt(),
                fail_probability: Some(m.fail_probability),
            }
        })
        .collect())
}
