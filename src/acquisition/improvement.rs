//! Expected improvement as a Gaussian mixture (eq. 5 and eq. 12-14), in log
//! space.
//!
//! For a Gaussian improvement `I ~ N(m, v²)`, `E[max(I, 0)] = v ψ(m / v)` with
//! `ψ(u) = u Φ(u) + φ(u)` (eq. 5). The VHGP's improvement is a mixture of such
//! Gaussians over the latent log-noise `g* ~ N(μ*, σ*²)`, with
//! `v² = c*² + e^{g*}` (eq. 11-12), integrated by Gauss-Hermite quadrature
//! (eq. 13, see [`HermiteRule`]).
//!
//! Far from the data `ψ(u)` underflows (`u ≪ 0`), and a flat zero would stall
//! the maximizer's random restarts. So everything is computed in logarithms:
//! `ln ψ(u)` from Laplace's continued fraction for the Mills ratio when
//! `u < −5`, and the mixture by an online log-sum-exp. The gradient is the
//! gradient of `ln EI`, a weighted average over the nodes that never divides
//! by an underflowed EI.
//!
//! Gradient (eq. 14, differentiated under the integral on the same nodes).
//! With `f(g) = v ψ(m / v)`: `∂f/∂m = Φ(u)`, `∂f/∂v = φ(u)`, so
//! `∂EI/∂m = E[Φ(u)]`, `∂EI/∂c² = E[φ(u) / (2v)]`, `∂EI/∂μ* = E[f'(g)]` and,
//! by Price's theorem for a Gaussian, `∂EI/∂σ*² = ½ E[f''(g)]`, where
//! `f'(g) = φ(u) D`, `f''(g) = φ(u) D (1 + (D / v)(u² − 1))`, `D = e^g / (2v)`.
//! This form has no `1/σ*` anywhere (the raw paper's eq. 14 differentiates
//! the reparametrized integrand, whose `∂σ*/∂θ = (∂σ*²/∂θ) / (2σ*)` is
//! singular at `σ*² = 0`, the GP limit), so it holds down to `σ*² = 0`.

use std::f64::consts::SQRT_2;

use super::HermiteRule;

/// `ln √(2π)`.
const LN_SQRT_2PI: f64 = 0.918_938_533_204_672_8;

/// Below this `u` the direct `u Φ(u) + φ(u)` loses more than about two
/// digits to cancellation; the continued fraction takes over.
const CONTINUED_FRACTION_BELOW: f64 = -5.0;

/// `ψ(u) = u Φ(u) + φ(u)` in logarithms, with the two ratios the gradient
/// needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Psi {
    /// `ln ψ(u)`.
    pub ln: f64,
    /// `Φ(u) / ψ(u)` = `d ln ψ / du`.
    pub cdf_ratio: f64,
    /// `φ(u) / ψ(u)`.
    pub pdf_ratio: f64,
}

/// `ψ(u) = u Φ(u) + φ(u) = E[max(u + Z, 0)]` for a standard normal `Z`: the
/// expected improvement of eq. 5 in units of `s`, accurate in relative terms
/// for every finite `u` (for `u → −∞`, `ln ψ(u) ≈ −u²/2 − ln √(2π) − 2 ln|u|`).
pub fn psi(u: f64) -> Psi {
    if u >= CONTINUED_FRACTION_BELOW {
        let cdf = 0.5 * libm::erfc(-u / SQRT_2);
        let pdf = (-0.5 * u * u - LN_SQRT_2PI).exp();
        let value = u * cdf + pdf;
        Psi {
            ln: value.ln(),
            cdf_ratio: cdf / value,
            pdf_ratio: pdf / value,
        }
    } else {
        // With t = −u, the Mills ratio is Φ(−t)/φ(t) = 1/(t + K) and
        // ψ(−t)/φ(t) = K/(t + K), K = 1/(t + 2/(t + 3/(t + …))): no
        // cancellation left.
        let t = -u;
        let k = mills_tail(t);
        Psi {
            ln: -0.5 * t * t - LN_SQRT_2PI + k.ln() - (t + k).ln(),
            cdf_ratio: 1.0 / k,
            pdf_ratio: (t + k) / k,
        }
    }
}

/// `K(t) = 1/(t + 2/(t + 3/(t + …)))` for `t ≥ 5`, evaluated backwards with
/// the depth that reaches 2e-16 relative (measured against depth 5000).
fn mills_tail(t: f64) -> f64 {
    let depth = if t < 6.0 {
        28
    } else if t < 8.0 {
        22
    } else if t < 12.0 {
        17
    } else if t < 20.0 {
        12
    } else {
        9
    };
    (1..=depth).rev().fold(0.0, |k, j| f64::from(j) / (t + k))
}

