//! SLSQP speed: one run on a 50-dimensional smooth problem, and the
//! 25-start multistart on a 3-D one (the acquisition's setting).

use criterion::{criterion_group, criterion_main, Criterion};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use vbo::optim::{multistart, Slsqp};

/// A smooth, ill-conditioned quadratic-plus-quartic bowl in 50 dimensions.
fn bowl(x: &[f64], g: &mut [f64]) -> f64 {
    let mut f = 0.0;
    for (i, (xi, gi)) in x.iter().zip(g.iter_mut()).enumerate() {
        let w = 1.0 + i as f64 / 10.0;
        let d = xi - 0.3;
        f += w * d * d + d.powi(4);
        *gi = 2.0 * w * d + 4.0 * d.powi(3);
    }
    f
}

/// A multimodal 3-D function (sum of cosines over a bowl).
fn wavy(x: &[f64], g: &mut [f64]) -> f64 {
    let mut f = 0.0;
    for (xi, gi) in x.iter().zip(g.iter_mut()) {
        f += xi * xi - (5.0 * xi).cos();
        *gi = 2.0 * xi + 5.0 * (5.0 * xi).sin();
    }
    f
}

fn benches(c: &mut Criterion) {
    let p50 = Slsqp::new(vec![-2.0; 50], vec![2.0; 50]).expect("valid box");
    c.bench_function("slsqp_50d", |b| {
        b.iter(|| p50.minimize(bowl, &[1.5; 50]).expect("converges"))
    });
    let p3 = Slsqp::new(vec![-2.0; 3], vec![2.0; 3]).expect("valid box");
    c.bench_function("multistart_25_3d", |b| {
        b.iter(|| {
            let mut rng = ChaCha8Rng::seed_from_u64(7);
            multistart(&p3, wavy, &[], 25, &mut rng).expect("converges")
        })
    });
}

criterion_group!(optim, benches);
criterion_main!(optim);
