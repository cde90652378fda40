//! The two parts of the predictive spread (risk and ignorance, see the
//! [module docs](super)) and eq. 19's total std, with their gradients in
//! `z`.

use crate::surrogate::{Prediction, PredictionGradient};

/// `s* = √V[Ĵ*]` with `V = c*² + exp(μ* + σ*²/2)` (negative variances from
/// round-off count as zero) and its gradient.
pub(super) fn std_with_gradient(p: &Prediction, dp: &PredictionGradient) -> (f64, Vec<f64>) {
    let noise = (p.noise_log_mean + 0.5 * p.noise_log_var.max(0.0)).exp();
    let s = (p.latent_var.max(0.0) + noise).sqrt();
    let use_c2 = if p.latent_var >= 0.0 { 1.0 } else { 0.0 };
    let use_s2 = if p.noise_log_var >= 0.0 { 0.5 } else { 0.0 };
    let gradient = (0..dp.latent_mean.len())
        .map(|d| {
            if s > 0.0 {
                (use_c2 * dp.latent_var[d]
                    + noise * (dp.noise_log_mean[d] + use_s2 * dp.noise_log_var[d]))
                    / (2.0 * s)
            } else {
                0.0
            }
        })
        .collect();
    (s, gradient)
}

/// The two parts of the predictive spread, as stds, with their gradients
/// in `z`: the noise std `n* = √exp(μ* + σ*²/2)` (risk) and the latent std
/// `c* = √c*²` (ignorance), so that `s*² = n*² + c*²` (eq. 19's variance).
#[derive(Debug, Clone, PartialEq)]
pub struct Spread {
    pub noise_std: f64,
    pub latent_std: f64,
    pub d_noise_std: Vec<f64>,
    pub d_latent_std: Vec<f64>,
}

impl Spread {
    /// `s* = √(n*² + c*²)`, eq. 19's std (what EI and ERI rank by).
    pub(super) fn total(p: &Prediction) -> f64 {
        p.variance().max(0.0).sqrt()
    }

    /// `n*`, the noise std alone (what the risk EI ranks by).
    pub(super) fn noise(p: &Prediction) -> f64 {
        Self::of(p).0
    }

    /// The stds of `p` alone (negative variances from round-off count as
    /// zero, as in [`Prediction::variance`]'s users).
    pub fn of(p: &Prediction) -> (f64, f64) {
        (
            (0.5 * (p.noise_log_mean + 0.5 * p.noise_log_var.max(0.0))).exp(),
            p.latent_var.max(0.0).sqrt(),
        )
    }

    /// The stds and their gradients: `∂n* = n* (∂μ* + ½ ∂σ*²) / 2` and
    /// `∂c* = ∂c*² / (2 c*)`; at `c*² ≤ 0` (a training point of a
    /// noiseless GP, or round-off) the latent std's gradient is taken as 0,
    /// its one-sided value being unbounded.
    pub(super) fn with_gradient(p: &Prediction, dp: &PredictionGradient) -> Self {
        let (noise_std, latent_std) = Self::of(p);
        let use_s2 = if p.noise_log_var >= 0.0 { 0.5 } else { 0.0 };
        let d_noise_std = dp
            .noise_log_mean
            .iter()
            .zip(&dp.noise_log_var)
            .map(|(dm, dv)| 0.5 * noise_std * (dm + use_s2 * dv))
            .collect();
        let d_latent_std = dp
            .latent_var
            .iter()
            .map(|dc| {
                if latent_std > 0.0 {
                    dc / (2.0 * latent_std)
                } else {
                    0.0
                }
            })
            .collect();
        Self {
            noise_std,
            latent_std,
            d_noise_std,
            d_latent_std,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Where the predictive has no spread at all (a training point of a
    /// noiseless model: `c*² = 0`, `exp(μ*) = 0`), `s* = 0` and its
    /// gradient is taken as 0, as the latent std's is, not `0/0`.
    #[test]
    fn a_point_with_no_spread_has_a_zero_std_gradient() {
        let p = Prediction {
            latent_mean: 0.3,
            latent_var: 0.0,
            noise_log_mean: f64::NEG_INFINITY,
            noise_log_var: 0.0,
        };
        let dp = PredictionGradient {
            latent_mean: vec![0.5, -1.0],
            latent_var: vec![0.0, 0.0],
            noise_log_mean: vec![0.2, 0.1],
            noise_log_var: vec![0.0, 0.0],
        };
        let (s, gradient) = std_with_gradient(&p, &dp);
        assert_eq!(s, 0.0);
        assert_eq!(gradient, vec![0.0, 0.0]);
        let spread = Spread::with_gradient(&p, &dp);
        assert_eq!((spread.noise_std, spread.latent_std), (0.0, 0.0));
        assert_eq!(spread.d_noise_std, vec![0.0, 0.0]);
        assert_eq!(spread.d_latent_std, vec![0.0, 0.0]);
    }
}
