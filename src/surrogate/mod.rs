//! The seam between models and acquisitions: a surrogate predicts.
//!
//! Everything here is in *model space*: inputs `z` scaled to the unit box and
//! costs standardized (see `model.json`'s `input_transform` and
//! `output_transform`). Acquisitions score in model space; the model types
//! convert to original units for the user.

pub mod believer;
pub mod classifier;
pub mod diagnostics;
pub mod failure_cost;
pub mod fit;
pub mod gp;
pub mod kernel;
mod linalg;
pub mod mixture;
pub mod model;
pub mod prior;
pub mod vhgp;

/// A prediction at one policy (eq. 8-10 of the paper, in model space).
///
/// The predictive cost is Ĵ* ~ N(a*, c*² + r*) with log r* ~ N(μ*, σ*²), so
/// E\[Ĵ*\] = a* and V\[Ĵ*\] = c*² + exp(μ* + σ*²/2). For the homoscedastic GP,
/// μ* = log σ_n² and σ*² = 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Prediction {
    /// a*: the latent (expected) cost mean.
    pub latent_mean: f64,
    /// c*²: the latent cost variance (model uncertainty).
    pub latent_var: f64,
    /// μ*: the mean of the log noise variance.
    pub noise_log_mean: f64,
    /// σ*²: the variance of the log noise variance.
    pub noise_log_var: f64,
}

impl Prediction {
    /// E\[Ĵ*\] = a*.
    pub fn mean(&self) -> f64 {
        self.latent_mean
    }

    /// V\[Ĵ*\] = c*² + exp(μ* + σ*²/2).
    pub fn variance(&self) -> f64 {
        self.latent_var + self.noise_variance()
    }

    /// E\[r*\] = exp(μ* + σ*²/2): the expected noise variance of the
    /// log-normal r* (eq. 10's second term).
    pub fn noise_variance(&self) -> f64 {
        (self.noise_log_mean + 0.5 * self.noise_log_var).exp()
    }
}

/// The gradients of each [`Prediction`] field in the model-space input z.
#[derive(Debug, Clone, PartialEq)]
pub struct PredictionGradient {
    pub latent_mean: Vec<f64>,
    pub latent_var: Vec<f64>,
    pub noise_log_mean: Vec<f64>,
    pub noise_log_var: Vec<f64>,
}

/// A fitted model that predicts the cost distribution of a policy.
pub trait Surrogate: Send + Sync {
    /// The number of policy parameters.
    fn dim(&self) -> usize;

    /// The prediction at the model-space point `z` (in [0, 1]^D).
    fn predict(&self, z: &[f64]) -> Prediction;

    /// The prediction and its gradient in `z`.
    fn predict_with_gradient(&self, z: &[f64]) -> (Prediction, PredictionGradient);

    /// σ_f: the cost kernel's signal standard deviation in model space, the
    /// scale the acquisition's ξ is multiplied by (scale invariance).
    fn cost_signal_std(&self) -> f64;

    /// The evaluated policies, in model space (one row per trial).
    fn training_inputs(&self) -> &[Vec<f64>];
}
