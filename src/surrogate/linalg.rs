//! The inverse of a symmetric positive definite matrix from its Cholesky
//! factor, `A⁻¹ = L⁻ᵀ L⁻¹`, for the gradients of the GP evidence and the
//! VHGP bound (eq. 7), which need every entry of `(K_f + R)⁻¹` and `B⁻¹`.
//!
//! nalgebra's `Cholesky::inverse` solves against the identity, which costs
//! about three times the flops of the triangular route here (N³/3 in
//! all), and the bound evaluates two of these per call.

use nalgebra::{linalg::Cholesky, DMatrix, Dyn};

/// `A⁻¹` from the Cholesky factorization of `A`.
pub(crate) fn spd_inverse(chol: &Cholesky<f64, Dyn>) -> DMatrix<f64> {
    let l = chol.l_dirty();
    let n = l.nrows();
    let ls = l.as_slice();
    // X = L⁻¹ (lower triangular, column-major): column j solves L x = e_j
    // by forward substitution, reading L one contiguous column at a time.
    let inv_diag: Vec<f64> = (0..n).map(|k| 1.0 / ls[k * n + k]).collect();
    let mut x = vec![0.0; n * n];
    for j in 0..n {
        let col = &mut x[j * n..(j + 1) * n];
        col[j] = 1.0;
        for k in j..n {
            let xk = col[k] * inv_diag[k];
            col[k] = xk;
            let lk = &ls[k * n + k + 1..(k + 1) * n];
            for (c, l) in col[k + 1..].iter_mut().zip(lk) {
                *c -= xk * l;
            }
        }
    }
    // A⁻¹_ij = Σ_k X_ki X_kj over k ≥ max(i, j): a dot product of two
    // contiguous column tails.
    let mut inv = DMatrix::zeros(n, n);
    for j in 0..n {
        let xj = &x[j * n + j..(j + 1) * n];
        for i in 0..=j {
            let xi = &x[i * n + j..(i + 1) * n];
            let v = dot(xi, xj);
            inv[(i, j)] = v;
            inv[(j, i)] = v;
        }
    }
    inv
}

/// `a·b` with four independent accumulators, so the sum vectorizes.
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0; 4];
    let (ca, ra) = a.split_at(a.len() - a.len() % 4);
    let (cb, rb) = b.split_at(ca.len());
    for (x, y) in ca.chunks_exact(4).zip(cb.chunks_exact(4)) {
        for k in 0..4 {
            acc[k] += x[k] * y[k];
        }
    }
    let tail: f64 = ra.iter().zip(rb).map(|(x, y)| x * y).sum();
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Every order from 1 to 40 and a few larger ones (every remainder of
    /// the dot's chunks of four): the inverse that nalgebra computes by
    /// solving against the identity, to 1e-12 of its largest entry, and
    /// `A A⁻¹ = I` to 1e-10, for random SPD matrices `G Gᵀ + n I`.
    #[test]
    fn the_inverse_matches_a_solve_against_the_identity() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for n in (1..=40).chain([63, 64, 65, 133]) {
            let g = DMatrix::from_fn(n, n, |_, _| rng.gen::<f64>() - 0.5);
            let a = &g * g.transpose() + DMatrix::identity(n, n) * n as f64;
            let chol = Cholesky::new(a.clone()).expect("SPD");
            let inverse = spd_inverse(&chol);
            let reference = chol.inverse();
            let scale = reference.amax();
            for (f, r) in inverse.iter().zip(reference.iter()) {
                assert!((f - r).abs() <= 1e-12 * scale, "n = {n}: {f} vs {r}");
            }
            assert_eq!(inverse, inverse.transpose(), "n = {n}: symmetric");
            let identity = &a * &inverse;
            assert!(
                (identity - DMatrix::identity(n, n)).amax() <= 1e-10,
                "n = {n}"
            );
        }
    }
}
