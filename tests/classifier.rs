//! The GP classifier of failures (`surrogate::classifier`): the Laplace
//! evidence against a dense computation written here (its own Newton
//! iteration on `K⁻¹`), its gradient against central differences, the
//! latent posterior against the dense formulas, the predictive probability
//! against a brute-force integral, and calibration on data with a known
//! failure region.

use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vbo::surrogate::classifier::{Classifier, ClassifierError};
use vbo::surrogate::fit::FitSettings;

fn sigmoid(f: f64) -> f64 {
    1.0 / (1.0 + (-f).exp())
}

/// `n` points in `[0, 1]^dim` failing with probability `truth(x)`.
fn data(
    n: usize,
    dim: usize,
    seed: u64,
    truth: impl Fn(&[f64]) -> f64,
) -> (Vec<Vec<f64>>, Vec<bool>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let x: Vec<Vec<f64>> = (0..n)
        .map(|_| (0..dim).map(|_| rng.gen::<f64>()).collect())
        .collect();
    let failed = x.iter().map(|x| rng.gen::<f64>() < truth(x)).collect();
    (x, failed)
}

/// The squared-exponential Gram matrix at `p = (log σ², log ℓ)`, written
/// out from eq. 1.
fn gram(x: &[Vec<f64>], p: &[f64]) -> DMatrix<f64> {
    let k = |a: &[f64], b: &[f64]| {
        let r2: f64 = a
            .iter()
            .zip(b)
            .zip(&p[1..])
            .map(|((a, b), l)| ((a - b) / l.exp()).powi(2))
            .sum();
        p[0].exp() * (-0.5 * r2).exp()
    };
    DMatrix::from_fn(x.len(), x.len(), |i, j| k(&x[i], &x[j]))
}

/// The Laplace evidence by the textbook route: Newton on
/// `Ψ(f) = Σ log σ(y f) − ½ fᵀ K⁻¹ f` with the dense `K⁻¹`, then
/// `Ψ(f̂) − ½ log det(I + K W)`.
fn dense_evidence(x: &[Vec<f64>], failed: &[bool], p: &[f64]) -> (f64, DVector<f64>) {
    let n = x.len();
    let k = gram(x, p);
    let k_inv = k.clone().try_inverse().expect("K is invertible");
    let t = DVector::from_iterator(n, failed.iter().map(|&f| if f { 1.0 } else { 0.0 }));
    let mut f = DVector::zeros(n);
    for _ in 0..200 {
        let pi = f.map(sigmoid);
        let w = DMatrix::from_diagonal(&pi.map(|p| p * (1.0 - p)));
        let grad = (&t - &pi) - &k_inv * &f;
        let hessian = -(&w + &k_inv);
        let step = hessian.lu().solve(&grad).expect("Newton step");
        f -= &step;
        if step.amax() < 1e-13 {
            break;
        }
    }
    let pi = f.map(sigmoid);
    let w = DMatrix::from_diagonal(&pi.map(|p| p * (1.0 - p)));
    let log_lik: f64 = f
        .iter()
        .zip(&t)
        .map(|(&f, &t)| {
            let y = 2.0 * t - 1.0;
            -(-(y * f)).exp().ln_1p()
        })
        .sum();
    let psi = log_lik - 0.5 * (f.transpose() * &k_inv * &f)[0];
    let det = (DMatrix::identity(n, n) + &k * &w).determinant();
    (psi - 0.5 * det.ln(), f)
}

const POINTS: [[f64; 3]; 4] = [
    [0.0, -1.0, -1.5],
    [1.0, -1.8, -0.7],
    [2.0, -1.2, -2.0],
    [-0.5, -0.3, -1.0],
];

