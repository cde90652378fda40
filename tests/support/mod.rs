//! Hand-written surrogates for the acquisition tests and benches: analytic
//! smooth fields with exact gradients, and a GP-shaped kernel surrogate.
//! Each test binary uses a subset, hence the `allow(dead_code)` where it is
//! declared.

use nalgebra::{DMatrix, DVector};
use rand::Rng;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use vbo::surrogate::{Prediction, PredictionGradient, Surrogate};

/// A scalar field of z with its gradient.
pub type Field = Box<dyn Fn(&[f64]) -> (f64, Vec<f64>) + Send + Sync>;

/// A surrogate whose four prediction fields are given functions.
pub struct FieldSurrogate {
    pub dim: usize,
    pub latent_mean: Field,
    pub latent_var: Field,
    pub noise_log_mean: Field,
    pub noise_log_var: Field,
    pub sigma_f: f64,
    pub training: Vec<Vec<f64>>,
}

impl Surrogate for FieldSurrogate {
    fn dim(&self) -> usize {
        self.dim
    }

    fn predict(&self, z: &[f64]) -> Prediction {
        self.predict_with_gradient(z).0
    }

    fn predict_with_gradient(&self, z: &[f64]) -> (Prediction, PredictionGradient) {
        let (a, da) = (self.latent_mean)(z);
        let (c2, dc2) = (self.latent_var)(z);
        let (mu, dmu) = (self.noise_log_mean)(z);
        let (s2, ds2) = (self.noise_log_var)(z);
        (
            Prediction {
                latent_mean: a,
                latent_var: c2,
                noise_log_mean: mu,
                noise_log_var: s2,
            },
            PredictionGradient {
                latent_mean: da,
                latent_var: dc2,
                noise_log_mean: dmu,
                noise_log_var: ds2,
            },
        )
    }

    fn cost_signal_std(&self) -> f64 {
        self.sigma_f
    }

    fn training_inputs(&self) -> &[Vec<f64>] {
        &self.training
    }
}

/// `c`.
pub fn constant(c: f64) -> Field {
    Box::new(move |z: &[f64]| (c, vec![0.0; z.len()]))
}

/// `offset + Σ_d amp_d sin(freq_d z_d + phase_d)`.
pub fn waves(offset: f64, amp: Vec<f64>, freq: Vec<f64>, phase: Vec<f64>) -> Field {
    Box::new(move |z: &[f64]| {
        let mut f = offset;
        let mut g = vec![0.0; z.len()];
        for d in 0..z.len() {
            let arg = freq[d] * z[d] + phase[d];
            f += amp[d] * arg.sin();
            g[d] = amp[d] * freq[d] * arg.cos();
        }
        (f, g)
    })
}

/// `exp(inner(z))`: a positive field.
pub fn exp_of(inner: Field) -> Field {
    Box::new(move |z: &[f64]| {
        let (f, g) = inner(z);
        let e = f.exp();
        (e, g.into_iter().map(|g| e * g).collect())
    })
}

/// `offset + depth Σ_k exp(−‖z − c_k‖² / (2 w²))` over the centres `c_k`.
pub fn bumps(offset: f64, depth: f64, width: f64, centres: Vec<Vec<f64>>) -> Field {
    Box::new(move |z: &[f64]| {
        let mut f = offset;
        let mut g = vec![0.0; z.len()];
        for c in &centres {
            let r2: f64 = z.iter().zip(c).map(|(z, c)| (z - c) * (z - c)).sum();
            let e = depth * (-r2 / (2.0 * width * width)).exp();
            f += e;
            for d in 0..z.len() {
                g[d] -= e * (z[d] - c[d]) / (width * width);
            }
        }
        (f, g)
    })
}

/// `lo + (hi − lo) / (1 + exp(−(z_d − at) / width))`: a smooth step in z_d.
pub fn step(dim: usize, lo: f64, hi: f64, at: f64, width: f64) -> Field {
    Box::new(move |z: &[f64]| {
        let s = 1.0 / (1.0 + (-(z[dim] - at) / width).exp());
        let mut g = vec![0.0; z.len()];
        g[dim] = (hi - lo) * s * (1.0 - s) / width;
        (lo + (hi - lo) * s, g)
    })
}