/// `ln EI` and its partial derivatives in the four inputs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LogImprovement {
    /// `ln EI` (`−∞` only if every node's improvement underflows even in
    /// logarithms, which needs `|m| / v` beyond about 1e154).
    pub ln: f64,
    /// `∂ ln EI / ∂m`.
    pub d_margin: f64,
    /// `∂ ln EI / ∂c*²`.
    pub d_latent_var: f64,
    /// `∂ ln EI / ∂μ*`.
    pub d_noise_log_mean: f64,
    /// `∂ ln EI / ∂σ*²`.
    pub d_noise_log_var: f64,
}

impl LogImprovement {
    /// EI itself (may underflow to 0 where `ln` is finite).
    pub fn value(&self) -> f64 {
        self.ln.exp()
    }
}

/// `ln EI` of eq. 12 by the rule's quadrature (eq. 13), with its gradient
/// (eq. 14), for the improvement margin `m = μ_best − a* + ξ`, the latent
/// variance `c*²`, and the log-noise mean `μ*` and variance `σ*²`.
///
/// Negative variances (round-off in a posterior variance) count as zero.
/// With [`HermiteRule::point`] and `σ*² = 0` this is the closed form of eq. 5
/// with `s² = c*² + e^{μ*}`.
pub fn log_expected_improvement(
    margin: f64,
    latent_var: f64,
    noise_log_mean: f64,
    noise_log_var: f64,
    rule: &HermiteRule,
) -> LogImprovement {
    let ln_c2 = latent_var.max(0.0).ln();
    let scale = SQRT_2 * noise_log_var.max(0.0).sqrt();
    // Online log-sum-exp: `total = Σ exp(t_k − top)` and the gradient sums
    // scaled alike, rescaled whenever a larger term arrives.
    let mut top = f64::NEG_INFINITY;
    let mut total = 0.0;
    let mut sums = [0.0; 4];
    for (&x, &ln_p) in rule.nodes().iter().zip(rule.log_weights()) {
        let g = noise_log_mean + scale * x;
        let ln_v2 = log_add_exp(ln_c2, g);
        let ln_v = 0.5 * ln_v2;
        let v = ln_v.exp();
        let u = margin / v;
        // ln(v ψ(u)) and the ratios Φ(u)/(v ψ) and φ(u)/(v ψ).
        let (ln_f, a, b) = if margin >= 0.0 {
            let cdf = 0.5 * libm::erfc(-u / SQRT_2);
            let pdf = (-0.5 * u * u - LN_SQRT_2PI).exp();
            let f = margin * cdf + v * pdf;
            (f.ln(), cdf / f, pdf / f)
        } else {
            let p = psi(u);
            (ln_v + p.ln, p.cdf_ratio / v, p.pdf_ratio / v)
        };
        let term = ln_p + ln_f;
        if term == f64::NEG_INFINITY || term.is_nan() {
            continue;
        }
        if term > top {
            let shrink = (top - term).exp();
            total *= shrink;
            sums.iter_mut().for_each(|s| *s *= shrink);
            top = term;
        }
        let weight = (term - top).exp();
        total += weight;
        sums[0] += weight * a;
        if b > 0.0 {
            // D = e^g / (2v) and D / v = e^g / (2v²) ∈ [0, ½].
            let d = 0.5 * (g - ln_v).exp();
            let d_over_v = 0.5 * (g - ln_v2).exp();
            sums[1] += weight * b * 0.5 / v;
            sums[2] += weight * b * d;
            sums[3] += weight * 0.5 * b * d * (1.0 + d_over_v * (u * u - 1.0));
        }
    }
    if total == 0.0 {
        return LogImprovement {
            ln: f64::NEG_INFINITY,
            d_margin: 0.0,
            d_latent_var: 0.0,
            d_noise_log_mean: 0.0,
            d_noise_log_var: 0.0,
        };
    }
    LogImprovement {
        ln: top + total.ln(),
        d_margin: sums[0] / total,
        // A clamped (negative) variance does not move the result.
        d_latent_var: if latent_var >= 0.0 {
            sums[1] / total
        } else {
            0.0
        },
        d_noise_log_mean: sums[2] / total,
        d_noise_log_var: if noise_log_var >= 0.0 {
            sums[3] / total
        } else {
            0.0
        },
    }
}

/// `ln(e^a + e^b)` without overflow; `−∞` inputs are allowed.
fn log_add_exp(a: f64, b: f64) -> f64 {
    let (hi, lo) = if a >= b { (a, b) } else { (b, a) };
    if lo == f64::NEG_INFINITY {
        hi
    } else {
        hi + (lo - hi).exp().ln_1p()
    }
}
