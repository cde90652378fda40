//! VHGP fit time vs N (STUDY.md, "Fit time vs N"): a whole `Vhgp::fit`
//! (10 random restarts plus the GP start, eq. 18) on the heteroscedastic
//! data of `.ci/hetero-data` (noise std growing 20× along x₁, a sharp dip
//! in the mean) at N = 20, 45, 100, 133 for D = 1 and 3. The larger N of
//! the table (200-500) are whole-process `vbo fit` runs under
//! `/usr/bin/time -v`, since one fit there takes longer than a criterion
//! sample should.
//!
//! `fit_warm_*`: one fit to the first N trials from the GP start (`cold`)
//! and from the record of a fit to the first N − 1 (`warm`, `[surrogate]
//! warm_start`, issue #19), through `Model::fit_from` as a run fits.
//!
//! `fit_screened_*`: the same fit with every restart's screening run in
//! full and capped at 30 and 50 bound evaluations (`[surrogate]
//! screening_evals`, STUDY.md, "The fast fit"), and capped at 30 with
//! SLSQP seeing `log λ_i / 0.1` (`[surrogate] lambda_scale`).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use vbo::surrogate::fit::FitSettings;
use vbo::surrogate::model::{Model, SurrogateKind, WarmStart};
use vbo::surrogate::vhgp::Vhgp;

/// The data of `.ci/hetero-data N D` (the same minstd stream and formula),
/// standardized as a run would.
fn data(n: usize, d: usize) -> (Vec<Vec<f64>>, Vec<f64>) {
    let mut s: u64 = 1;
    let mut next = move || {
        s = (s * 48_271) % 2_147_483_647;
        s as f64 / 2_147_483_647.0
    };
    let tau = std::f64::consts::TAU;
    let mut x = Vec::with_capacity(n);
    let mut y = Vec::with_capacity(n);
    for _ in 0..n {
        let xi: Vec<f64> = (0..d).map(|_| next()).collect();
        let trend: f64 = xi
            .iter()
            .enumerate()
            .map(|(k, v)| (tau * v).sin() / (k + 1) as f64)
            .sum();
        let dip = -3.0 * (-((xi[0] - 0.6) / 0.03).powi(2)).exp();
        let (u1, u2) = (next(), next());
        let z = (-2.0 * u1.ln()).sqrt() * (tau * u2).cos();
        y.push(trend + dip + 0.05 * 20f64.powf(xi[0]) * z);
        x.push(xi);
    }
    let mean = y.iter().sum::<f64>() / n as f64;
    let std = (y.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt();
    (x, y.iter().map(|v| (v - mean) / std).collect())
}

fn benches(c: &mut Criterion) {
    for d in [1, 3] {
        let mut group = c.benchmark_group(format!("vhgp_fit_hetero_d{d}"));
        group.sample_size(10);
        for n in [20, 45, 100, 133] {
            let (x, y) = data(n, d);
            group.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
                b.iter(|| {
                    let mut rng = ChaCha8Rng::seed_from_u64(0);
                    Vhgp::fit(&x, &y, &FitSettings::default(), &mut rng).expect("fits")
                })
            });
        }
        group.finish();
    }
}

fn model_fit(x: &[Vec<f64>], y: &[f64], warm: Option<&WarmStart>) -> Model {
    let d = x[0].len();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    Model::fit_from(
        warm,
        SurrogateKind::Vhgp,
        (1..=d).map(|k| format!("x{k}")).collect(),
        &vec![(0.0, 1.0); d],
        Vec::new(),
        x,
        y,
        &FitSettings::default(),
        &mut rng,
    )
    .expect("fits")
}

fn warm_benches(c: &mut Criterion) {
    for (d, n) in [(3, 45), (1, 100)] {
        let (x, y) = data(n, d);
        let record = model_fit(&x[..n - 1], &y[..n - 1], None).warm_start(n - 1);
        let mut group = c.benchmark_group(format!("fit_warm_d{d}_n{n}"));
        group.sample_size(10);
        group.bench_function("cold", |b| b.iter(|| model_fit(&x, &y, None)));
        group.bench_function("warm", |b| b.iter(|| model_fit(&x, &y, Some(&record))));
        group.finish();
    }
}

fn screened_benches(c: &mut Criterion) {
    for (d, n) in [(3, 45), (1, 133)] {
        let (x, y) = data(n, d);
        let mut group = c.benchmark_group(format!("fit_screened_d{d}_n{n}"));
        group.sample_size(10);
        for (name, cap, lambda_scale) in [
            ("full", None, 1.0),
            ("cap30", Some(30), 1.0),
            ("cap50", Some(50), 1.0),
            ("cap30_lambda_scale0.1", Some(30), 0.1),
        ] {
            let settings = FitSettings {
                screening_max_evals: cap.unwrap_or(FitSettings::default().screening_max_evals),
                lambda_scale,
                ..FitSettings::default()
            };
            group.bench_function(name, |b| {
                b.iter(|| {
                    let mut rng = ChaCha8Rng::seed_from_u64(0);
                    Vhgp::fit(&x, &y, &settings, &mut rng).expect("fits")
                })
            });
        }
        group.finish();
    }
}

criterion_group!(fit_scaling, benches, warm_benches, screened_benches);
criterion_main!(fit_scaling);
