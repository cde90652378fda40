//! Local penalties around pending policies, for every criterion of a
//! batch (issue #19): EI (eq. 12), ERI and the risk EI, and through a
//! softplus CB (eq. 19) and the risk bound.
//!
//! The kriging believer ([`crate::surrogate::believer`]) tells the model
//! what a pending trial will teach it: less latent variance c*² near it.
//! On a noisy cost that is not enough. The VHGP EI integrates over the
//! noise (eq. 12), and a trial does not make the cost any less noisy, so
//! where the noise is large the EI of a pending policy stays as high after
//! believing it as before, and the next member of a batch lands next to it
//! (measured on Fig. 1's loud minimum: four members within 2·10⁻⁵ of each
//! other). So the improvement criteria are also multiplied by a hard local
//! penalty, in the manner of Alvi et al. (ICML 2019, "Asynchronous batch
//! Bayesian optimisation with improved local penalisation"): around a
//! pending policy `z_j`, the ball that the Lipschitz bound `L` of the mean
//! says cannot beat the best mean `M` is
//! `r_j = (|a*(z_j) − M| + c*(z_j)) / L`, and
//! `φ_j(z) = d / (d^p + r_j^p)^{1/p}`, `d = ‖z − z_j‖` (a smooth
//! `min(d / r_j, 1)`, [`SHARPNESS`] = p): zero at the pending policy, one
//! beyond its ball. On `ln EI` the penalty adds `Σ_j ln φ_j`, so a member
//! never repeats a pending policy and, where the acquisition allows,
//! leaves its ball.
//!
//! CB and the risk bound are costs with a sign, not probabilities of
//! improvement, so they have no such product of their own. Believing alone
//! draws a batch of them together at κ > 0: the believer shrinks the std
//! at a pending policy, which CB then rewards (`two_minima`, 12 random
//! trials then `cb` at κ = 1.5, `vbo run --workers 4 --seed 2`: the four
//! members of each batch were within 0.004 of one another; with the
//! penalty below, 0.028 or more apart). So a batch member maximizes them
//! as González et al. do for GP-UCB (AISTATS 2016, "Batch Bayesian
//! optimization via local penalization", section 3): through the softplus
//! `ln(1 + e^v)`, which is positive and increasing, times the same
//! penalties, `ln softplus(v) + Σ_j ln φ_j`, with `v` the bound of the
//! standardized costs (the model's own units: the training costs' mean
//! taken off, in units of their std), so that the transform does not
//! depend on the cost's units. Outside a batch the bound is maximized as
//! it is.

use crate::surrogate::Surrogate;

/// The exponent p of the smooth minimum in `φ_j`: larger is closer to
/// `min(d / r, 1)`.
pub const SHARPNESS: f64 = 5.0;

/// The smallest distance the penalty distinguishes from a pending policy
/// (model space), so that `ln φ` stays finite there.
const MIN_DISTANCE: f64 = 1e-12;

/// One pending policy's ball, in model space.
#[derive(Debug, Clone, PartialEq)]
pub struct Exclusion {
    pub centre: Vec<f64>,
    pub radius: f64,
}

/// The balls of the model-space policies `pending` on `base` (the
/// surrogate fitted to the real trials): `M` the lowest mean at a real
/// trial, `L` the largest `‖∂a*/∂z‖` at the real trials and the pending
/// policies (at least 10⁻⁶, so a flat mean gives wide balls rather than a
/// division by zero).
pub fn exclusions(base: &dyn Surrogate, pending: &[Vec<f64>]) -> Vec<Exclusion> {
    let inputs = base.training_inputs();
    let best = inputs
        .iter()
        .map(|z| base.predict(z).latent_mean)
        .fold(f64::INFINITY, f64::min);
    let lipschitz = inputs
        .iter()
        .chain(pending)
        .map(|z| {
            let (_, g) = base.predict_with_gradient(z);
            g.latent_mean.iter().map(|v| v * v).sum::<f64>().sqrt()
        })
        .filter(|v| v.is_finite())
        .fold(1e-6, f64::max);
    pending
        .iter()
        .map(|z| {
            let p = base.predict(z);
            let gap = if best.is_finite() {
                (p.latent_mean - best).abs()
            } else {
                0.0
            };
            Exclusion {
                centre: z.clone(),
                radius: (gap + p.latent_var.max(0.0).sqrt()) / lipschitz,
            }
        })
        .collect()
}