#[test]
fn the_laplace_evidence_matches_a_dense_computation() {
    let (x, failed) = data(25, 2, 3, |x| sigmoid(6.0 * (x[0] + x[1] - 1.0)));
    let mut worst = 0.0_f64;
    for p in POINTS {
        let c = Classifier::at(&x, &failed, &p).expect("a classifier");
        let (dense, f_hat) = dense_evidence(&x, &failed, &p);
        let error = (c.evidence() - dense).abs() / dense.abs();
        worst = worst.max(error);
        assert!(error <= 1e-9, "p {p:?}: {} vs {dense}", c.evidence());
        // The latent posterior: mean k*ᵀ K⁻¹ f̂, variance
        // k** − k*ᵀ (K + W⁻¹)⁻¹ k*.
        let k = gram(&x, &p);
        let pi = f_hat.map(sigmoid);
        let w_inv = DMatrix::from_diagonal(&pi.map(|p| 1.0 / (p * (1.0 - p))));
        let alpha = k.clone().lu().solve(&f_hat).expect("K⁻¹ f̂");
        let s = (&k + w_inv).try_inverse().expect("K + W⁻¹");
        for z in [[0.2, 0.3], [0.5, 0.5], [0.9, 0.1]] {
            let mut with_z = x.clone();
            with_z.push(z.to_vec());
            let kz = gram(&with_z, &p);
            let kstar = kz.column(x.len()).rows(0, x.len()).into_owned();
            let mean = kstar.dot(&alpha);
            let var = p[0].exp() - (kstar.transpose() * &s * &kstar)[0];
            let (m, v) = c.latent(&z);
            assert!(
                (m - mean).abs() <= 1e-8 * mean.abs().max(1.0),
                "mean at {z:?}"
            );
            assert!(
                (v - var).abs() <= 1e-8 * var.abs().max(1e-3),
                "var at {z:?}"
            );
        }
    }
    println!("worst relative difference from the dense evidence: {worst:.2e}");
}

#[test]
fn the_evidence_gradient_matches_central_differences() {
    let (x, failed) = data(30, 2, 5, |x| sigmoid(5.0 * (x[0] - 0.5)));
    let mut worst = 0.0_f64;
    for p in POINTS {
        let c = Classifier::at(&x, &failed, &p).expect("a classifier");
        let h = 1e-5;
        for i in 0..p.len() {
            let at = |delta: f64| {
                let mut q = p;
                q[i] += delta;
                Classifier::at(&x, &failed, &q).expect("nearby").evidence()
            };
            let fd = (at(h) - at(-h)) / (2.0 * h);
            let got = c.evidence_gradient()[i];
            let error = (got - fd).abs() / fd.abs().max(1.0);
            worst = worst.max(error);
            assert!(error <= 1e-6, "p {p:?}, ∂{i}: {got} vs {fd}");
        }
    }
    println!("worst relative gradient error: {worst:.2e}");
}

#[test]
fn the_fall_probability_matches_a_brute_force_integral() {
    let (x, failed) = data(20, 1, 8, |x| sigmoid(10.0 * (x[0] - 0.6)));
    let mut worst = 0.0_f64;
    for p in [[0.0, -1.5], [3.0, -2.0], [4.6, -3.0]] {
        let c = Classifier::at(&x, &failed, &p).expect("a classifier");
        for z in [0.0, 0.3, 0.6, 0.8, 1.5] {
            let (mean, var) = c.latent(&[z]);
            let sd = var.sqrt();
            // Composite Simpson over mean ± 12 sd, 4000 panels.
            let (lo, hi, n) = (mean - 12.0 * sd, mean + 12.0 * sd, 4000);
            let width = (hi - lo) / n as f64;
            let density = |f: f64| {
                (-0.5 * ((f - mean) / sd).powi(2)).exp()
                    / (sd * (2.0 * std::f64::consts::PI).sqrt())
            };
            let integral: f64 = (0..=n)
                .map(|i| {
                    let f = lo + width * i as f64;
                    let weight = match i {
                        0 => 1.0,
                        i if i == n => 1.0,
                        i if i % 2 == 1 => 4.0,
                        _ => 2.0,
                    };
                    weight * sigmoid(f) * density(f)
                })
                .sum::<f64>()
                * width
                / 3.0;
            let got = c.probability(&[z]);
            worst = worst.max((got - integral).abs());
            assert!(
                (got - integral).abs() <= 1e-12,
                "p {p:?} z {z}: {got} vs {integral} (latent {mean} ± {sd})"
            );
        }
    }
    println!("worst absolute difference from the brute-force integral: {worst:.2e}");
}

