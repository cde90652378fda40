//! How well a fitted model explains its own data (`vbo fit`'s summary):
//! the hyperparameters in the user's units, the bound, the range of the
//! predicted noise, and leave-one-out (LOO) predictions.
//!
//! # Leave-one-out, in closed form
//!
//! Refitting N times (with restarts) is too slow for the few dozen trials of
//! a run, and would mostly measure the optimizer. Instead the fitted
//! hyperparameters are held fixed and the latent posterior is recomputed
//! without point i, in closed form. The latent part (a*, c*², eq. 9) is a
//! GP with noise variances n_i on the diagonal: for the VHGP n_i = R_ii =
//! exp(μ_i − Σ_ii/2) (eq. 9), for the GP σ_n², both plus the jitter. With
//! A = K_f + diag(n) and α = A⁻¹y, removing point i gives (Rasmussen &
//! Williams 2006, eq. 5.12)
//!
//! * the LOO latent mean at x_i: y_i − α_i / [A⁻¹]_ii,
//! * the LOO variance of y_i under that noise: 1 / [A⁻¹]_ii, so the LOO
//!   latent variance is 1 / [A⁻¹]_ii − n_i.
//!
//! The held-out cost's predictive distribution adds the model's noise
//! variance at x_i, exp(μ*_i + σ*²_i/2) (eq. 8) for the VHGP and σ_n² for
//! the GP. The noise process itself (and R of the other points) is not
//! refitted without point i: the LOO is of the latent cost, the
//! quantity the selections rank policies by.
//!
//! `tests/fit_diagnostics.rs` checks these against a brute-force solve of
//! the N − 1 point system for every i.

use super::linalg::spd_inverse;
use super::model::{Fitted, Model};

/// The two-sided 95% quantile of the standard normal, Φ⁻¹(0.975).
const Z95: f64 = 1.959_963_984_540_054;

/// One held-out prediction, in cost units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LooPoint {
    /// The LOO latent mean at x_i.
    pub mean: f64,
    /// √(LOO latent variance + the model's noise variance at x_i).
    pub std: f64,
}

/// `vbo fit`'s summary of a model.
#[derive(Debug, Clone, PartialEq)]
pub struct Diagnostics {
    /// The cost kernel's length scales in parameter units (model-space
    /// length scale × the parameter's range `high − low`).
    pub lengthscales: Vec<f64>,
    /// σ_f, the cost kernel's signal std, in cost units (× the
    /// standardization's std).
    pub signal_std: f64,
    /// VHGP only: the log-noise kernel's length scales in parameter units.
    pub noise_lengthscales: Option<Vec<f64>>,
    /// VHGP only: σ_g, the log-noise kernel's signal std (in log-variance
    /// units, so unit-free).
    pub noise_signal_std: Option<f64>,
    /// F of eq. 7 (the GP: its log marginal likelihood), no priors.
    pub bound: f64,
    /// F̂ of eq. 18.
    pub bound_with_priors: f64,
    /// The smallest and largest predicted noise std
    /// ([`noise_std`](super::model::OriginalPrediction::noise_std)) over
    /// the data's policies, in cost units.
    pub noise_std_range: (f64, f64),
    /// The held-out prediction of each trial, in the data's order.
    pub loo: Vec<LooPoint>,
    /// √(mean of (y_i − LOO mean_i)²), in cost units.
    pub loo_rmse: f64,
    /// The fraction of held-out costs inside their 95% predictive interval
    /// (mean ± 1.96 std): near 0.95 when the model's std is calibrated.
    pub loo_coverage: f64,
}

/// The summary of `model` (see the module docs for the LOO).
pub fn diagnose(model: &Model) -> Diagnostics {
    let out = model.output_transform();
    let scale = &model.input_transform().scale;
    let in_units = |ls: &[f64]| -> Vec<f64> { ls.iter().zip(scale).map(|(l, s)| l * s).collect() };
    let (posterior, noise, bound, bound_with_priors, kg) = match model.fitted() {
        Fitted::Vhgp(v) => (
            v.posterior(),
            v.noise_diagonal().iter().map(|r| r + v.jitter()).collect(),
            v.bound(),
            v.bound_with_priors(),
            Some(v.kg()),
        ),
        Fitted::Gp(g) => (
            g.posterior(),
            vec![g.noise_variance() + g.jitter(); model.y().len()],
            g.evidence(),
            g.evidence_with_priors(),
            None,
        ),
    };
    let a_inv = spd_inverse(&posterior.chol);
    let surrogate = model.surrogate();
    let z = surrogate.training_inputs();
    let y = model.y();
    let mut loo = Vec::with_capacity(y.len());
    let (mut squared, mut inside) = (0.0, 0usize);
    let mut noise_range = (f64::INFINITY, f64::NEG_INFINITY);
    for (i, (zi, yi)) in z.iter().zip(y).enumerate() {
        let d = a_inv[(i, i)];
        let y_model = (yi - out.mean) / out.std;
        let mean_model = y_model - posterior.alpha[i] / d;
        let latent_var = (1.0 / d - noise[i]).max(0.0);
        let p = surrogate.predict(zi);
        let noise_var = p.noise_variance();
        let point = LooPoint {
            mean: out.mean + out.std * mean_model,
            std: out.std * (latent_var + noise_var).sqrt(),
        };
        let error = yi - point.mean;
        squared += error * error;
        inside += usize::from(error.abs() <= Z95 * point.std);
        let noise_std = out.std * noise_var.sqrt();
        noise_range = (noise_range.0.min(noise_std), noise_range.1.max(noise_std));
        loo.push(point);
    }
    let n = y.len().max(1) as f64;
    let kf = &posterior.kernel;
    Diagnostics {
        lengthscales: in_units(kf.lengthscales()),
        signal_std: out.std * kf.variance().sqrt(),
        noise_lengthscales: kg.map(|k| in_units(k.lengthscales())),
        noise_signal_std: kg.map(|k| k.variance().sqrt()),
        bound,
        bound_with_priors,
        noise_std_range: noise_range,
        loo,
        loo_rmse: (squared / n).sqrt(),
        loo_coverage: inside as f64 / n,
    }
}

#[cfg(test)]
mod tests {
    use super::Z95;

    /// Z95 against Φ⁻¹(0.975) found here by bisection on
    /// Φ(x) = erfc(−x/√2)/2: a mistyped digit moves the coverage of every
    /// `vbo fit` summary.
    #[test]
    fn z95_is_the_975_percent_point_of_the_standard_normal() {
        let cdf = |x: f64| 0.5 * libm::erfc(-x / std::f64::consts::SQRT_2);
        let (mut lo, mut hi) = (0.0_f64, 5.0_f64);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if cdf(mid) < 0.975 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let z = 0.5 * (lo + hi);
        assert!((Z95 - z).abs() <= 1e-12, "{Z95} vs {z}");
    }
}
