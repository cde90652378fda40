//! Falls modelled as falls (issue #17): the predictive cost of a policy
//! whose trial fails with probability `p`.
//!
//! A trial at θ fails with probability `p(θ)` (a [`Classifier`]). A failed
//! trial costs `J_fail ~ N(μ_fail(θ), v_fail(θ))`, a regression of the
//! failed trials' costs on the policy ([`FailureCostModel`]: for the uBot
//! the h of eq. 21 plus the energy spent falling, which follows the arm
//! motion; for a hand-run failure its penalty, with `v_fail = 0`). A
//! trial that does not fail costs what the cost model of the trials that
//! did not fail predicts, `N(μ_ok, v_ok)` with `v_ok = c*² + E[r*]`
//! (eq. 8-10). The predictive is the mixture of
//! the two, whose moments follow from the laws of total expectation and
//! variance:
//!
//! `E[J] = p μ_fail + (1 − p) μ_ok`,
//! `V[J] = p v_fail + (1 − p) v_ok + p (1 − p) (μ_fail − μ_ok)²`,
//!
//! and whose expected improvement over a best cost `J_best` is
//! `p EI_fail + (1 − p) EI_ok` (EI is linear in the distribution), with
//! `EI_ok` eq. 12's Gauss-Hermite mixture and `EI_fail` eq. 5's closed
//! form. A Gaussian noise cannot say "this policy falls one time in three
//! and costs little otherwise"; this mixture does, so κ trades the fall
//! risk against the effort.
//!
//! Everything here is in the user's cost units.
//!
//! [`Classifier`]: super::classifier::Classifier
//! [`FailureCostModel`]: super::failure_cost::FailureCostModel

use super::model::OriginalPrediction;
use crate::acquisition::{log_expected_improvement, log_gaussian_improvement, HermiteRule};

/// The cost of a failed trial at one policy: its mean and variance. Also
/// the constant cost of too few failures for a regression: their sample
/// mean and (unbiased) variance, 0 for a single failure.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FailureCost {
    pub mean: f64,
    pub var: f64,
}

impl FailureCost {
    /// The sample moments of `costs`; `None` when there are none or one
    /// is not finite.
    pub fn of(costs: &[f64]) -> Option<Self> {
        if costs.is_empty() || costs.iter().any(|c| !c.is_finite()) {
            return None;
        }
        let n = costs.len() as f64;
        let mean = costs.iter().sum::<f64>() / n;
        let var = if costs.len() > 1 {
            costs.iter().map(|c| (c - mean) * (c - mean)).sum::<f64>() / (n - 1.0)
        } else {
            0.0
        };
        Some(Self { mean, var })
    }
}

/// The mixture's predictive at one policy.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MixturePrediction {
    /// `p`: the probability that a trial here fails.
    pub fail_probability: f64,
    /// The cost model of the trials that did not fail, here.
    pub ok: OriginalPrediction,
    /// What a failed trial costs here.
    pub failure: FailureCost,
}

impl MixturePrediction {
    /// `E[J] = p μ_fail + (1 − p) μ_ok`.
    pub fn mean(&self) -> f64 {
        let p = self.fail_probability;
        p * self.failure.mean + (1.0 - p) * self.ok.mean
    }

    /// `V[J] = p v_fail + (1 − p) v_ok + p (1 − p) (μ_fail − μ_ok)²`.
    pub fn variance(&self) -> f64 {
        let p = self.fail_probability;
        let gap = self.failure.mean - self.ok.mean;
        p * self.failure.var + (1.0 - p) * self.ok.var + p * (1.0 - p) * gap * gap
    }

    /// `√V[J]`.
    pub fn std(&self) -> f64 {
        self.variance().max(0.0).sqrt()
    }

    /// Whether both moments are finite: a failure cost far from the other
    /// costs can overflow the variance's `(μ_fail − μ_ok)²` while the mean
    /// stays finite, and such a prediction cannot be selected or reported.
    pub fn is_finite(&self) -> bool {
        self.mean().is_finite() && self.std().is_finite()
    }

    /// `E[max(J_best − J, 0)] = p EI_fail + (1 − p) EI_ok`: eq. 5 for the
    /// failure's Gaussian, eq. 12-13 on `rule`'s nodes for the rest.
    pub fn expected_improvement(&self, best: f64, rule: &HermiteRule) -> f64 {
        let p = self.fail_probability;
        let ok = log_expected_improvement(
            best - self.ok.latent_mean,
            self.ok.latent_var,
            self.ok.noise_log_mean,
            self.ok.noise_log_var,
            rule,
        );
        let fail = log_gaussian_improvement(best - self.failure.mean, self.failure.var.sqrt());
        p * fail.ln.exp() + (1.0 - p) * ok.ln.exp()
    }
}
