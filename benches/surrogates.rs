//! Surrogate speed: the squared-exponential kernel matrix (eq. 2) at N = 20,
//! 45, 100 (D = 3); the VHGP bound F (eq. 7) with its gradient at those
//! sizes and at N = 133 and 300 (issue #19's larger data); a full VHGP fit
//! (10 random restarts plus the GP start) and a full homoscedastic GP fit
//! (10 restarts) at N = 45, D = 3 on Hartmann-3 with input-dependent
//! noise.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use vbo::objective::Hartmann3;
use vbo::surrogate::fit::{FitSettings, BASE_JITTER};
use vbo::surrogate::gp::Gp;
use vbo::surrogate::kernel::SquaredExponential;
use vbo::surrogate::vhgp::{self, Layout, Vhgp};

/// N noisy Hartmann-3 trials (the objective's input-dependent noise),
/// standardized.
fn data(n: usize, seed: u64) -> (Vec<Vec<f64>>, Vec<f64>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let x: Vec<Vec<f64>> = (0..n)
        .map(|_| (0..3).map(|_| rng.gen::<f64>()).collect())
        .collect();
    let y: Vec<f64> = x
        .iter()
        .map(|t| Hartmann3::mean(t) + Hartmann3::std(t) * rng.sample::<f64, _>(StandardNormal))
        .collect();
    let mean = y.iter().sum::<f64>() / n as f64;
    let std = (y.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt();
    (x, y.iter().map(|v| (v - mean) / std).collect())
}

fn benches(c: &mut Criterion) {
    let kernel = SquaredExponential::new(1.0, vec![0.3, 0.3, 0.3]).expect("valid kernel");
    let mut gram = c.benchmark_group("kernel_matrix_d3");
    for n in [20, 45, 100] {
        let (x, _) = data(n, 1);
        gram.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| kernel.gram(&x))
        });
    }
    gram.finish();

    let mut group = c.benchmark_group("vhgp_bound_and_gradient_d3");
    for n in [20, 45, 100, 133, 300] {
        let (x, y) = data(n, 1);
        let layout = Layout { n, d: 3 };
        let mut p = vec![0.5_f64.ln(); n];
        p.extend([0.0, -1.5, -1.5, -1.5, -1.0, -1.0, -1.0, -1.0, -2.0]);
        assert_eq!(p.len(), layout.len());
        group.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| vhgp::bound(&x, &y, &p, BASE_JITTER).expect("factorizes"))
        });
    }
    group.finish();

    let (x, y) = data(45, 2);
    let mut fit = c.benchmark_group("vhgp_fit");
    fit.sample_size(10);
    fit.bench_function("n45_d3_hartmann3_10_restarts", |b| {
        b.iter(|| {
            let mut rng = ChaCha8Rng::seed_from_u64(3);
            Vhgp::fit(&x, &y, &FitSettings::default(), &mut rng).expect("fits")
        })
    });
    fit.finish();

    let mut gp = c.benchmark_group("gp_fit");
    gp.sample_size(10);
    gp.bench_function("n45_d3_hartmann3_10_restarts", |b| {
        b.iter(|| {
            let mut rng = ChaCha8Rng::seed_from_u64(3);
            Gp::fit(&x, &y, &FitSettings::default(), &mut rng).expect("fits")
        })
    });
    gp.finish();
}

criterion_group!(surrogates, benches);
criterion_main!(surrogates);
