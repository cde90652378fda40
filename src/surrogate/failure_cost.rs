//! What a failed trial costs, policy by policy (issue #17): a ridge
//! regression of the failed trials' costs on the policy.
//!
//! A fall's cost is not one number. The uBot's is the h of eq. 21 plus the
//! energy spent before and while falling, and that energy follows the arm
//! motion: over the failed trials of the study's uBot runs a linear fit in
//! θ leaves a residual std of 0.15-0.23 where the costs' own std is
//! 0.5-0.9. A constant failure cost priced a certain fall of the strongest
//! sweep (true cost about 10) at the failed trials' average (about 7.8),
//! so the mixture's κ = 1.5 selected it. So the failure cost is
//!
//! `J_fail(z) ~ N(φ(z)ᵀ w, s² + φ(z)ᵀ C φ(z))`, `φ(z) = [1, z − z̄]`,
//!
//! with `w = A⁻¹ Φᵀ y`, `A = ΦᵀΦ + λ diag(0, 1, …, 1)`, the residual
//! variance `s² = |y − Φ w|² / (n − D − 1)` and `C = s² A⁻¹` (the classical
//! prediction variance of a new observation, with the weak ridge λ on the
//! slopes). `z` is the model-space policy (the unit box) and `z̄` the failed
//! trials' mean, so the intercept is their mean cost. With fewer than
//! `D + 2` failures, or costs that are all one value (a hand-run penalty),
//! the cost is the constant [`FailureCost::of`] of the costs.

use nalgebra::{DMatrix, DVector};

use super::mixture::FailureCost;

/// λ, the ridge on the slopes (cost units per unit of the model-space
/// box, squared, relative to the residual variance): weak enough to leave a
/// slope that 30 failures spread over the box pin down within 1% of least
/// squares, strong enough to keep `A` invertible when every failure shares a
/// coordinate (all at a bound), which then leaves that slope 0 with a
/// variance of `s²/λ`.
pub const SLOPE_RIDGE: f64 = 1e-2;

/// The failure cost at any policy: the regression above, or a constant.
#[derive(Debug, Clone, PartialEq)]
pub struct FailureCostModel {
    /// `z̄`, the failed trials' mean policy (model space).
    centre: Vec<f64>,
    /// `w`: the intercept, then a slope per parameter.
    weights: Vec<f64>,
    /// `C = s² A⁻¹`; `None` for a constant cost.
    covariance: Option<DMatrix<f64>>,
    /// `s²` (for a constant cost, the costs' sample variance).
    residual_var: f64,
}

impl FailureCostModel {
    /// Fits the failure cost to the failed trials' model-space policies `z`
    /// and costs; `None` when there are none, a cost is not finite, or the
    /// policies are not all of one dimension.
    pub fn fit(z: &[Vec<f64>], costs: &[f64]) -> Option<Self> {
        let constant = FailureCost::of(costs)?;
        let d = z.first().map_or(0, Vec::len);
        if z.len() != costs.len() || z.iter().any(|t| t.len() != d) {
            return None;
        }
        let n = costs.len();
        let centre: Vec<f64> = (0..d)
            .map(|j| z.iter().map(|t| t[j]).sum::<f64>() / n as f64)
            .collect();
        let mut weights = vec![0.0; d + 1];
        weights[0] = constant.mean;
        let flat = Self {
            centre: centre.clone(),
            weights,
            covariance: None,
            residual_var: constant.var,
        };
        if n < d + 2 || costs.iter().all(|&c| c == costs[0]) {
            return Some(flat);
        }
        let phi = DMatrix::from_fn(n, d + 1, |i, j| {
            if j == 0 {
                1.0
            } else {
                z[i][j - 1] - centre[j - 1]
            }
        });
        let mut a = phi.transpose() * &phi;
        for j in 1..=d {
            a[(j, j)] += SLOPE_RIDGE;
        }
        let Some(cholesky) = a.cholesky() else {
            return Some(flat);
        };
        let y = DVector::from_column_slice(costs);
        let w = cholesky.solve(&(phi.transpose() * &y));
        let residual_var = (y - &phi * &w).norm_squared() / (n - d - 1) as f64;
        let fitted = Self {
            centre,
            weights: w.iter().copied().collect(),
            covariance: Some(cholesky.inverse() * residual_var),
            residual_var,
        };
        let finite = fitted.weights.iter().all(|v| v.is_finite()) && residual_var.is_finite();
        Some(if finite { fitted } else { flat })
    }