#[test]
fn the_fall_probability_gradient_matches_central_differences() {
    let (x, failed) = data(30, 2, 5, |x| sigmoid(5.0 * (x[0] - 0.5)));
    let mut worst = 0.0_f64;
    for p in POINTS {
        let c = Classifier::at(&x, &failed, &p).expect("a classifier");
        // Inside the data, at its edge and beyond it (where s² ≈ σ²).
        for z in [[0.2, 0.7], [0.5, 0.5], [0.95, 0.1], [1.4, -0.3]] {
            let (_, gradient) = c.probability_with_gradient(&z);
            let h = 1e-6;
            for d in 0..2 {
                let at = |delta: f64| {
                    let mut q = z;
                    q[d] += delta;
                    c.probability(&q)
                };
                let fd = (at(h) - at(-h)) / (2.0 * h);
                let error = (gradient[d] - fd).abs() / fd.abs().max(1e-3);
                worst = worst.max(error);
                assert!(
                    error <= 1e-6,
                    "p {p:?} z {z:?} ∂{d}: {} vs {fd}",
                    gradient[d]
                );
            }
            assert_eq!(c.probability_with_gradient(&z).0, c.probability(&z));
        }
    }
    println!("worst relative gradient error: {worst:.2e}");
}

#[test]
fn the_fitted_fall_probability_is_calibrated() {
    // Failures beyond x₁ ≈ 0.6 in 2-D, 150 training trials.
    let truth = |x: &[f64]| sigmoid(9.0 * (x[0] - 0.6) + 2.0 * (x[1] - 0.5));
    let (x, failed) = data(150, 2, 11, truth);
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let c = Classifier::fit(&x, &failed, &FitSettings::default(), &mut rng).expect("fits");
    println!(
        "σ² = {:.3}, ℓ = {:?}",
        c.kernel().variance(),
        c.kernel().lengthscales()
    );
    // 4000 fresh trials, binned by the predicted probability.
    let (test, outcome) = data(4000, 2, 13, truth);
    let mut bins = [(0usize, 0usize, 0.0f64); 5];
    for (z, &fell) in test.iter().zip(&outcome) {
        let p = c.probability(z);
        let bin = ((p * 5.0) as usize).min(4);
        bins[bin].0 += 1;
        bins[bin].1 += usize::from(fell);
        bins[bin].2 += p;
    }
    for (i, &(n, falls, sum)) in bins.iter().enumerate() {
        if n < 50 {
            continue;
        }
        let predicted = sum / n as f64;
        let observed = falls as f64 / n as f64;
        let half_width = 3.0 * (predicted * (1.0 - predicted) / n as f64).sqrt();
        println!(
            "bin {i}: {n} trials, predicted {predicted:.3}, observed {observed:.3} (±{half_width:.3})"
        );
        assert!(
            (observed - predicted).abs() <= half_width,
            "bin {i}: predicted {predicted:.3}, observed {observed:.3} of {n}"
        );
    }
}

#[test]
fn bad_input_is_refused() {
    let (x, failed) = data(10, 2, 1, |_| 0.5);
    assert!(matches!(
        Classifier::at(&x, &failed[..9], &[0.0, 0.0, 0.0]),
        Err(ClassifierError::Data(_))
    ));
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    assert_eq!(
        Classifier::fit(&x, &failed[..9], &FitSettings::default(), &mut rng)
            .expect_err("refused")
            .to_string(),
        "the failure flags and the inputs differ in length: 9 flags, 10 inputs"
    );
    assert_eq!(
        Classifier::at(&x, &failed, &[0.0, 0.0])
            .expect_err("refused")
            .to_string(),
        "2 log hyperparameters were given, the classifier has 3"
    );
}