/// A 2-D surrogate with every field varying (for gradient checks).
pub fn wavy_2d() -> FieldSurrogate {
    FieldSurrogate {
        dim: 2,
        latent_mean: waves(0.1, vec![0.8, -0.5], vec![3.0, 4.0], vec![0.3, -0.2]),
        latent_var: exp_of(waves(-2.5, vec![1.0, 0.7], vec![2.0, 5.0], vec![0.0, 1.0])),
        noise_log_mean: waves(-1.5, vec![1.2, 0.6], vec![2.5, 3.0], vec![0.5, 0.1]),
        noise_log_var: exp_of(waves(-1.0, vec![0.8, 0.9], vec![3.0, 2.0], vec![-0.4, 0.7])),
        sigma_f: 0.9,
        training: vec![
            vec![0.1, 0.2],
            vec![0.5, 0.5],
            vec![0.8, 0.3],
            vec![0.3, 0.9],
            vec![0.65, 0.75],
        ],
    }
}

/// 1-D: two minima of equal mean (−1 at z = 0.25 and z = 0.75); the noise
/// variance is 0.02 around the first and 0.8 around the second.
pub fn two_basins() -> FieldSurrogate {
    FieldSurrogate {
        dim: 1,
        latent_mean: bumps(0.0, -1.0, 0.08, vec![vec![0.25], vec![0.75]]),
        latent_var: constant(0.01),
        noise_log_mean: step(0, 0.02_f64.ln(), 0.8_f64.ln(), 0.5, 0.04),
        noise_log_var: constant(0.05),
        sigma_f: 1.0,
        training: [0.05, 0.2, 0.3, 0.45, 0.55, 0.7, 0.8, 0.95]
            .iter()
            .map(|&z| vec![z])
            .collect(),
    }
}

/// An anisotropic squared-exponential kernel `σ² exp(−½ Σ (x−y)²/ℓ²)`.
struct Kernel {
    variance: f64,
    lengthscales: Vec<f64>,
}

impl Kernel {
    fn eval(&self, x: &[f64], y: &[f64]) -> f64 {
        let r2: f64 = x
            .iter()
            .zip(y)
            .zip(&self.lengthscales)
            .map(|((x, y), l)| (x - y) * (x - y) / (l * l))
            .sum();
        self.variance * (-0.5 * r2).exp()
    }
}

/// A GP-shaped surrogate: means `kᵀα`, variances `σ² − kᵀ M k` with
/// `M = (K + δI)⁻¹`, for the cost and the log noise, with `N` training
/// points in `[0, 1]^D`. It has the cost profile of a VHGP prediction.
pub struct KernelSurrogate {
    x: Vec<Vec<f64>>,
    kf: Kernel,
    kg: Kernel,
    alpha: DVector<f64>,
    beta: DVector<f64>,
    mf: DMatrix<f64>,
    mg: DMatrix<f64>,
    mu0: f64,
}

