//! Dense references written out from the definitions (eq. 1's kernel, a
//! Gaussian log density from an explicit inverse and an LU determinant, no
//! Cholesky), shared by the integration tests and the GP's unit tests.

use nalgebra::{DMatrix, DVector};

pub const LN_2PI: f64 = 1.837_877_066_409_345_5;

/// `log N(v | m, s²)` written out.
pub fn log_normal(v: f64, m: f64, s: f64) -> f64 {
    -(v - m) * (v - m) / (2.0 * s * s) - s.ln() - 0.5 * LN_2PI
}

/// Eq. 1 again.
pub fn se(variance: f64, ls: &[f64], a: &[f64], b: &[f64]) -> f64 {
    let r2: f64 = a
        .iter()
        .zip(b)
        .zip(ls)
        .map(|((a, b), l)| ((a - b) / l).powi(2))
        .sum();
    variance * (-0.5 * r2).exp()
}

pub fn gram(variance: f64, ls: &[f64], x: &[Vec<f64>], diagonal: f64) -> DMatrix<f64> {
    let n = x.len();
    DMatrix::from_fn(n, n, |i, j| {
        se(variance, ls, &x[i], &x[j]) + if i == j { diagonal } else { 0.0 }
    })
}

/// `log N(y; 0, A)` from `A⁻¹` and `det A` (LU), no Cholesky.
pub fn dense_log_density(a: &DMatrix<f64>, y: &[f64]) -> f64 {
    let yv = DVector::from_column_slice(y);
    let a_inv = a.clone().try_inverse().expect("invertible");
    -0.5 * yv.dot(&(&a_inv * &yv)) - 0.5 * a.determinant().ln() - 0.5 * y.len() as f64 * LN_2PI
}

/// The GP evidence at `p = (log σ_f², log ℓ, log σ_n²)`.
pub fn dense_evidence(x: &[Vec<f64>], y: &[f64], p: &[f64], jitter: f64) -> f64 {
    let d = x[0].len();
    let ls: Vec<f64> = p[1..=d].iter().map(|v| v.exp()).collect();
    dense_log_density(&gram(p[0].exp(), &ls, x, p[d + 1].exp() + jitter), y)
}
