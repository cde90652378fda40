//! Expected improvement on the failure mixture: eq. 12's EI of the
//! mixture's predictive and the paper's ERI on it ([`MixtureImprovement`],
//! the search of a `failures = "mixture"` scenario's `ei` and `eri`
//! phases), and the risk EI of
//! [`crate::acquisition::Criterion::RiskEi`] on the mixture
//! ([`MixtureRiskImprovement`], its `risk_ei` phases, so `vbo-plus` on an
//! objective that falls searches the same model it selects on).

use rand::Rng;

use super::{check_kappa, mixture_moments, mixture_spread, std_derivative, Mixture};
use crate::acquisition::maximize::{best_starts, into_feasible, random_starts};
use crate::acquisition::penalty::{log_penalty, Exclusion};
use crate::acquisition::AcquisitionError;
use crate::acquisition::{log_expected_improvement, log_gaussian_improvement, HermiteRule};
use crate::optim::{self, Slsqp};

/// The failure mixture's expected improvement, prepared at one incumbent:
/// `EI = p EI_fail + (1 − p) EI_ok` over the bar `J_best + ξ σ_f s_y`,
/// with `J_best` the least mixture mean over the evaluated policies
/// (failed ones included) and the pending ones, `σ_f` the cost kernel's
/// signal std and `s_y` the output transform's std (so ξ means what it
/// means for eq. 12).
/// Maximized through `ln EI`, whose gradient in `z` is
/// `(w_f − w_ok) ∂p + p w_f ∂L_f + (1 − p) w_ok ∂L_ok`, with `L = ln EI`
/// of each part and `w = e^{L − ln EI}`.
///
/// The paper's ERI (section III.B) on the mixture ([`Self::eri`]) is the
/// same EI over a bar that moves with the policy's std, as ERI is EI with
/// `ξ = κ (s_best − s*) + ξ₀`: `bar(z) = J_best + κ s_best + ξ₀ σ_f s_y −
/// κ s(z)`, with `s = √V[J]` the mixture's std and `(J_best, s_best)` the
/// mean and std of the evaluated (or pending) policy that minimizes
/// `E[J] + κ s`; its gradient adds `∂ ln EI/∂bar · (−κ ∂s)`, with
/// `∂ ln EI/∂bar = p w_f ∂L_f/∂m + (1 − p) w_ok ∂L_ok/∂m`. At κ = 0 it is
/// the EI.
pub struct MixtureImprovement<'m> {
    mixture: Mixture<'m>,
    rule: HermiteRule,
    /// `J_best + ξ σ_f s_y`, or ERI's `J_best + κ s_best + ξ₀ σ_f s_y`.
    bar: f64,
    /// ERI's κ (0 for the EI).
    kappa: f64,
    exclusions: Vec<Exclusion>,
}

impl<'m> MixtureImprovement<'m> {
    /// Checks ξ, finds the incumbent and builds an `nodes`-point rule.
    pub fn new(mixture: &Mixture<'m>, xi: f64, nodes: usize) -> Result<Self, AcquisitionError> {
        let model = mixture.model;
        // The cost model's believer keeps its mean, so the fitted
        // mixture's mean is the believing one's too.
        let bar = bar(mixture, xi, "the failure mixture's EI", |theta| {
            model.predict_mixture(theta).map(|m| m.mean())
        })?;
        Ok(Self {
            mixture: *mixture,
            rule: HermiteRule::new(nodes)?,
            bar,
            kappa: 0.0,
            exclusions: Vec::new(),
        })
    }

    /// The ERI at `kappa` with exploration `xi0`: checks both, finds the
    /// incumbent and builds an `nodes`-point rule.
    pub fn eri(
        mixture: &Mixture<'m>,
        kappa: f64,
        xi0: f64,
        nodes: usize,
    ) -> Result<Self, AcquisitionError> {
        const CRITERION: &str = "the failure mixture's ERI";
        check_kappa(kappa, CRITERION)?;
        let bar = bar(mixture, xi0, CRITERION, |theta| {
            mixture_moments(mixture, &mixture.model.to_model_space(theta))
                .map(|(mean, var, _, _)| mean + kappa * var.max(0.0).sqrt())
        })?;
        Ok(Self {
            mixture: *mixture,
            rule: HermiteRule::new(nodes)?,
            bar,
            kappa,
            exclusions: Vec::new(),
        })
    }

    /// The same EI multiplied by the local penalties of `exclusions` (the
    /// pending policies' balls, [`crate::acquisition::penalty`]).
    pub fn excluding(mut self, exclusions: Vec<Exclusion>) -> Self {
        self.exclusions = exclusions;
        self
    }

    /// `J_best + ξ σ_f s_y`, the bar a trial improves on (for ERI the
    /// bar at a policy whose std is 0).
    pub fn bar(&self) -> f64 {
        self.bar
    }