impl KernelSurrogate {
    /// `n` uniformly random points in `[0, 1]^dim` (seeded), a cost with a
    /// minimum near `0.3` in every coordinate, and noise growing with `z_0`.
    pub fn new(n: usize, dim: usize, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let x: Vec<Vec<f64>> = (0..n)
            .map(|_| (0..dim).map(|_| rng.gen::<f64>()).collect())
            .collect();
        let kf = Kernel {
            variance: 1.0,
            lengthscales: vec![0.3; dim],
        };
        let kg = Kernel {
            variance: 0.8,
            lengthscales: vec![0.5; dim],
        };
        let cost: Vec<f64> = x
            .iter()
            .map(|z| z.iter().map(|v| 4.0 * (v - 0.3) * (v - 0.3)).sum::<f64>() - 1.0)
            .collect();
        let log_noise: Vec<f64> = x.iter().map(|z| -3.0 + 2.0 * z[0]).collect();
        let mu0 = -2.0;
        let gram = |k: &Kernel, jitter: f64| {
            DMatrix::from_fn(n, n, |i, j| {
                k.eval(&x[i], &x[j]) + if i == j { jitter } else { 0.0 }
            })
        };
        let inverse = |m: DMatrix<f64>| {
            m.cholesky()
                .map(|c| c.inverse())
                .unwrap_or_else(|| DMatrix::identity(n, n))
        };
        let mf = inverse(gram(&kf, 0.05));
        let mg = inverse(gram(&kg, 0.5));
        let alpha = &mf * DVector::from_vec(cost);
        let beta = &mg * DVector::from_iterator(n, log_noise.iter().map(|g| g - mu0));
        Self {
            x,
            kf,
            kg,
            alpha,
            beta,
            mf,
            mg,
            mu0,
        }
    }

    /// (k(z), ∂k/∂z_d for each d).
    fn vector(&self, k: &Kernel, z: &[f64]) -> (DVector<f64>, Vec<DVector<f64>>) {
        let n = self.x.len();
        let kz = DVector::from_iterator(n, self.x.iter().map(|x| k.eval(z, x)));
        let dk = (0..z.len())
            .map(|d| {
                let l2 = k.lengthscales[d] * k.lengthscales[d];
                DVector::from_iterator(n, (0..n).map(|i| -kz[i] * (z[d] - self.x[i][d]) / l2))
            })
            .collect();
        (kz, dk)
    }
}

impl Surrogate for KernelSurrogate {
    fn dim(&self) -> usize {
        self.kf.lengthscales.len()
    }

    fn predict(&self, z: &[f64]) -> Prediction {
        self.predict_with_gradient(z).0
    }

    fn predict_with_gradient(&self, z: &[f64]) -> (Prediction, PredictionGradient) {
        let (kf, dkf) = self.vector(&self.kf, z);
        let (kg, dkg) = self.vector(&self.kg, z);
        let mkf = &self.mf * &kf;
        let mkg = &self.mg * &kg;
        let p = Prediction {
            latent_mean: kf.dot(&self.alpha),
            latent_var: self.kf.variance - kf.dot(&mkf),
            noise_log_mean: self.mu0 + kg.dot(&self.beta),
            noise_log_var: self.kg.variance - kg.dot(&mkg),
        };
        let g = PredictionGradient {
            latent_mean: dkf.iter().map(|d| d.dot(&self.alpha)).collect(),
            latent_var: dkf.iter().map(|d| -2.0 * d.dot(&mkf)).collect(),
            noise_log_mean: dkg.iter().map(|d| d.dot(&self.beta)).collect(),
            noise_log_var: dkg.iter().map(|d| -2.0 * d.dot(&mkg)).collect(),
        };
        (p, g)
    }

    fn cost_signal_std(&self) -> f64 {
        self.kf.variance.sqrt()
    }

    fn training_inputs(&self) -> &[Vec<f64>] {
        &self.x
    }
}

/// Central finite differences of `f` at `z` with step `h`.
pub fn finite_difference(f: impl Fn(&[f64]) -> f64, z: &[f64], h: f64) -> Vec<f64> {
    (0..z.len())
        .map(|d| {
            let mut plus = z.to_vec();
            let mut minus = z.to_vec();
            plus[d] += h;
            minus[d] -= h;
            (f(&plus) - f(&minus)) / (2.0 * h)
        })
        .collect()
}

/// Composite Simpson of `f` over `[lo, hi]` in `n` (even) panels.
pub fn simpson(lo: f64, hi: f64, n: usize, f: impl Fn(f64) -> f64) -> f64 {
    let h = (hi - lo) / n as f64;
    let inner: f64 = (1..n)
        .map(|i| f(lo + h * i as f64) * if i % 2 == 1 { 4.0 } else { 2.0 })
        .sum();
    (f(lo) + inner + f(hi)) * h / 3.0
}
