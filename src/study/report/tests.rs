//! `bootstrap_mean` against the percentile bootstrap redone here: the same
//! resampling, exactly, and an independent one with another generator and
//! ten times the resamples, to a few percent of the interval's width.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{bootstrap_mean, BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED};

/// The documented resampling: `BOOTSTRAP_RESAMPLES` means of `n` draws
/// with replacement from ChaCha8(`BOOTSTRAP_SEED`), the 2.5% point the
/// 50th smallest of 2000 (index 50) and the 97.5% point index 1949.
fn same_bootstrap(v: &[f64]) -> (f64, f64) {
    let n = v.len();
    let mut rng = ChaCha8Rng::seed_from_u64(BOOTSTRAP_SEED);
    let mut means: Vec<f64> = (0..BOOTSTRAP_RESAMPLES)
        .map(|_| {
            let mut s = 0.0;
            for _ in 0..n {
                s += v[rng.gen_range(0..n)];
            }
            s / n as f64
        })
        .collect();
    means.sort_by(f64::total_cmp);
    assert_eq!(BOOTSTRAP_RESAMPLES, 2000);
    (means[50], means[1949])
}

/// An independent percentile bootstrap: a 64-bit LCG (Knuth's MMIX
/// constants), 20000 resamples, the empirical 2.5% and 97.5% quantiles.
fn other_bootstrap(v: &[f64]) -> (f64, f64) {
    let n = v.len() as u64;
    let mut state: u64 = 0x2545_f491_4f6c_dd1d;
    let mut next = || {
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        // The high bits, reduced by multiplication (no modulo bias worth
        // mentioning for n ≤ 100).
        (((state >> 32) * n) >> 32) as usize
    };
    let b = 20_000;
    let mut means: Vec<f64> = (0..b)
        .map(|_| (0..n).map(|_| v[next()]).sum::<f64>() / n as f64)
        .collect();
    means.sort_by(f64::total_cmp);
    (means[b / 40], means[b - b / 40 - 1])
}

fn sample(seed: u64, n: usize) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    // Skewed, like regrets: mostly small, a few large.
    (0..n)
        .map(|_| {
            let u: f64 = rng.gen();
            0.01 * u + if rng.gen::<f64>() < 0.2 { 0.5 * u } else { 0.0 }
        })
        .collect()
}

#[test]
fn bootstrap_mean_is_the_mean_with_a_percentile_interval() {
    for (seed, n) in [(1, 2), (2, 5), (3, 12), (4, 40), (5, 100)] {
        let v = sample(seed, n);
        let (mean, lo, hi) = bootstrap_mean(&v);
        let hand = v.iter().sum::<f64>() / n as f64;
        assert_eq!(mean, hand, "n = {n}");
        let (same_lo, same_hi) = same_bootstrap(&v);
        assert_eq!((lo, hi), (same_lo, same_hi), "n = {n}: the same resampling");
        let (o_lo, o_hi) = other_bootstrap(&v);
        let width = hi - lo;
        println!(
            "n = {n}: mean {mean:.5} [{lo:.5}, {hi:.5}]; independent [{o_lo:.5}, {o_hi:.5}] ({:.1}% and {:.1}% of the width)",
            100.0 * (lo - o_lo).abs() / width,
            100.0 * (hi - o_hi).abs() / width
        );
        assert!(lo <= mean && mean <= hi);
        if n >= 12 {
            // Monte Carlo error of a 2.5% quantile from 2000 resamples is
            // about 1.5% of the width; 6% is four of those.
            assert!(
                (lo - o_lo).abs() <= 0.06 * width,
                "n = {n}: lo {lo} vs {o_lo}"
            );
            assert!(
                (hi - o_hi).abs() <= 0.06 * width,
                "n = {n}: hi {hi} vs {o_hi}"
            );
        }
    }
    // A single value, or equal values: a zero-width interval at the value.
    assert_eq!(bootstrap_mean(&[0.25]), (0.25, 0.25, 0.25));
    assert_eq!(bootstrap_mean(&[0.5; 9]), (0.5, 0.5, 0.5));
    let (m, lo, hi) = bootstrap_mean(&[]);
    assert!(m.is_nan() && lo.is_nan() && hi.is_nan());
}
