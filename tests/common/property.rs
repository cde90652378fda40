//! The property-test harness shared by the integration tests and the GP's
//! unit tests: a fixed-seed proptest runner that reports the worst measured
//! value, the well-posed random data sets, and central finite differences.

use std::cell::Cell;

use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed, TestRunner};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// Runs `property` on `cases` values of `strategy` from a fixed seed, with
/// no failure files, and returns the largest of the values it measured.
/// Panics with the minimal failing input if a case fails.
pub fn check<S>(
    cases: u32,
    strategy: S,
    property: impl Fn(S::Value) -> Result<f64, TestCaseError>,
) -> f64
where
    S: Strategy,
    S::Value: std::fmt::Debug,
{
    let config = Config {
        cases,
        failure_persistence: None,
        rng_seed: RngSeed::Fixed(0x5eed_0010),
        ..Config::default()
    };
    let worst = Cell::new(0.0_f64);
    let outcome = TestRunner::new(config).run(&strategy, |value| {
        let measured = property(value)?;
        worst.set(worst.get().max(measured));
        Ok(())
    });
    if let Err(e) = outcome {
        panic!("{e}");
    }
    worst.get()
}

/// `n` points in `[0, 1]^d` at least `0.25 n^{−1/d}` apart (a quarter of
/// the spacing of a regular grid, so rejection sampling always finishes),
/// and costs `Σ_d [sin(3 z_d + φ_d) + ½ z_d²]` plus noise of standard
/// deviation `0.05 e^{1.5 z_0}` (0.05 to 0.22: heteroscedastic).
pub fn dataset(seed: u64, n: usize, d: usize) -> (Vec<Vec<f64>>, Vec<f64>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let min_dist = 0.25 * (n as f64).powf(-1.0 / d as f64);
    let mut x: Vec<Vec<f64>> = Vec::with_capacity(n);
    while x.len() < n {
        let z: Vec<f64> = (0..d).map(|_| rng.gen::<f64>()).collect();
        let far = x.iter().all(|p| {
            let r2: f64 = p.iter().zip(&z).map(|(a, b)| (a - b) * (a - b)).sum();
            r2.sqrt() >= min_dist
        });
        if far {
            x.push(z);
        }
    }
    let phase: Vec<f64> = (0..d).map(|_| 6.0 * rng.gen::<f64>()).collect();
    let y = x
        .iter()
        .map(|z| {
            let smooth: f64 = z
                .iter()
                .zip(&phase)
                .map(|(v, p)| (3.0 * v + p).sin() + 0.5 * v * v)
                .sum();
            let noise: f64 = rng.sample(StandardNormal);
            smooth + 0.05 * (1.5 * z[0]).exp() * noise
        })
        .collect();
    (x, y)
}

/// A data set's shape and seed: N in 5..=30, D in 1..=3.
pub fn shape() -> impl Strategy<Value = (usize, usize, u64)> {
    (5usize..=30, 1usize..=3, any::<u64>())
}

/// The finite-difference step in every log parameter.
pub const FD_STEP: f64 = 1e-5;
/// The allowed `|analytic − central| / max(|analytic|, scale)`.
pub const FD_REL: f64 = 1e-5;

/// Central differences of `f` at `p`, step [`FD_STEP`] in every coordinate.
pub fn central_differences(f: impl Fn(&[f64]) -> f64, p: &[f64]) -> Vec<f64> {
    (0..p.len())
        .map(|i| {
            let mut up = p.to_vec();
            let mut down = p.to_vec();
            up[i] += FD_STEP;
            down[i] -= FD_STEP;
            (f(&up) - f(&down)) / (2.0 * FD_STEP)
        })
        .collect()
}

/// The worst `|g_i − fd_i| / max(|g_i|, scale)` with
/// `scale = 1e-3 max(‖g‖∞, 1)`: a component near zero is held to a
/// thousandth of the largest one (or of one nat), not to itself.
pub fn worst_relative_error(analytic: &[f64], fd: &[f64]) -> f64 {
    let scale = 1e-3 * analytic.iter().fold(1.0_f64, |m, g| m.max(g.abs()));
    analytic
        .iter()
        .zip(fd)
        .map(|(g, f)| (g - f).abs() / g.abs().max(scale))
        .fold(0.0, f64::max)
}
