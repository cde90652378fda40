//! Log-normal hyperpriors (eq. 18): `F̂ = F + Σ_k log N(log ψ_k | m_k, s_k²)`.
//!
//! The paper adds them to keep the evidence maximization stable when N is
//! small, and says they can be vague. Each prior is on the log of a
//! positive hyperparameter ψ as the fit parametrizes it: the variances σ²
//! (not σ), the length scales ℓ, and the noise level e^{μ₀} (so the prior is
//! a normal on μ₀ itself; for the GP, on `log σ_n²`). Every log density keeps
//! its normalizing constant, so `bound_with_priors` is a true log density
//! sum. All values are in model space: inputs in the unit box, costs
//! standardized.

use serde::{Deserialize, Serialize};

/// Φ⁻¹(0.975): the half-width of a central 95% normal interval in std units.
const Z_975: f64 = 1.959_963_984_540_054;

/// `N(log ψ | mean, std²)` for one hyperparameter.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LogNormal {
    /// m: the mean of log ψ.
    pub mean: f64,
    /// s: the standard deviation of log ψ.
    pub std: f64,
}

impl LogNormal {
    /// `log N(v | m, s²)` at `v = log ψ`, and its derivative in `v`.
    pub(crate) fn log_density(&self, v: f64) -> (f64, f64) {
        let u = (v - self.mean) / self.std;
        let value = -0.5 * u * u - self.std.ln() - 0.5 * (2.0 * std::f64::consts::PI).ln();
        (value, -u / self.std)
    }

    /// The paper's length-scale prior for a parameter of range `r`
    /// (section III.C): "the width of the 95% region is at least 20 times the
    /// policy parameter range". With `m = log r` the 95% region of ℓ is
    /// `[r e^{−z s}, r e^{z s}]` (z = Φ⁻¹(0.975) ≈ 1.96), whose width is
    /// `2 r sinh(z s)`; setting it to exactly `20 r` gives
    /// `s = asinh(10) / z ≈ 1.5297`, i.e. ℓ ∈ [0.0499 r, 20.05 r].
    /// In model space every range is r = 1, so m = 0.
    pub(crate) fn paper_lengthscale(range: f64) -> Self {
        Self {
            mean: range.ln(),
            std: 10.0_f64.asinh() / Z_975,
        }
    }
}

/// One log-normal per kind of hyperparameter (the same for every input
/// dimension, since in the unit box every parameter has range 1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HyperPriors {
    /// On `log σ_f²`, the cost kernel's signal variance.
    pub kf_variance: LogNormal,
    /// On each `log ℓ_f,d`.
    pub kf_lengthscale: LogNormal,
    /// On `log σ_g²`, the log-noise kernel's signal variance (VHGP only).
    pub kg_variance: LogNormal,
    /// On each `log ℓ_g,d` (VHGP only).
    pub kg_lengthscale: LogNormal,
    /// On the log noise variance level: μ₀ for the VHGP, `log σ_n²` for the GP.
    pub noise_level: LogNormal,
}

impl Default for HyperPriors {
    /// Vague defaults in model space:
    /// - length scales (both kernels): the paper's prior for range 1
    ///   (section III.C), `log ℓ ~ N(0, s²)` with `s = asinh(10) / Φ⁻¹(0.975)`,
    ///   whose 95% region of ℓ is 20 times the range wide;
    /// - `log σ_f² ~ N(0, 2²)`: standardized costs have unit variance, and
    ///   the 95% region is σ_f² ∈ [0.02, 50];
    /// - `log σ_g² ~ N(0, 2²)`: the log noise may vary by e^{±2σ_g} and
    ///   anything from nearly constant to wildly varying noise is plausible;
    /// - noise level `~ N(log 0.1, 3²)`: a noise variance of a tenth of the
    ///   cost variance, with 95% region [2.8e-4, 36] times the cost variance.
    fn default() -> Self {
        let lengthscale = LogNormal::paper_lengthscale(1.0);
        Self {
            kf_variance: LogNormal {
                mean: 0.0,
                std: 2.0,
            },
            kf_lengthscale: lengthscale,
            kg_variance: LogNormal {
                mean: 0.0,
                std: 2.0,
            },
            kg_lengthscale: lengthscale,
            noise_level: LogNormal {
                mean: 0.1_f64.ln(),
                std: 3.0,
            },
        }
    }
}

/// Whether the fit maximizes F̂ (eq. 18) or F alone (to compare with other
/// implementations). Serialized as the priors object or `null`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(from = "Option<HyperPriors>", into = "Option<HyperPriors>")]
pub enum Priors {
    /// No priors: the fit maximizes the bound F (or the GP's evidence) alone.
    None,
    /// Independent log-normal priors on every hyperparameter.
    LogNormal(HyperPriors),
}

impl Default for Priors {
    fn default() -> Self {
        Self::LogNormal(HyperPriors::default())
    }
}

/// A `--priors` value other than `default` or `none`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown priors {0:?}: expected \"default\" or \"none\"")]
pub struct UnknownPriors(pub String);

impl std::str::FromStr for Priors {
    type Err = UnknownPriors;

    /// `default` (the defaults of [`HyperPriors`]) or `none`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "default" => Ok(Self::default()),
            "none" => Ok(Self::None),
            other => Err(UnknownPriors(other.to_owned())),
        }
    }
}

impl From<Option<HyperPriors>> for Priors {
    fn from(p: Option<HyperPriors>) -> Self {
        p.map_or(Self::None, Self::LogNormal)
    }
}

