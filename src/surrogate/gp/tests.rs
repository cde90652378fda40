//! The GP's log marginal likelihood (eq. 2-4 with the priors of eq. 18)
//! against computations written out here: a dense log-normal density from
//! an explicit inverse and an LU determinant (the library uses a Cholesky
//! factor), and its analytic gradient against central finite differences,
//! both as a property over random data sets and at fixed random settings.

#[path = "../../../tests/common/mod.rs"]
mod common;

/// The evidence against `log N(y; 0, K + σ_n² I)` computed densely, and the
/// saved-model path (`Gp::from_parts`) against the same, with and without
/// the hand-written priors.
mod dense {

    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use crate::surrogate::fit::BASE_JITTER;
    use crate::surrogate::gp::{self, Gp};
    use crate::surrogate::kernel::SquaredExponential;
    use crate::surrogate::prior::{HyperPriors, Priors};

    use super::common::dense::{dense_evidence, log_normal};

    fn data(rng: &mut ChaCha8Rng, n: usize, d: usize) -> (Vec<Vec<f64>>, Vec<f64>) {
        let x: Vec<Vec<f64>> = (0..n)
            .map(|_| (0..d).map(|_| rng.gen::<f64>()).collect())
            .collect();
        let y = x
            .iter()
            .map(|xi| (4.0 * xi[0]).sin() + 0.3 * rng.gen::<f64>() - 0.15)
            .collect();
        (x, y)
    }

    #[test]
    fn gp_evidence_equals_a_dense_log_normal_density() {
        let mut rng = ChaCha8Rng::seed_from_u64(21);
        let mut worst = 0.0_f64;
        for trial in 0..40 {
            let d = 1 + trial % 3;
            let n = 4 + trial % 9;
            let (x, y) = data(&mut rng, n, d);
            let mut p = vec![rng.gen_range(-1.5..1.5)];
            p.extend((0..d).map(|_| rng.gen_range(0.1_f64.ln()..1.5_f64.ln())));
            p.push(rng.gen_range(-5.0..0.5));
            let jitter = if trial % 4 == 0 { 1e-4 } else { BASE_JITTER };
            let fast = gp::log_marginal_likelihood(&x, &y, &p, jitter)
                .expect("factorizes")
                .value;
            let dense = dense_evidence(&x, &y, &p, jitter);
            let rel = (fast - dense).abs() / dense.abs().max(1.0);
            worst = worst.max(rel);
            assert!(rel <= 1e-9, "trial {trial}: {fast} vs dense {dense}");
            // The saved-model path: from natural values, with and without priors.
            let kernel = SquaredExponential::from_log(p[0], &p[1..=d]).expect("kernel");
            let built = Gp::from_parts(&x, &y, kernel, p[d + 1].exp(), jitter, Priors::default())
                .expect("builds");
            assert!((built.evidence() - dense).abs() <= 1e-9 * dense.abs().max(1.0));
            let h = HyperPriors::default();
            let priors = log_normal(p[0], h.kf_variance.mean, h.kf_variance.std)
                + p[1..=d]
                    .iter()
                    .map(|&v| log_normal(v, h.kf_lengthscale.mean, h.kf_lengthscale.std))
                    .sum::<f64>()
                + log_normal(p[d + 1], h.noise_level.mean, h.noise_level.std);
            assert!(
                (built.evidence_with_priors() - (dense + priors)).abs()
                    <= 1e-9 * dense.abs().max(1.0),
                "trial {trial}: F̂ {} vs dense {dense} + priors {priors}",
                built.evidence_with_priors()
            );
        }
        println!("worst relative difference: {worst:e}");
    }
}

/// The evidence, with and without priors, over random well-posed data sets:
/// N = 5-30 policies in D = 1-3 dimensions kept apart by a minimum distance,
/// costs a smooth function plus heteroscedastic noise; a fixed number of
/// cases from a fixed proptest seed, no failure files.
mod properties {

    use proptest::prelude::*;

    use crate::surrogate::fit::BASE_JITTER;
    use crate::surrogate::gp;
    use crate::surrogate::prior::Priors;

    use super::common::property::{
        central_differences, check, dataset, shape, worst_relative_error, FD_REL,
    };

    /// A GP parameter vector `(log σ_f², log ℓ, log σ_n²)`: σ_f² in
    /// [e^{−1}, e], length scales in [0.1, 1.5], σ_n² in [e^{−5}, e^{−0.5}].
    fn gp_parameters(d: usize) -> impl Strategy<Value = Vec<f64>> {
        (
            -1.0..1.0f64,
            prop::collection::vec(0.1_f64.ln()..1.5_f64.ln(), d),
            -5.0..-0.5f64,
        )
            .prop_map(|(v, l, n)| {
                let mut p = vec![v];
                p.extend(l);
                p.push(n);
                p
            })
    }

    /// Cases of the property (each a few milliseconds).
    const GRADIENT_CASES: u32 = 256;

