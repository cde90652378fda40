//! The VHGP bound F (eq. 7) as the library computes it (B-form, no K_g⁻¹)
//! against a dense computation straight from the definitions: μ and Σ built
//! explicitly, `log N(y | 0, K_f + R)` from an explicit inverse and
//! determinant, `−¼ tr Σ`, and the Gaussian KL term by term.

use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vbo::surrogate::fit::BASE_JITTER;
use vbo::surrogate::vhgp::{self, Layout};

mod common;
use common::dense::gram;

fn dense_bound(x: &[Vec<f64>], y: &[f64], p: &[f64], jitter: f64) -> f64 {
    let n = x.len();
    let d = x[0].len();
    let lambda = DVector::from_iterator(n, p[..n].iter().map(|v| v.exp()));
    let kf = gram(
        p[n].exp(),
        &p[n + 1..n + 1 + d]
            .iter()
            .map(|v| v.exp())
            .collect::<Vec<_>>(),
        x,
        jitter,
    );
    let g0 = n + 1 + d;
    let kg = gram(
        p[g0].exp(),
        &p[g0 + 1..g0 + 1 + d]
            .iter()
            .map(|v| v.exp())
            .collect::<Vec<_>>(),
        x,
        jitter,
    );
    let mu0 = p[g0 + 1 + d];

    let kg_inv = kg
        .clone()
        .try_inverse()
        .expect("K_g invertible in this test");
    let sigma = (&kg_inv + DMatrix::from_diagonal(&lambda))
        .try_inverse()
        .expect("Σ⁻¹ invertible");
    let ones = DVector::from_element(n, 1.0);
    let mu = &kg * (&lambda - &ones * 0.5) + &ones * mu0;
    let r = DVector::from_fn(n, |i, _| (mu[i] - sigma[(i, i)] / 2.0).exp());
    let a = &kf + DMatrix::from_diagonal(&r);
    let yv = DVector::from_column_slice(y);
    let a_inv = a.clone().try_inverse().expect("K_f + R invertible");
    let log_n = -0.5 * yv.dot(&(&a_inv * &yv))
        - 0.5 * a.determinant().ln()
        - 0.5 * n as f64 * (2.0 * std::f64::consts::PI).ln();
    let dm = &mu - &ones * mu0;
    let kl = 0.5
        * ((&kg_inv * &sigma).trace() + dm.dot(&(&kg_inv * &dm)) - n as f64
            + kg.determinant().ln()
            - sigma.determinant().ln());
    log_n - 0.25 * sigma.trace() - kl
}

#[test]
fn bound_equals_a_dense_computation_from_the_definitions() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut worst = 0.0_f64;
    for trial in 0..40 {
        let d = if trial % 2 == 0 { 1 } else { 3 };
        let n = 6 + trial % 5;
        let x: Vec<Vec<f64>> = (0..n)
            .map(|_| (0..d).map(|_| rng.gen::<f64>()).collect())
            .collect();
        let y: Vec<f64> = x
            .iter()
            .map(|xi| (5.0 * xi[0]).cos() + 0.2 * rng.gen::<f64>())
            .collect();
        let layout = Layout { n, d };
        let mut p: Vec<f64> = (0..n).map(|_| rng.gen_range(-2.0..1.5)).collect();
        p.push(rng.gen_range(-1.0..1.0));
        p.extend((0..d).map(|_| rng.gen_range(0.15_f64.ln()..0.6_f64.ln())));
        p.push(rng.gen_range(-2.0..1.0));
        p.extend((0..d).map(|_| rng.gen_range(0.1_f64.ln()..0.3_f64.ln())));
        p.push(rng.gen_range(-3.0..0.0));
        assert_eq!(p.len(), layout.len());

        let fast = vhgp::bound(&x, &y, &p, BASE_JITTER)
            .expect("factorizes")
            .value;
        let dense = dense_bound(&x, &y, &p, BASE_JITTER);
        let rel = (fast - dense).abs() / dense.abs().max(1.0);
        worst = worst.max(rel);
        assert!(
            rel <= 1e-8,
            "trial {trial}: bound {fast} vs dense {dense} (rel {rel:e})"
        );
    }
    println!("worst relative difference: {worst:e}");
}
