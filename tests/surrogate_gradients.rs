//! Every analytic gradient of the surrogates against central finite
//! differences, at 20 random settings for D = 1 and D = 3: the VHGP bound F
//! (eq. 7), F̂ (eq. 18), and the predictive moments a*, c*², μ*, σ*² in the
//! input z (eq. 9-10). (The GP log marginal likelihood plus priors is
//! checked the same way in src/surrogate/gp/tests.rs.)

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vbo::surrogate::fit::BASE_JITTER;
use vbo::surrogate::gp::Gp;
use vbo::surrogate::prior::Priors;
use vbo::surrogate::vhgp::{self, Layout, Vhgp};
use vbo::surrogate::{Prediction, Surrogate};

const SETTINGS: usize = 20;
const H: f64 = 1e-5;
const REL: f64 = 1e-5;

fn data(rng: &mut ChaCha8Rng, n: usize, d: usize) -> (Vec<Vec<f64>>, Vec<f64>) {
    let x: Vec<Vec<f64>> = (0..n)
        .map(|_| (0..d).map(|_| rng.gen::<f64>()).collect())
        .collect();
    let y = x
        .iter()
        .map(|xi| xi.iter().map(|v| (4.0 * v).sin()).sum::<f64>() + 0.3 * (rng.gen::<f64>() - 0.5))
        .collect();
    (x, y)
}

fn uniform(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * rng.gen::<f64>()
}