    /// The GP log evidence, with and without priors, is finite and its
    /// gradient is within [`FD_REL`] of central differences.
    #[test]
    fn gp_evidence_is_finite_and_its_gradient_matches_finite_differences() {
        let strategy =
            shape().prop_flat_map(|(n, d, seed)| (Just(n), Just(d), Just(seed), gp_parameters(d)));
        let worst = check(GRADIENT_CASES, strategy, |(n, d, seed, p)| {
            let (x, y) = dataset(seed, n, d);
            let priors = Priors::default();
            let e = gp::log_marginal_likelihood(&x, &y, &p, BASE_JITTER)
                .ok_or_else(|| TestCaseError::fail(format!("evidence not computable at {p:?}")))?;
            prop_assert!(e.value.is_finite(), "evidence = {}", e.value);
            let f = |q: &[f64]| {
                gp::log_marginal_likelihood(&x, &y, q, BASE_JITTER).map_or(f64::NAN, |e| e.value)
            };
            let err = worst_relative_error(&e.gradient, &central_differences(f, &p));
            prop_assert!(
                err <= FD_REL,
                "evidence gradient off by {err:e} (N = {n}, D = {d})"
            );

            let mut g = e.gradient.clone();
            let with_priors_value = e.value + gp::log_prior(&p, &priors, &mut g);
            prop_assert!(with_priors_value.is_finite());
            let with_priors = |q: &[f64]| {
                let mut scratch = vec![0.0; q.len()];
                f(q) + gp::log_prior(q, &priors, &mut scratch)
            };
            let err_priors = worst_relative_error(&g, &central_differences(with_priors, &p));
            prop_assert!(
                err_priors <= FD_REL,
                "evidence + priors gradient off by {err_priors:e} (N = {n}, D = {d})"
            );
            Ok(err.max(err_priors))
        });
        println!("GP evidence: worst relative gradient error {worst:.2e} (tolerance {FD_REL:e})");
    }
}

/// The evidence plus priors against central differences at 20 random
/// settings for D = 1 and D = 3.
mod finite_differences {
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use crate::surrogate::fit::BASE_JITTER;
    use crate::surrogate::gp;
    use crate::surrogate::prior::Priors;

    const SETTINGS: usize = 20;
    const H: f64 = 1e-5;
    const REL: f64 = 1e-5;

    fn data(rng: &mut ChaCha8Rng, n: usize, d: usize) -> (Vec<Vec<f64>>, Vec<f64>) {
        let x: Vec<Vec<f64>> = (0..n)
            .map(|_| (0..d).map(|_| rng.gen::<f64>()).collect())
            .collect();
        let y = x
            .iter()
            .map(|xi| {
                xi.iter().map(|v| (4.0 * v).sin()).sum::<f64>() + 0.3 * (rng.gen::<f64>() - 0.5)
            })
            .collect();
        (x, y)
    }

    fn uniform(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * rng.gen::<f64>()
    }

    fn gp_params(rng: &mut ChaCha8Rng, d: usize) -> Vec<f64> {
        let mut p = vec![uniform(rng, -1.0, 1.0)];
        for _ in 0..d {
            p.push(uniform(rng, 0.2_f64.ln(), 1.0_f64.ln()));
        }
        p.push(uniform(rng, -4.0, -0.5));
        p
    }

    /// The worst ratio |analytic − central difference| / (REL · scale) over all
    /// components, where scale = max(|fd_i|, 1e-3 max_j |fd_j|) keeps components
    /// that are nearly zero from asking for an impossible relative accuracy.
    fn worst_ratio(analytic: &[f64], mut f: impl FnMut(&[f64]) -> f64, at: &[f64]) -> f64 {
        let fd: Vec<f64> = (0..at.len())
            .map(|i| {
                let mut up = at.to_vec();
                let mut down = at.to_vec();
                up[i] += H;
                down[i] -= H;
                (f(&up) - f(&down)) / (2.0 * H)
            })
            .collect();
        let big = fd.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        analytic
            .iter()
            .zip(&fd)
            .map(|(a, f)| (a - f).abs() / (REL * f.abs().max(1e-3 * big).max(1e-12)))
            .fold(0.0, f64::max)
    }

    #[test]
    fn gp_evidence_with_priors_matches_finite_differences() {
        let priors = Priors::default();
        for d in [1, 3] {
            let mut rng = ChaCha8Rng::seed_from_u64(21 + d as u64);
            let mut worst = 0.0_f64;
            for _ in 0..SETTINGS {
                let (x, y) = data(&mut rng, 9, d);
                let p = gp_params(&mut rng, d);
                let value = |q: &[f64]| {
                    let mut g = vec![0.0; q.len()];
                    gp::log_marginal_likelihood(&x, &y, q, BASE_JITTER)
                        .map_or(f64::NAN, |e| e.value)
                        + gp::log_prior(q, &priors, &mut g)
                };
                let e = gp::log_marginal_likelihood(&x, &y, &p, BASE_JITTER).expect("factorizes");
                let mut g = e.gradient.clone();
                gp::log_prior(&p, &priors, &mut g);
                worst = worst.max(worst_ratio(&g, value, &p));
            }
            println!("D = {d}: worst GP evidence error / tolerance {worst:.3}");
            assert!(
                worst <= 1.0,
                "D = {d}: GP gradient off by {worst} tolerances"
            );
        }
    }
}

/// Random restarts start inside the fit's box, each over a range rather
/// than at one value.
mod starts {
    use crate::surrogate::gp::{boxes, start_ranges};

    #[test]
    fn the_start_ranges_are_ranges_inside_the_boxes() {
        for dim in [1, 3] {
            let starts = start_ranges(dim);
            let (lower, upper) = boxes(dim);
            assert_eq!(starts.len(), dim + 2);
            assert_eq!((lower.len(), upper.len()), (dim + 2, dim + 2));
            for (i, s) in starts.iter().enumerate() {
                assert!(
                    lower[i] <= s.0 && s.0 < s.1 && s.1 <= upper[i],
                    "{dim}, {i}: {s:?} in [{}, {}]",
                    lower[i],
                    upper[i]
                );
            }
        }
    }
}
