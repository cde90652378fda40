//! Gauss-Hermite nodes for the VHGP expected improvement (eq. 13).
//!
//! Substituting `g* = μ* + √2 σ* w` in eq. 12 gives `∫ e^{−w²} h(w) dw` with
//! `h(w) = v* [u* Φ(u*) + φ(u*)] / √π`: the Jacobian `dg* = √2 σ* dw` cancels
//! the `1/(√(2π) σ*)` of the Gaussian density, leaving `1/√π`. (The raw
//! paper text writes `v*/(√(2π) σ*)` in eq. 13, which omits the Jacobian; a
//! brute-force integral of eq. 12 in `tests/acquisition_ei.rs` confirms
//! `1/√π`.) The rule is stored with that factor folded in, as the
//! probabilities `p_k = w_k / √π` of a discrete approximation of the
//! standard normal, in logarithms so that the sum can be formed in log space.

use gauss_quad::hermite::GaussHermite;

use super::AcquisitionError;

/// A Gauss-Hermite rule normalized to the Gaussian: for any smooth `f`,
/// `∫ f(g) N(g | μ, σ²) dg ≈ Σ_k p_k f(μ + √2 σ x_k)`.
#[derive(Debug, Clone, PartialEq)]
pub struct HermiteRule {
    nodes: Vec<f64>,
    log_weights: Vec<f64>,
}

impl HermiteRule {
    /// The largest node count accepted (the nodes come from an `n × n`
    /// eigenproblem, and far fewer are ever needed).
    pub const MAX_NODES: usize = 1000;

    /// The `n`-node rule (Golub-Welsch, from the `gauss-quad` crate); `n`
    /// must be in `2..=MAX_NODES`.
    pub fn new(n: usize) -> Result<Self, AcquisitionError> {
        if !(2..=Self::MAX_NODES).contains(&n) {
            return Err(AcquisitionError::NodeCount {
                nodes: n,
                max: Self::MAX_NODES,
            });
        }
        let rule = GaussHermite::new(n).map_err(|_| AcquisitionError::NodeCount {
            nodes: n,
            max: Self::MAX_NODES,
        })?;
        let log_sqrt_pi = 0.5 * std::f64::consts::PI.ln();
        // Nodes whose weight underflows to zero contribute nothing.
        let (nodes, log_weights) = rule
            .iter()
            .filter(|(_, w)| *w > 0.0)
            .map(|(x, w)| (*x, w.ln() - log_sqrt_pi))
            .unzip();
        Ok(Self { nodes, log_weights })
    }

    /// The one-point rule at the mean: exact when `σ*² = 0`, which is the
    /// closed-form EI of eq. 5.
    pub fn point() -> Self {
        Self {
            nodes: vec![0.0],
            log_weights: vec![0.0],
        }
    }

    /// The number of nodes.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// Never true: every rule has at least one node.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// The Hermite nodes `x_k` (roots of `H_n`).
    pub fn nodes(&self) -> &[f64] {
        &self.nodes
    }

    /// `ln p_k = ln(w_k / √π)`.
    pub fn log_weights(&self) -> &[f64] {
        &self.log_weights
    }
}