/// The Laplace mode search converges wherever the fit's SLSQP can go, up
/// to the box's largest latent variance, where on 100 coin-flip labels the
/// mode's `|f̂|` passes 10 and a stopping rule that is not relative to
/// `|f̂|` would ask Newton's method for more digits than round-off leaves
/// (issue #21: the tolerance divided by `max |f̂|` instead of multiplied
/// fails here on 4 of these 10 seeds).
#[test]
fn the_laplace_mode_converges_across_the_hyperparameter_box() {
    use vbo::surrogate::kernel::limits;
    let (lo, hi) = limits::KF_LOG_VARIANCE;
    let (lengths_lo, lengths_hi) = limits::LOG_LENGTHSCALE;
    let mut worst: f64 = 0.0;
    for seed in 0..10 {
        for dim in [1, 2] {
            let (x, failed) = data(100, dim, seed, |_| 0.5);
            for log_var in [lo, 0.0, 5.0, hi] {
                for log_length in [lengths_lo, -3.5, -3.0, -2.5, -2.0, 0.0, lengths_hi] {
                    let mut p = vec![log_var];
                    p.extend(std::iter::repeat_n(log_length, dim));
                    let c = Classifier::at(&x, &failed, &p)
                        .unwrap_or_else(|e| panic!("seed {seed}, dim {dim}, {p:?}: {e}"));
                    assert!(c.evidence().is_finite());
                    for xi in &x {
                        worst = worst.max(c.latent(xi).0.abs());
                    }
                }
            }
        }
    }
    assert!(
        worst > 10.0,
        "the scan reaches large modes: max |f̂| {worst}"
    );
}

/// The hyperpriors, written out: `log σ² ~ N(1, 1)` and each `log ℓ ~
/// N(0, s²)` with `e^{1.96 s} − e^{−1.96 s} = 20`, the paper's 95% width of
/// 20 times the unit range (section III.C).
fn hand_log_prior(p: &[f64]) -> (f64, Vec<f64>) {
    let half_log_2pi = 0.5 * (2.0 * std::f64::consts::PI).ln();
    let s = (10.0 + 101.0_f64.sqrt()).ln() / 1.959_963_984_540_054;
    let mut value = -0.5 * (p[0] - 1.0).powi(2) - half_log_2pi;
    let mut gradient = vec![-(p[0] - 1.0)];
    for &l in &p[1..] {
        value += -0.5 * (l / s).powi(2) - s.ln() - half_log_2pi;
        gradient.push(-l / (s * s));
    }
    (value, gradient)
}

/// What the fit maximizes is the evidence plus [`hand_log_prior`], and the
/// fitted hyperparameters are a stationary point of it: its central
/// differences vanish there, where the priors' own gradient does not (so a
/// prior added with the wrong sign or to the wrong parameter, in the value
/// or in the gradient SLSQP follows, is seen).
#[test]
fn the_fit_maximizes_the_evidence_plus_the_documented_hyperpriors() {
    let (x, failed) = data(30, 2, 5, |x| sigmoid(5.0 * (x[0] - 0.5)));
    for p in POINTS {
        let c = Classifier::at(&x, &failed, &p).expect("a classifier");
        let (prior, _) = hand_log_prior(&p);
        let got = c.evidence_with_priors() - c.evidence();
        assert!(
            (got - prior).abs() <= 1e-12 * prior.abs(),
            "p {p:?}: {got} vs {prior}"
        );
    }
    let (x, failed) = data(40, 1, 21, |x| sigmoid(6.0 * (x[0] - 0.5)));
    let mut rng = ChaCha8Rng::seed_from_u64(22);
    let c = Classifier::fit(&x, &failed, &FitSettings::default(), &mut rng).expect("fits");
    let p = [
        c.kernel().variance().ln(),
        c.kernel().lengthscales()[0].ln(),
    ];
    let (_, prior_gradient) = hand_log_prior(&p);
    let h = 1e-5;
    for i in 0..2 {
        let at = |delta: f64| {
            let mut q = p;
            q[i] += delta;
            Classifier::at(&x, &failed, &q)
                .expect("nearby")
                .evidence_with_priors()
        };
        let fd = (at(h) - at(-h)) / (2.0 * h);
        println!(
            "p {p:?}: ∂{i} of the objective {fd:.2e}, of the priors {:.3}",
            prior_gradient[i]
        );
        assert!(fd.abs() <= 1e-2, "∂{i}: {fd}");
    }
    assert!(
        prior_gradient.iter().any(|g| g.abs() >= 0.1),
        "the priors pull at the optimum: {prior_gradient:?}"
    );
}