/// A random VHGP parameter vector in a well-conditioned region.
fn vhgp_params(rng: &mut ChaCha8Rng, layout: Layout) -> Vec<f64> {
    let mut p = Vec::new();
    for _ in 0..layout.n {
        p.push(uniform(rng, -2.0, 1.0));
    }
    p.push(uniform(rng, -1.0, 1.0));
    for _ in 0..layout.d {
        p.push(uniform(rng, 0.2_f64.ln(), 1.0_f64.ln()));
    }
    p.push(uniform(rng, -2.0, 0.5));
    for _ in 0..layout.d {
        p.push(uniform(rng, 0.2_f64.ln(), 1.0_f64.ln()));
    }
    p.push(uniform(rng, -3.0, 0.0));
    p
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
fn vhgp_bound_and_bound_with_priors_match_finite_differences() {
    let priors = Priors::default();
    for d in [1, 3] {
        let mut rng = ChaCha8Rng::seed_from_u64(11 + d as u64);
        let mut worst = (0.0_f64, 0.0_f64);
        for _ in 0..SETTINGS {
            let (x, y) = data(&mut rng, 9, d);
            let layout = Layout { n: x.len(), d };
            let p = vhgp_params(&mut rng, layout);
            let value =
                |q: &[f64]| vhgp::bound(&x, &y, q, BASE_JITTER).map_or(f64::NAN, |e| e.value);
            let e = vhgp::bound(&x, &y, &p, BASE_JITTER).expect("well-conditioned setting");
            worst.0 = worst.0.max(worst_ratio(&e.gradient, value, &p));

            let with_priors = |q: &[f64]| {
                let mut g = vec![0.0; q.len()];
                value(q) + vhgp::log_prior(layout, q, &priors, &mut g)
            };
            let mut g = e.gradient.clone();
            vhgp::log_prior(layout, &p, &priors, &mut g);
            worst.1 = worst.1.max(worst_ratio(&g, with_priors, &p));
        }
        println!(
            "D = {d}: worst error / tolerance: F {:.3}, F̂ {:.3}",
            worst.0, worst.1
        );
        assert!(
            worst.0 <= 1.0,
            "D = {d}: F gradient off by {} tolerances",
            worst.0
        );
        assert!(
            worst.1 <= 1.0,
            "D = {d}: F̂ gradient off by {} tolerances",
            worst.1
        );
    }
}

/// The four moments as one vector, for differencing.
fn moments(p: &Prediction) -> [f64; 4] {
    [
        p.latent_mean,
        p.latent_var,
        p.noise_log_mean,
        p.noise_log_var,
    ]
}

/// The worst ratio of finite-difference error to tolerance of the four
/// moments' gradients; and the moments returned with the gradient must be
/// `predict`'s (which reaches c*² by a triangular solve, not by A⁻¹ k*).
fn check_prediction_gradient(s: &dyn Surrogate, z: &[f64]) -> f64 {
    let (p, g) = s.predict_with_gradient(z);
    let plain = s.predict(z);
    for (a, b) in moments(&p).iter().zip(moments(&plain)) {
        assert!(
            (a - b).abs() <= 1e-9 * b.abs().max(1.0),
            "with the gradient {p:?}, without {plain:?}"
        );
    }
    let analytic = [
        &g.latent_mean,
        &g.latent_var,
        &g.noise_log_mean,
        &g.noise_log_var,
    ];
    (0..4)
        .map(|m| worst_ratio(analytic[m], |q| moments(&s.predict(q))[m], z))
        .fold(0.0, f64::max)
}

#[test]
fn predictive_moments_match_finite_differences_in_the_input() {
    for d in [1, 3] {
        let mut rng = ChaCha8Rng::seed_from_u64(31 + d as u64);
        let (mut worst_vhgp, mut worst_gp) = (0.0_f64, 0.0_f64);
        for _ in 0..SETTINGS {
            let (x, y) = data(&mut rng, 9, d);
            let layout = Layout { n: x.len(), d };
            let v = Vhgp::from_log_parameters(
                &x,
                &y,
                &vhgp_params(&mut rng, layout),
                Priors::default(),
            )
            .expect("well-conditioned VHGP");
            let g = Gp::from_log_parameters(&x, &y, &gp_params(&mut rng, d), Priors::default())
                .expect("well-conditioned GP");
            let z: Vec<f64> = (0..d).map(|_| uniform(&mut rng, -0.1, 1.1)).collect();
            worst_vhgp = worst_vhgp.max(check_prediction_gradient(&v, &z));
            worst_gp = worst_gp.max(check_prediction_gradient(&g, &z));
        }
        println!("D = {d}: worst prediction-gradient error / tolerance: VHGP {worst_vhgp:.3}, GP {worst_gp:.3}");
        assert!(
            worst_vhgp <= 1.0,
            "D = {d}: VHGP prediction gradient off by {worst_vhgp}"
        );
        assert!(
            worst_gp <= 1.0,
            "D = {d}: GP prediction gradient off by {worst_gp}"
        );
    }
}

/// The VHGP fit returns its best start polished to `ftol_abs` (1e-5), not
/// the loosely screened optimum (1e-2): SLSQP run on from the fitted
/// parameters at a 1e-10 tolerance gains under 1e-3 nats of F̂ (eq. 18),
/// on three seeded data sets. (A polished best that is dropped would leave
/// up to the screening tolerance per iteration on the table.)
#[test]
fn the_fit_returns_its_polished_optimum() {
    use vbo::optim::{Slsqp, Tolerances};
    use vbo::surrogate::fit::FitSettings;
    use vbo::surrogate::kernel::limits;
    for (seed, n, d) in [(3, 20, 1), (5, 25, 2), (8, 18, 3)] {
        let (x, y) = data(&mut ChaCha8Rng::seed_from_u64(seed), n, d);
        let settings = FitSettings::default();
        let fitted =
            Vhgp::fit(&x, &y, &settings, &mut ChaCha8Rng::seed_from_u64(seed)).expect("fit");
        let layout = Layout { n, d };
        let p = layout.pack(fitted.lambda(), fitted.kf(), fitted.kg(), fitted.mu0());
        let mut boxes = vec![vhgp::LOG_LAMBDA; n];
        boxes.push(limits::KF_LOG_VARIANCE);
        boxes.extend(std::iter::repeat_n(limits::LOG_LENGTHSCALE, d));
        boxes.push(limits::KG_LOG_VARIANCE);
        boxes.extend(std::iter::repeat_n(limits::LOG_LENGTHSCALE, d));
        boxes.push(limits::LOG_NOISE);
        let (lower, upper): (Vec<f64>, Vec<f64>) = boxes.into_iter().unzip();
        let p: Vec<f64> = p
            .iter()
            .zip(lower.iter().zip(&upper))
            .map(|(v, (lo, hi))| v.clamp(*lo, *hi))
            .collect();
        let negated = |q: &[f64], g: &mut [f64]| match vhgp::bound_escalating(&x, &y, q) {
            Some(e) => {
                g.copy_from_slice(&e.gradient);
                let value = e.value + vhgp::log_prior(layout, q, &settings.priors, g);
                g.iter_mut().for_each(|v| *v = -*v);
                -value
            }
            None => {
                g.fill(0.0);
                1e12
            }
        };
        let tight = Tolerances {
            ftol_rel: 0.0,
            ftol_abs: 1e-10,
            xtol_rel: 0.0,
            xtol_abs: 0.0,
            max_evals: 5000,
            constraint_tol: 1e-8,
        };
        let further = Slsqp::new(lower, upper)
            .expect("problem")
            .with_tolerances(tight)
            .minimize(negated, &p)
            .expect("SLSQP");
        let gain = -further.value - fitted.bound_with_priors();
        assert!(
            gain < 1e-3,
            "seed {seed}, N = {n}, D = {d}: {gain:.2e} nats left after the fit"
        );
    }
}

/// The kernel's chain rule `Σ_ij W_ij ∂K_ij/∂p` in p = (log σ², log ℓ_d)
/// against central differences of `Σ_ij W_ij K_ij`, for a W that is not
/// symmetric (the bound's is, which would hide a transposed index); and
/// NaN in every entry when the shapes disagree.
#[test]
fn the_kernel_chain_rule_matches_finite_differences() {
    use nalgebra::DMatrix;
    use vbo::surrogate::kernel::SquaredExponential;
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    for d in [1, 3] {
        let (x, _) = data(&mut rng, 7, d);
        let w = DMatrix::from_fn(7, 7, |_, _| uniform(&mut rng, -1.0, 1.0));
        let p: Vec<f64> = (0..=d).map(|_| uniform(&mut rng, -1.5, 0.5)).collect();
        let weighted = |p: &[f64]| {
            let k = SquaredExponential::from_log(p[0], &p[1..]).expect("kernel");
            k.gram(&x).component_mul(&w).sum()
        };
        let kernel = SquaredExponential::from_log(p[0], &p[1..]).expect("kernel");
        let gram = kernel.gram(&x);
        let analytic = kernel.log_gradient(&x, &gram, &w);
        let ratio = worst_ratio(&analytic, weighted, &p);
        assert!(ratio < 1.0, "D = {d}: {ratio} times the tolerance");

        let short = DMatrix::zeros(6, 6);
        let flat: Vec<Vec<f64>> = x.iter().map(|xi| xi[..d - 1].to_vec()).collect();
        for got in [
            kernel.log_gradient(&x, &short, &w),
            kernel.log_gradient(&x, &gram, &short),
            kernel.log_gradient(&flat, &gram, &w),
        ] {
            assert_eq!(got.len(), 1 + d);
            assert!(got.iter().all(|v| v.is_nan()), "{got:?}");
        }
    }
}
