//! Prediction from a fitted VHGP (eq. 8-10): the latent cost `a*`, `c*²`
//! and the log noise `μ*`, `σ*²` at a policy, with their gradients in z for
//! the acquisition's maximization.

use nalgebra::DVector;

use super::Vhgp;
use crate::surrogate::gp::{nan_gradient, nan_prediction};
use crate::surrogate::{Prediction, PredictionGradient, Surrogate};

impl Vhgp {
    /// μ* = k_g*ᵀ β + μ₀ and σ*² = k_g** − ‖L_B⁻¹ Λ^½ k_g*‖² (eq. 10).
    fn noise_moments(&self, kg_star: &DVector<f64>) -> (f64, f64, DVector<f64>) {
        let mean = kg_star.dot(&self.beta) + self.mu0;
        let u = kg_star.component_mul(&self.sqrt_lambda);
        let q_k = self.chol_b.solve(&u).component_mul(&self.sqrt_lambda);
        let var = self.kg.variance() - kg_star.dot(&q_k);
        (mean, var, q_k)
    }
}

impl Surrogate for Vhgp {
    fn dim(&self) -> usize {
        self.kg.dim()
    }

    fn predict(&self, z: &[f64]) -> Prediction {
        if z.len() != self.dim() {
            return nan_prediction();
        }
        let (latent_mean, latent_var) = self.posterior.predict(&self.x, z);
        let (noise_log_mean, noise_log_var, _) = self.noise_moments(&self.kg.cross(&self.x, z));
        Prediction {
            latent_mean,
            latent_var,
            noise_log_mean,
            noise_log_var: noise_log_var.max(0.0),
        }
    }

    fn predict_with_gradient(&self, z: &[f64]) -> (Prediction, PredictionGradient) {
        if z.len() != self.dim() {
            return (nan_prediction(), nan_gradient(z.len()));
        }
        let (latent_mean, latent_var, dm, dv) = self.posterior.predict_with_gradient(&self.x, z);
        let (kg_star, dkg) = self.kg.cross_with_gradient(&self.x, z);
        let (noise_log_mean, var, q_k) = self.noise_moments(&kg_star);
        let dnm: Vec<f64> = (dkg.transpose() * &self.beta).iter().copied().collect();
        let (noise_log_var, dnv) = if var > 0.0 {
            (
                var,
                (dkg.transpose() * q_k).iter().map(|g| -2.0 * g).collect(),
            )
        } else {
            (0.0, vec![0.0; z.len()])
        };
        let prediction = Prediction {
            latent_mean,
            latent_var,
            noise_log_mean,
            noise_log_var,
        };
        let gradient = PredictionGradient {
            latent_mean: dm,
            latent_var: dv,
            noise_log_mean: dnm,
            noise_log_var: dnv,
        };
        (prediction, gradient)
    }

    fn cost_signal_std(&self) -> f64 {
        self.posterior.kernel.variance().sqrt()
    }

    fn training_inputs(&self) -> &[Vec<f64>] {
        &self.x
    }
}
