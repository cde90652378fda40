//! Warm starts (issue #19): the optimum of one fit inside a run, kept so
//! that the next fit, with a trial or a batch more, can start from it.
//!
//! Consecutive fits of a run see nearly the same data, so the previous
//! optimum is close to the next one. A [`WarmStart`] holds it in a form
//! that survives the data growing: each Λ entry is tied to its training
//! point (in the unit box), so the next fit finds it again whatever the
//! window or the failure flags did to the order, and a new point starts at
//! `λ = ½` (its `μ_i` at the prior mean, as in the homoscedastic-GP start).
//! The hyperparameters are those of the old cost standardization; rescaling
//! the costs by `r = std_old / std_new` multiplies σ_f², the noise
//! variance e^g (so μ₀ moves by `2 ln r`) and the GP's σ_n² by `r²`.

use std::collections::HashMap;

use serde::{Deserialize, Serialize};

use super::SurrogateKind;

/// The optimum of one fit, to start a later fit from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WarmStart {
    /// The trials with a cost that the optimizer held at that fit (its
    /// `y().len()`): a later fit of a run starts from the record with the
    /// most trials below its own.
    pub trials: usize,
    pub surrogate: SurrogateKind,
    /// The training points in the unit box, in the order of `log_lambda`.
    pub z: Vec<Vec<f64>>,
    /// `log λ_i` per training point (VHGP; empty for a GP).
    pub log_lambda: Vec<f64>,
    /// The log hyperparameters after Λ, in the surrogate's layout: VHGP
    /// `log σ_f², log ℓ_f, log σ_g², log ℓ_g, μ₀`; GP `log σ_f², log ℓ,
    /// log σ_n²`.
    pub hyper: Vec<f64>,
    /// The standard deviation the costs were standardized by.
    pub cost_std: f64,
}

impl WarmStart {
    /// The start, in the parameter layout of a `surrogate` fit to the
    /// unit-box points `z` with costs standardized by `cost_std`; `None`
    /// when this record is of another surrogate or dimension.
    pub fn start(
        &self,
        surrogate: SurrogateKind,
        z: &[Vec<f64>],
        cost_std: f64,
    ) -> Option<Vec<f64>> {
        let dim = z.first()?.len();
        let expected = match surrogate {
            SurrogateKind::Vhgp => 2 * dim + 3,
            SurrogateKind::Gp => dim + 2,
        };
        let same_dim = self.z.iter().all(|p| p.len() == dim);
        if surrogate != self.surrogate || self.hyper.len() != expected || !same_dim {
            return None;
        }
        let shift = 2.0 * (self.cost_std / cost_std).ln();
        if !shift.is_finite() {
            return None;
        }
        let mut hyper = self.hyper.clone();
        // σ_f² first in both layouts; μ₀ (VHGP) and log σ_n² (GP) last.
        hyper[0] += shift;
        hyper[expected - 1] += shift;
        let mut start = match surrogate {
            SurrogateKind::Vhgp => self.lambdas_for(z),
            SurrogateKind::Gp => Vec::new(),
        };
        start.extend(hyper);
        Some(start)
    }

    /// `log λ` for each of `z`: the value of the same point here (a point
    /// given twice takes its entries in order), `ln ½` for a new one.
    fn lambdas_for(&self, z: &[Vec<f64>]) -> Vec<f64> {
        let key = |p: &[f64]| p.iter().map(|v| v.to_bits()).collect::<Vec<u64>>();
        let mut known: HashMap<Vec<u64>, Vec<f64>> = HashMap::new();
        for (p, l) in self.z.iter().zip(&self.log_lambda).rev() {
            known.entry(key(p)).or_default().push(*l);
        }
        z.iter()
            .map(|p| {
                known
                    .get_mut(&key(p))
                    .and_then(Vec::pop)
                    .unwrap_or(0.5_f64.ln())
            })
            .collect()
    }
}