/// `Σ_j ln φ_j(z)`, adding its gradient in z to `gradient`.
pub(crate) fn log_penalty(exclusions: &[Exclusion], z: &[f64], gradient: &mut [f64]) -> f64 {
    let mut total = 0.0;
    for e in exclusions {
        let d = e
            .centre
            .iter()
            .zip(z)
            .map(|(c, v)| (v - c) * (v - c))
            .sum::<f64>()
            .sqrt()
            .max(MIN_DISTANCE);
        let (dp, rp) = (d.powf(SHARPNESS), e.radius.powf(SHARPNESS));
        total += d.ln() - (dp + rp).ln() / SHARPNESS;
        // ∂ ln φ / ∂z = (z − c) / d² · r^p / (d^p + r^p).
        let weight = rp / (dp + rp) / (d * d);
        for ((g, v), c) in gradient.iter_mut().zip(z).zip(&e.centre) {
            *g += weight * (v - c);
        }
    }
    total
}

/// Below this `u`, `ln softplus(u) = u` to within `e^u / 2` (under 10⁻¹³).
const SOFTPLUS_LINEAR: f64 = -30.0;

/// `ln softplus(v / scale) + Σ_j ln φ_j(z)` for a bound `v` (CB or the risk
/// bound, in units of `scale`) whose gradient in z is in `gradient` on
/// entry; on return `gradient` holds the penalized value's gradient. A NaN
/// `v` stays NaN (SLSQP drops the start).
pub(crate) fn penalized_bound(
    exclusions: &[Exclusion],
    v: f64,
    scale: f64,
    z: &[f64],
    gradient: &mut [f64],
) -> f64 {
    let u = v / scale;
    // ln softplus(u) and its derivative σ(u) / softplus(u), both without
    // overflow for large |u|.
    let (ln_softplus, slope) = if u < SOFTPLUS_LINEAR {
        (u, 1.0)
    } else {
        let softplus = u.max(0.0) + (-u.abs()).exp().ln_1p();
        let sigmoid = 1.0 / (1.0 + (-u).exp());
        (softplus.ln(), sigmoid / softplus)
    };
    gradient.iter_mut().for_each(|g| *g *= slope / scale);
    ln_softplus + log_penalty(exclusions, z, gradient)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `ln softplus` against its closed form `ln ln(1 + e^u)` (`ln u` where
    /// `e^u` overflows), on both sides of the linear tail, and its slope
    /// against central differences; a NaN stays NaN.
    #[test]
    fn the_log_softplus_and_its_slope_match_the_closed_form() {
        let at = |u: f64, g: &mut [f64]| penalized_bound(&[], u, 1.0, &[0.0], g);
        for u in [
            -40.0_f64, -30.5, -29.5, -5.0, -0.3, 0.0, 0.7, 3.0, 40.0, 800.0,
        ] {
            let direct = if u > 700.0 {
                u.ln()
            } else {
                u.exp().ln_1p().ln()
            };
            let mut g = [1.0];
            let value = at(u, &mut g);
            assert!(
                (value - direct).abs() <= 1e-12 * direct.abs().max(1.0),
                "u = {u}: {value} vs {direct}"
            );
            let h = 1e-5 * u.abs().max(1.0);
            let fd = (at(u + h, &mut [0.0]) - at(u - h, &mut [0.0])) / (2.0 * h);
            assert!(
                (g[0] - fd).abs() <= 1e-6 * fd.abs(),
                "u = {u}: {} vs {fd}",
                g[0]
            );
        }
        assert!(at(f64::NAN, &mut [1.0]).is_nan());
    }
}