    /// `ln EI` at `z` (model space), with the pending policies' log
    /// penalties, and its gradient in `g`; `NaN` where a part is not
    /// finite.
    pub fn ln_ei(&self, z: &[f64], g: &mut [f64]) -> f64 {
        let failures = self.mixture.failures;
        let (p, dp) = failures.classifier().probability_with_gradient(z);
        let (pred, grad) = self.mixture.cost.predict_with_gradient(z);
        let out = self.mixture.model.output_transform();
        let s2 = out.std * out.std;
        // ERI's bar moves with the mixture's std: `bar − κ s(z)`.
        let (bar, d_bar) = if self.kappa == 0.0 {
            (self.bar, Vec::new())
        } else {
            let Some((_, var, _, d_var)) = mixture_moments(&self.mixture, z) else {
                return f64::NAN;
            };
            let std = var.max(0.0).sqrt();
            let d_bar = d_var
                .iter()
                .map(|dv| -self.kappa * std_derivative(*dv, std))
                .collect();
            (self.bar - self.kappa * std, d_bar)
        };
        let ok = log_expected_improvement(
            bar - (out.mean + out.std * pred.latent_mean),
            s2 * pred.latent_var,
            pred.noise_log_mean + 2.0 * out.std.ln(),
            pred.noise_log_var,
            &self.rule,
        );
        let (fail, d_mean_fail, d_var_fail) = failures.cost().at_with_gradient(z);
        let std_fail = fail.var.max(0.0).sqrt();
        let lf = log_gaussian_improvement(bar - fail.mean, std_fail);
        let (a, b) = (p.ln() + lf.ln, (1.0 - p).ln() + ok.ln);
        let top = a.max(b);
        if !top.is_finite() {
            return f64::NAN;
        }
        let ln = top + ((a - top).exp() + (b - top).exp()).ln();
        let (wf, wok) = ((lf.ln - ln).exp(), (ok.ln - ln).exp());
        for d in 0..z.len() {
            let d_ok = -ok.d_margin * out.std * grad.latent_mean[d]
                + ok.d_latent_var * s2 * grad.latent_var[d]
                + ok.d_noise_log_mean * grad.noise_log_mean[d]
                + ok.d_noise_log_var * grad.noise_log_var[d];
            let d_std_fail = std_derivative(d_var_fail[d], std_fail);
            let d_fail = -lf.d_margin * d_mean_fail[d] + lf.d_std * d_std_fail;
            g[d] = (wf - wok) * dp[d] + p * wf * d_fail + (1.0 - p) * wok * d_ok;
        }
        if !d_bar.is_empty() {
            let per_bar = p * wf * lf.d_margin + (1.0 - p) * wok * ok.d_margin;
            for (g, db) in g.iter_mut().zip(&d_bar) {
                *g += per_bar * db;
            }
        }
        penalized(&self.exclusions, ln, z, g)
    }

    /// The policy maximizing the mixture's EI over `problem` (model space),
    /// from the [`BEST_STARTS`](crate::acquisition::BEST_STARTS) evaluated
    /// policies that score best and `restarts` uniformly random starts;
    /// with its EI.
    pub fn maximize<R: Rng + ?Sized>(
        &self,
        problem: &Slsqp,
        restarts: usize,
        rng: &mut R,
    ) -> Result<(Vec<f64>, f64), AcquisitionError> {
        maximize_ln(&self.mixture, problem, restarts, rng, |z, g| {
            self.ln_ei(z, g)
        })
    }
}

/// The risk EI ([`crate::acquisition::Criterion::RiskEi`]) on the failure
/// mixture: the improvement of the target `t = E[J] + κ √V_risk` over the
/// bar `t_best + ξ σ_f s_y` (`t_best` the least target over the evaluated
/// policies, failed ones included, and the pending ones), with the
/// target's latent spread
/// `√V_ign` as its std (the split of [`super`]'s module doc):
/// `EI = s ψ(m / s)`, `m = bar − t`, `s = √V_ign` (eq. 5). As on a VHGP,
/// the noise (here: a fall's chance and a recovery's scatter) is what κ
/// prices, and only what more trials would settle is integrated.
pub struct MixtureRiskImprovement<'m> {
    mixture: Mixture<'m>,
    kappa: f64,
    /// `t_best + ξ σ_f s_y`.
    bar: f64,
    exclusions: Vec<Exclusion>,
}

impl<'m> MixtureRiskImprovement<'m> {
    /// Checks κ and ξ and finds the incumbent.
    pub fn new(mixture: &Mixture<'m>, kappa: f64, xi: f64) -> Result<Self, AcquisitionError> {
        const CRITERION: &str = "the failure mixture's risk EI";
        check_kappa(kappa, CRITERION)?;
        let bar = bar(mixture, xi, CRITERION, |theta| {
            mixture_spread(mixture, &mixture.model.to_model_space(theta))
                .map(|s| s.mean + kappa * s.risk_var.max(0.0).sqrt())
        })?;
        Ok(Self {
            mixture: *mixture,
            kappa,
            bar,
            exclusions: Vec::new(),
        })
    }