impl From<Priors> for Option<HyperPriors> {
    fn from(p: Priors) -> Self {
        match p {
            Priors::None => None,
            Priors::LogNormal(h) => Some(h),
        }
    }
}

impl Priors {
    /// The hyperpriors, if any.
    pub fn hyper(&self) -> Option<&HyperPriors> {
        match self {
            Priors::None => None,
            Priors::LogNormal(h) => Some(h),
        }
    }

    /// Adds `log N(v[i] | prior)` to the returned sum and its derivative to
    /// `grad[i]` for every index in `indices`, with the prior `select`ed from
    /// the hyperpriors; zero when there are none.
    pub fn accumulate(
        &self,
        select: impl Fn(&HyperPriors) -> LogNormal,
        v: &[f64],
        indices: std::ops::Range<usize>,
        grad: &mut [f64],
    ) -> f64 {
        let Some(h) = self.hyper() else {
            return 0.0;
        };
        let prior = select(h);
        indices
            .map(|i| {
                let (value, d) = prior.log_density(v[i]);
                grad[i] += d;
                value
            })
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Φ by the complementary error function.
    fn normal_cdf(x: f64) -> f64 {
        0.5 * libm::erfc(-x / std::f64::consts::SQRT_2)
    }

    /// `--priors` and model.json's `priors`: `none` and `null` mean no
    /// priors (F alone), `default` and an object the log-normal priors, a
    /// typo an error naming it; a round trip keeps a non-default prior
    /// (mutation testing found none of this checked).
    #[test]
    fn priors_parse_from_the_flag_and_the_file_and_round_trip() {
        assert_eq!("none".parse::<Priors>(), Ok(Priors::None));
        assert_eq!("default".parse::<Priors>(), Ok(Priors::default()));
        assert_eq!(
            "paper".parse::<Priors>(),
            Err(UnknownPriors("paper".to_owned()))
        );
        assert_eq!(Priors::from(None), Priors::None);
        let custom = HyperPriors {
            kf_variance: LogNormal {
                mean: 0.5,
                std: 2.0,
            },
            ..HyperPriors::default()
        };
        assert_eq!(Priors::from(Some(custom)), Priors::LogNormal(custom));
        let json = serde_json::to_string(&Priors::LogNormal(custom)).expect("serialize");
        let back: Priors = serde_json::from_str(&json).expect("parse");
        assert_eq!(back, Priors::LogNormal(custom));
        let none: Priors = serde_json::from_str("null").expect("parse null");
        assert_eq!(none, Priors::None);
    }

    #[test]
    fn the_lengthscale_prior_puts_95_percent_on_a_region_20_times_the_range() {
        // Section III.C: "the width of the 95% region is at least 20 times the
        // policy parameter range".
        for range in [1.0, 0.25, 3.0, 40.0] {
            let prior = LogNormal::paper_lengthscale(range);
            // The central 95% region of log ℓ, found by bisection on Φ (no
            // library constant): m ± z s with Φ(z) = 0.975.
            let (mut lo, mut hi) = (0.0_f64, 5.0_f64);
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                if normal_cdf(mid) < 0.975 {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            let z = 0.5 * (lo + hi);
            let (l_lo, l_hi) = (
                (prior.mean - z * prior.std).exp(),
                (prior.mean + z * prior.std).exp(),
            );
            let width = l_hi - l_lo;
            println!(
                "range {range}: ℓ's 95% region [{l_lo:.5}, {l_hi:.4}], width {:.6} ranges",
                width / range
            );
            assert!(
                width >= 20.0 * range * (1.0 - 1e-12),
                "range {range}: {width}"
            );
            // "At least", and no vaguer than needed: 20 to within 1e-9.
            assert!(
                (width / range - 20.0).abs() <= 1e-9,
                "range {range}: {width}"
            );
            // Centred on the range itself (in log space).
            assert!((l_lo * l_hi).sqrt() / range - 1.0 <= 1e-12);
            // The density is normalized and puts 95% on that region: Simpson
            // over log ℓ of exp(log_density).
            let density = |v: f64| prior.log_density(v).0.exp();
            let mass = |a: f64, b: f64| {
                let k = 20_000;
                let h = (b - a) / k as f64;
                (0..=k)
                    .map(|i| {
                        let w = if i == 0 || i == k {
                            1.0
                        } else if i % 2 == 1 {
                            4.0
                        } else {
                            2.0
                        };
                        w * density(a + h * i as f64)
                    })
                    .sum::<f64>()
                    * h
                    / 3.0
            };
            let inside = mass(l_lo.ln(), l_hi.ln());
            let total = mass(prior.mean - 12.0 * prior.std, prior.mean + 12.0 * prior.std);
            assert!((inside - 0.95).abs() <= 1e-9, "mass {inside}");
            assert!((total - 1.0).abs() <= 1e-9, "total {total}");
        }
        // The defaults use it for both kernels, at range 1 (model space).
        let h = HyperPriors::default();
        assert_eq!(h.kf_lengthscale, LogNormal::paper_lengthscale(1.0));
        assert_eq!(h.kg_lengthscale, LogNormal::paper_lengthscale(1.0));
        assert_eq!(h.kf_lengthscale.mean, 0.0);
        // And the documented vague priors on the rest.
        assert_eq!((h.kf_variance.mean, h.kf_variance.std), (0.0, 2.0));
        assert_eq!((h.kg_variance.mean, h.kg_variance.std), (0.0, 2.0));
        assert_eq!((h.noise_level.mean, h.noise_level.std), (0.1_f64.ln(), 3.0));
    }
}