    /// `w`: the intercept (the failed trials' mean cost), then the slopes in
    /// model space.
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// `s²`: the spread of a failure's cost about the regression.
    pub fn residual_var(&self) -> f64 {
        self.residual_var
    }

    /// The failure cost's mean and variance at `z` (model space).
    pub fn at(&self, z: &[f64]) -> FailureCost {
        self.at_with_gradient(z).0
    }

    /// The failure cost at `z` and the gradients of its mean (`w`'s
    /// slopes) and of its variance (`2 (C φ)` without its intercept row).
    pub fn at_with_gradient(&self, z: &[f64]) -> (FailureCost, Vec<f64>, Vec<f64>) {
        let mut phi = Vec::with_capacity(self.weights.len());
        phi.push(1.0);
        phi.extend(z.iter().zip(&self.centre).map(|(v, c)| v - c));
        let mean = phi.iter().zip(&self.weights).map(|(p, w)| p * w).sum();
        let d_mean = self.weights[1..].to_vec();
        let Some(c) = &self.covariance else {
            let var = self.residual_var;
            return (FailureCost { mean, var }, d_mean, vec![0.0; z.len()]);
        };
        let c_phi = c * DVector::from_column_slice(&phi);
        let var = self.residual_var
            + phi
                .iter()
                .zip(c_phi.iter())
                .map(|(p, q)| p * q)
                .sum::<f64>();
        let d_var = c_phi.iter().skip(1).map(|q| 2.0 * q).collect();
        (FailureCost { mean, var }, d_mean, d_var)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// 30 failures over the unit square whose cost is `2 + 3 z₀ − z₁` plus
    /// uniform noise of std 0.1.
    fn failures(seed: u64) -> (Vec<Vec<f64>>, Vec<f64>) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..30)
            .map(|_| {
                let z = vec![rng.gen::<f64>(), rng.gen::<f64>()];
                let noise = 0.1 * 12f64.sqrt() * (rng.gen::<f64>() - 0.5);
                let cost = 2.0 + 3.0 * z[0] - z[1] + noise;
                (z, cost)
            })
            .unzip()
    }

    /// The weights against the same ridge solved another way (least squares
    /// of the augmented system `[Φ; √λ I'] w ≈ [y; 0]` by QR), the variance
    /// against `s² (1 + φᵀ A⁻¹ φ)` with `A` inverted by LU, and the
    /// gradients against central differences.
    #[test]
    fn the_regression_matches_an_augmented_least_squares_and_its_gradients_check() {
        let (z, y) = failures(7);
        let model = FailureCostModel::fit(&z, &y).expect("fits");
        let (n, d) = (z.len(), 2);
        let centre = [
            z.iter().map(|t| t[0]).sum::<f64>() / n as f64,
            z.iter().map(|t| t[1]).sum::<f64>() / n as f64,
        ];
        let mut augmented = DMatrix::zeros(n + d, d + 1);
        let mut target = DVector::zeros(n + d);
        for (i, (t, c)) in z.iter().zip(&y).enumerate() {
            augmented[(i, 0)] = 1.0;
            augmented[(i, 1)] = t[0] - centre[0];
            augmented[(i, 2)] = t[1] - centre[1];
            target[i] = *c;
        }
        for j in 0..d {
            augmented[(n + j, j + 1)] = SLOPE_RIDGE.sqrt();
        }
        let qr = augmented.clone().qr();
        let w = qr
            .r()
            .solve_upper_triangular(&(qr.q().transpose() * &target))
            .expect("full rank");
        for (got, want) in model.weights().iter().zip(w.iter()) {
            assert!((got - want).abs() <= 1e-10, "{got} vs {want}");
        }
        // The slopes the data pin down are about the true ones.
        assert!(
            (model.weights()[1] - 3.0).abs() < 0.25,
            "{:?}",
            model.weights()
        );
        assert!(
            (model.weights()[2] + 1.0).abs() < 0.25,
            "{:?}",
            model.weights()
        );
        let phi = augmented.rows(0, n).into_owned();
        let residual = target.rows(0, n) - &phi * &w;
        let s2 = residual.norm_squared() / (n - d - 1) as f64;
        let mut a = phi.transpose() * &phi;
        a[(1, 1)] += SLOPE_RIDGE;
        a[(2, 2)] += SLOPE_RIDGE;
        let a_inv = a.lu().try_inverse().expect("invertible");
        let h = 1e-6;
        for at in [[0.1, 0.9], [0.5, 0.5], [0.95, 0.05], [1.4, -0.3]] {
            let f = DVector::from_column_slice(&[1.0, at[0] - centre[0], at[1] - centre[1]]);
            let var = s2 * (1.0 + (f.transpose() * &a_inv * &f)[(0, 0)]);
            let (cost, d_mean, d_var) = model.at_with_gradient(&at);
            assert!(
                (cost.var - var).abs() <= 1e-12 * var,
                "{} vs {var}",
                cost.var
            );
            assert!((cost.mean - (f.transpose() * &w)[(0, 0)]).abs() <= 1e-10);
            for j in 0..d {
                let (mut up, mut down) = (at, at);
                up[j] += h;
                down[j] -= h;
                let (u, l) = (model.at(&up), model.at(&down));
                let fd = [(u.mean - l.mean) / (2.0 * h), (u.var - l.var) / (2.0 * h)];
                assert!(
                    (d_mean[j] - fd[0]).abs() <= 1e-7,
                    "{} vs {}",
                    d_mean[j],
                    fd[0]
                );
                assert!(
                    (d_var[j] - fd[1]).abs() <= 1e-7,
                    "{} vs {}",
                    d_var[j],
                    fd[1]
                );
            }
        }
    }

    /// Too few failures for a slope each, or one cost for all of them (a
    /// penalty), give the constant cost of their sample moments; no
    /// failure gives none.
    #[test]
    fn too_few_or_equal_costs_give_the_constant_cost() {
        let (z, y) = failures(3);
        for k in [1, 2, 3] {
            let model = FailureCostModel::fit(&z[..k], &y[..k]).expect("fits");
            let constant = FailureCost::of(&y[..k]).expect("moments");
            assert_eq!(model.at(&[0.9, 0.1]), constant);
            assert_eq!(model.at_with_gradient(&[0.2, 0.3]).1, vec![0.0, 0.0]);
        }
        let penalty = vec![3.0; z.len()];
        let model = FailureCostModel::fit(&z, &penalty).expect("fits");
        assert_eq!(
            model.at(&[0.3, 0.7]),
            FailureCost {
                mean: 3.0,
                var: 0.0
            }
        );
        assert_eq!(FailureCostModel::fit(&[], &[]), None);
        assert_eq!(FailureCostModel::fit(&z[..2], &[1.0, f64::NAN]), None);
    }

    /// All failures at one bound of a coordinate leave that slope 0, its
    /// variance growing as `s²/λ` away from the bound, and the other slope
    /// fitted.
    #[test]
    fn a_coordinate_every_failure_shares_gets_no_slope() {
        let (mut z, y) = failures(5);
        z.iter_mut().for_each(|t| t[1] = 1.0);
        let model = FailureCostModel::fit(&z, &y).expect("fits");
        assert_eq!(model.weights()[2], 0.0);
        let on = model.at(&[0.5, 1.0]);
        let off = model.at(&[0.5, 0.0]);
        let grown = (off.var - on.var) * SLOPE_RIDGE / model.residual_var;
        assert!((grown - 1.0).abs() < 1e-9, "{grown}");
    }
}