    /// The same EI multiplied by the local penalties of `exclusions`.
    pub fn excluding(mut self, exclusions: Vec<Exclusion>) -> Self {
        self.exclusions = exclusions;
        self
    }

    /// `t_best + ξ σ_f s_y`, the bar a trial's target improves on.
    pub fn bar(&self) -> f64 {
        self.bar
    }

    /// `ln EI` at `z` (model space), with the pending policies' log
    /// penalties, and its gradient in `g`; `NaN` where the mixture is not
    /// finite.
    pub fn ln_ei(&self, z: &[f64], g: &mut [f64]) -> f64 {
        let Some(s) = mixture_spread(&self.mixture, z) else {
            return f64::NAN;
        };
        let risk = s.risk_var.max(0.0).sqrt();
        let ign = s.ignorance_var.max(0.0).sqrt();
        let ln = log_gaussian_improvement(self.bar - s.mean - self.kappa * risk, ign);
        for (d, g) in g.iter_mut().enumerate() {
            let d_margin = -s.d_mean[d] - self.kappa * std_derivative(s.d_risk_var[d], risk);
            *g = ln.d_margin * d_margin + ln.d_std * std_derivative(s.d_ignorance_var[d], ign);
        }
        penalized(&self.exclusions, ln.ln, z, g)
    }

    /// The policy maximizing the risk EI over `problem` (model space), from
    /// the [`BEST_STARTS`](crate::acquisition::BEST_STARTS) evaluated
    /// policies that score best and `restarts` uniformly random starts;
    /// with its EI.
    pub fn maximize<R: Rng + ?Sized>(
        &self,
        problem: &Slsqp,
        restarts: usize,
        rng: &mut R,
    ) -> Result<(Vec<f64>, f64), AcquisitionError> {
        maximize_ln(&self.mixture, problem, restarts, rng, |z, g| {
            self.ln_ei(z, g)
        })
    }
}

/// `ln EI` plus `exclusions`' log penalties at `z` (their gradient added to
/// `g`); `ln EI` itself outside a batch.
fn penalized(exclusions: &[Exclusion], ln_ei: f64, z: &[f64], g: &mut [f64]) -> f64 {
    if exclusions.is_empty() {
        ln_ei
    } else {
        ln_ei + log_penalty(exclusions, z, g)
    }
}

/// The bar of an improvement: the least finite `score` over the evaluated
/// policies (original units, failed ones included) and the pending ones, plus `ξ σ_f s_y`, with `σ_f`
/// the cost kernel's signal std and `s_y` the output transform's std (so ξ
/// means what it means for eq. 12).
fn bar(
    mixture: &Mixture,
    xi: f64,
    criterion: &'static str,
    score: impl Fn(&[f64]) -> Option<f64>,
) -> Result<f64, AcquisitionError> {
    if !xi.is_finite() {
        return Err(AcquisitionError::InvalidSetting {
            criterion,
            setting: "xi",
            value: xi,
        });
    }
    let model = mixture.model;
    let sigma_f = model.surrogate().cost_signal_std();
    if !(sigma_f.is_finite() && sigma_f > 0.0) {
        return Err(AcquisitionError::SignalStd(sigma_f));
    }
    let best = mixture
        .policies()
        .filter_map(|t| score(t))
        .filter(|v| v.is_finite())
        .reduce(f64::min)
        .ok_or(AcquisitionError::NoEvaluations { criterion })?;
    Ok(best + xi * sigma_f * model.output_transform().std)
}

/// Maximizes `ln` (a log EI, or a batch member's penalized CB, with its
/// gradient) over `problem` from the
/// best-scoring trials and `restarts` random starts; the maximizer, moved
/// inside the constraints, and `e^ln` there.
pub(super) fn maximize_ln<R: Rng + ?Sized>(
    mixture: &Mixture,
    problem: &Slsqp,
    restarts: usize,
    rng: &mut R,
    ln: impl Fn(&[f64], &mut [f64]) -> f64,
) -> Result<(Vec<f64>, f64), AcquisitionError> {
    let mut scratch = vec![0.0; problem.dim()];
    let trials = mixture.feasible_trials(problem);
    let mut starts = best_starts(&trials, |z| ln(z, &mut scratch));
    starts.extend(random_starts(problem, restarts, rng)?);
    let negated = |z: &[f64], g: &mut [f64]| {
        let value = ln(z, g);
        g.iter_mut().for_each(|g| *g = -*g);
        -value
    };
    let outcome = optim::multistart(problem, negated, &starts, 0, rng)?;
    let z = into_feasible(problem, outcome.best.x);
    let value = ln(&z, &mut scratch);
    Ok((z, value.exp()))
}
