//! The VHGP bound F (eq. 7) as the library computes it (B-form, no K_g⁻¹)
//! against a dense computation straight from the definitions: μ and Σ built
//! explicitly, `log N(y | 0, K_f + R)` from an explicit inverse and
//! determinant, `−¼ tr Σ`, and the Gaussian KL term by term.

use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vbo::surrogate::fit::BASE_JITTER;
use vbo::surrogate::kernel::SquaredExponential;
use vbo::surrogate::prior::Priors;
use vbo::surrogate::vhgp::{self, Layout, Vhgp};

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

/// Where F is finite but its gradient is not, the bound is refused: the fit
/// treats the point as a rejected step instead of handing SLSQP an infinite
/// gradient. Here Λ = 10¹⁶⁰ and σ_g² = 10⁻³⁰⁴ without jitter: βᵀ K_g β is
/// about 10¹⁷, but the −½ β βᵀ term of ∂F/∂K_g overflows.
#[test]
fn a_finite_bound_with_an_overflowing_gradient_is_refused() {
    let x = vec![vec![0.1], vec![0.5], vec![0.9]];
    let y = [0.3, -0.2, 0.4];
    let kf = SquaredExponential::new(1.0, vec![0.3]).expect("a kernel");
    let kg = SquaredExponential::new(1e-304, vec![0.3]).expect("a kernel");
    let lambda = vec![1e160; 3];
    let model = Vhgp::from_parts(
        &x,
        &y,
        kf.clone(),
        kg.clone(),
        -2.0,
        lambda.clone(),
        0.0,
        Priors::None,
    )
    .expect("F is evaluated");
    assert!(model.bound().is_finite(), "F = {}", model.bound());
    let p = Layout { n: 3, d: 1 }.pack(&lambda, &kf, &kg, -2.0);
    assert!(vhgp::bound(&x, &y, &p, 0.0).is_none());
}
