//! Expected improvement: Gauss-Hermite quadrature of eq. 12-13 against a
//! brute-force adaptive integral, gradients (eq. 14) against finite
//! differences, the GP limit, positivity, and the margin
//! `μ_best − a* + κ (s_best − s*) + ξ σ_f` against a hand computation.

#[allow(dead_code)]
mod support;

use proptest::prelude::*;
use vbo::acquisition::{
    log_expected_improvement, psi, Acquisition, Criterion, HermiteRule, DEFAULT_NODES,
};

/// Standard normal density.
fn pdf(u: f64) -> f64 {
    (-0.5 * u * u).exp() / (2.0 * std::f64::consts::PI).sqrt()
}

/// ψ(u) = u Φ(u) + φ(u) by the textbook formula (independent of the
/// library's continued fraction). Its relative error grows like ε u², which
/// is harmless inside an integral whose total is at least 1e-8.
fn psi_direct(u: f64) -> f64 {
    let cdf = 0.5 * libm::erfc(-u / std::f64::consts::SQRT_2);
    (u * cdf + pdf(u)).max(0.0)
}

/// Adaptive Simpson on [a, b] to absolute tolerance `tol`.
fn simpson(f: &dyn Fn(f64) -> f64, a: f64, b: f64, tol: f64) -> f64 {
    #[allow(clippy::too_many_arguments)]
    fn step(
        f: &dyn Fn(f64) -> f64,
        a: f64,
        b: f64,
        fa: f64,
        fm: f64,
        fb: f64,
        whole: f64,
        tol: f64,
        depth: u32,
    ) -> f64 {
        let m = 0.5 * (a + b);
        let (lm, rm) = (0.5 * (a + m), 0.5 * (m + b));
        let (flm, frm) = (f(lm), f(rm));
        let left = (m - a) / 6.0 * (fa + 4.0 * flm + fm);
        let right = (b - m) / 6.0 * (fm + 4.0 * frm + fb);
        let delta = left + right - whole;
        // Stop at the tolerance, at round-off level, or at the depth limit.
        if depth == 0 || delta.abs() <= 15.0 * tol || delta.abs() <= 1e-15 * (left + right).abs() {
            left + right + delta / 15.0
        } else {
            step(f, a, m, fa, flm, fm, left, 0.5 * tol, depth - 1)
                + step(f, m, b, fm, frm, fb, right, 0.5 * tol, depth - 1)
        }
    }
    let (fa, fm, fb) = (f(a), f(0.5 * (a + b)), f(b));
    let whole = (b - a) / 6.0 * (fa + 4.0 * fm + fb);
    step(f, a, b, fa, fm, fb, whole, tol, 30)
}

/// ∫ f over [a, b] in `panels` equal panels, each adaptive, to `rel` of the
/// total (estimated from a first pass).
fn integrate(f: &dyn Fn(f64) -> f64, a: f64, b: f64, panels: usize, rel: f64) -> f64 {
    let width = (b - a) / panels as f64;
    let edges = |i: usize| (a + width * i as f64, a + width * (i + 1) as f64);
    let rough: f64 = (0..panels)
        .map(|i| {
            let (lo, hi) = edges(i);
            simpson(f, lo, hi, f64::INFINITY)
        })
        .sum();
    let tol = rel * rough.abs() / panels as f64;
    (0..panels)
        .map(|i| {
            let (lo, hi) = edges(i);
            simpson(f, lo, hi, tol)
        })
        .sum()
}

/// Eq. 12 by brute force: `∫ v ψ(m / v) N(g | μ, σ²) dg`, written as an
/// integral over the standard normal `y` (g = μ + σ y) truncated to
/// |y| ≤ 12, where the neglected Gaussian tail is below 1e-32.
fn ei_brute_force(m: f64, c2: f64, mu: f64, s2: f64) -> f64 {
    let s = s2.sqrt();
    let h = |y: f64| {
        let v = (c2 + (mu + s * y).exp()).sqrt();
        v * psi_direct(m / v) * pdf(y)
    };
    integrate(&h, -12.0, 12.0, 48, 1e-10)
}

/// (m = μ_best − a* + ξ, c*², μ*, σ*²)
fn grid() -> Vec<[f64; 4]> {
    let mut points = Vec::new();
    for m in [-3.0, -2.0, -1.0, -0.3, 0.0, 0.5, 2.0, 10.0] {
        for c2 in [1e-4, 1e-2, 0.3, 1.5] {
            for mu in [-8.0, -4.0, -1.5, 0.0, 1.0] {
                for s2 in [1e-4, 0.1, 0.5, 1.5, 4.0] {
                    points.push([m, c2, mu, s2]);
                }
            }
        }
    }
    points
}

#[test]
fn gauss_hermite_matches_brute_force_integral_of_eq_12() {
    let cases: Vec<([f64; 4], f64)> = grid()
        .into_iter()
        .map(|p| (p, ei_brute_force(p[0], p[1], p[2], p[3])))
        .filter(|(_, ei)| (1e-8..=11.0).contains(ei))
        .collect();
    let smallest = cases.iter().map(|c| c.1).fold(f64::INFINITY, f64::min);
    let largest = cases.iter().map(|c| c.1).fold(0.0, f64::max);
    println!(
        "{} grid points with EI in [{smallest:.2e}, {largest:.2e}]",
        cases.len()
    );
    assert!(
        smallest < 3e-8 && largest > 9.0,
        "the grid must span EI 1e-8..10"
    );

    let worst = |n: usize| {
        let rule = HermiteRule::new(n).expect("valid node count");
        cases
            .iter()
            .map(|(p, reference)| {
                let ei = log_expected_improvement(p[0], p[1], p[2], p[3], &rule).value();
                ((ei - reference).abs() / reference, *p)
            })
            .fold((0.0, [0.0; 4]), |a, b| if b.0 > a.0 { b } else { a })
    };
    println!("nodes  max relative error  at (m, c², μ*, σ*²)");
    let mut needed = None;
    for n in [8, 12, 16, 20, 24, 32, 40, 48, 64, 80, 96, 128, 160, 200] {
        let (error, at) = worst(n);
        println!("{n:5}  {error:.3e}  {at:?}");
        if error <= 1e-6 && needed.is_none() {
            needed = Some(n);
        }
    }
    println!("smallest node count reaching 1e-6: {needed:?}; default {DEFAULT_NODES}");
    // DEFAULT_NODES's documentation: the smallest count of this sweep that
    // reaches 1e-6 (64 nodes do not).
    assert_eq!(
        needed,
        Some(DEFAULT_NODES),
        "the smallest count reaching 1e-6"
    );
    assert!(worst(64).0 > 1e-6, "64 nodes already reach 1e-6");
    let (error, at) = worst(DEFAULT_NODES);
    assert!(
        error <= 1e-6,
        "{DEFAULT_NODES} nodes: relative error {error:e} at {at:?}"
    );
}

#[test]
fn log_psi_matches_a_brute_force_integral_deep_in_the_tail() {
    // ψ(−t) = ∫_t^∞ (x − t) φ(x) dx = φ(t) ∫_0^∞ y e^{−t y − y²/2} dy.
    for t in [
        0.5, 3.0, 4.99, 5.01, 6.0, 7.5, 10.0, 15.0, 30.0, 100.0, 1e3, 1e5,
    ] {
        let inner = |y: f64| y * (-t * y - 0.5 * y * y).exp();
        // The integrand lives on y ≲ 50 / t (and ≲ 12).
        let reach = (60.0 / t).min(12.0);
        let q = integrate(&inner, 0.0, reach, 64, 1e-13);
        let reference = pdf(t).ln() + q.ln();
        let got = psi(-t).ln;
        println!("t = {t:e}: ln ψ(−t) = {got:.15e}, brute force {reference:.15e}");
        assert!(
            (got - reference).abs() <= 1e-12 * reference.abs(),
            "t = {t}"
        );
        // The ratio Φ/ψ is d ln ψ / du: check against finite differences.
        let h = 1e-6 * t.max(1.0);
        let fd = (psi(-t + h).ln - psi(-t - h).ln) / (2.0 * h);
        assert!(
            (psi(-t).cdf_ratio - fd).abs() <= 1e-6 * fd.abs(),
            "t = {t}: {} vs {fd}",
            psi(-t).cdf_ratio
        );
    }
    for u in [-2.0, 0.0, 1.0, 4.0, 30.0] {
        assert!(
            (psi(u).ln - psi_direct(u).ln()).abs() <= 1e-14 * psi_direct(u).ln().abs().max(1.0)
        );
    }
}

/// `ln EI` of eq. 12 deep in the tail, where `EI` itself underflows: the
/// integrand `v ψ(m / v) φ(y)` (g = μ* + σ* y) in logarithms, with `ln ψ`
/// from [`psi`] (checked on its own above), integrated around its peak
/// after factoring the peak out. Only the summation is left to compare.
fn ln_ei_brute_force_in_logs(m: f64, c2: f64, mu: f64, s2: f64) -> f64 {
    let s = s2.sqrt();
    let ln_h = |y: f64| {
        let v = (c2 + (mu + s * y).exp()).sqrt();
        v.ln() + psi(m / v).ln - 0.5 * y * y - 0.918_938_533_204_672_8
    };
    let scan: Vec<(f64, f64)> = (0..=80_000)
        .map(|i| {
            let y = -200.0 + 0.005 * f64::from(i);
            (y, ln_h(y))
        })
        .collect();
    let peak = scan.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
    // Where the integrand is within e^−60 of its peak, widened by a step.
    let inside: Vec<f64> = scan
        .iter()
        .filter(|p| p.1 > peak - 60.0)
        .map(|p| p.0)
        .collect();
    let (lo, hi) = (inside[0] - 0.005, inside[inside.len() - 1] + 0.005);
    peak + support::simpson(lo, hi, 20_000, |y| (ln_h(y) - peak).exp()).ln()
}

/// Deep in the tail (u = m / v down to about −160 at μ*, `EI` from e^−85
/// to e^−435) every node's improvement is known only in logarithms, and a
/// node after the first can outweigh it: the log-sum-exp must rescale
/// what it has summed. Against [`ln_ei_brute_force_in_logs`] to 1e-6 in
/// `ln EI`, the default rule's accuracy.
#[test]
fn ln_ei_holds_deep_in_the_tail_where_ei_underflows() {
    let rule = HermiteRule::new(DEFAULT_NODES).expect("valid");
    for (m, c2, mu, s2) in [
        (-3.0, 1e-4, -8.0, 0.05),
        (-2.0, 1e-6, -10.0, 0.5),
        (-5.0, 1e-4, -6.0, 0.2),
        (-1.0, 1e-3, -9.0, 0.01),
    ] {
        let reference = ln_ei_brute_force_in_logs(m, c2, mu, s2);
        let got = log_expected_improvement(m, c2, mu, s2, &rule).ln;
        println!("(m {m}, c² {c2}, μ* {mu}, σ*² {s2}): ln EI {got:.10} vs {reference:.10}");
        assert!(
            (got - reference).abs() <= 1e-6,
            "(m {m}, c² {c2}, μ* {mu}, σ*² {s2}): ln EI {got} vs {reference}"
        );
    }
}

/// Noise so large that `e^{g*}` would overflow (μ* up to 800) and a latent
/// variance near the top of the doubles (c*² = e^705): `ln EI` against the
/// brute-force integral of eq. 12 with `e^{μ*/2}` (or `c*`) factored out,
/// and its partials in μ*, σ*² and `ln c*²` against central differences.
/// Nothing in the usual range reaches the nodes' `g ≥ 700` branch or the
/// skipping bound's large-`f` side.
#[test]
fn ei_holds_where_the_noise_variance_overflows() {
    let rule = HermiteRule::new(DEFAULT_NODES).expect("valid");
    // (m, ln c*², μ*, σ*²) and the factored-out log scale.
    let cases = [
        (0.5, 0.01_f64.ln(), 100.0, 1.0_f64, 50.0),
        (-3.0, 0.01_f64.ln(), 100.0, 4.0, 50.0),
        (0.5, 0.01_f64.ln(), 800.0, 0.5, 400.0),
        (2.0, 705.0, 702.0, 0.5, 352.5),
        (-1.0, 705.0, 712.0, 1.5, 356.0),
    ];
    for (m, ln_c2, mu, s2, shift) in cases {
        let s = s2.sqrt();
        // v e^{−shift} and v ψ(m / v) e^{−shift}, without forming v.
        let h = |y: f64| {
            let g = mu + s * y;
            let scaled = ((ln_c2 - 2.0 * shift).exp() + (g - 2.0 * shift).exp()).sqrt();
            let u = m / (scaled * shift.exp());
            scaled * psi_direct(u) * pdf(y)
        };
        let reference = shift + integrate(&h, -12.0, 12.0, 48, 1e-12).ln();
        let ln_ei = |m: f64, ln_c2: f64, mu: f64, s2: f64| {
            log_expected_improvement(m, ln_c2.exp(), mu, s2, &rule)
        };
        let at = ln_ei(m, ln_c2, mu, s2);
        assert!(
            (at.ln - reference).abs() <= 1e-12 * reference.abs(),
            "(m {m}, ln c² {ln_c2}, μ* {mu}, σ*² {s2}): ln EI {} vs {reference}",
            at.ln
        );
        let d = 1e-5;
        let fd = [
            (ln_ei(m, ln_c2, mu + d, s2).ln - ln_ei(m, ln_c2, mu - d, s2).ln) / (2.0 * d),
            (ln_ei(m, ln_c2, mu, s2 + d).ln - ln_ei(m, ln_c2, mu, s2 - d).ln) / (2.0 * d),
            (ln_ei(m, ln_c2 + d, mu, s2).ln - ln_ei(m, ln_c2 - d, mu, s2).ln) / (2.0 * d),
        ];
        // ∂/∂ ln c² = c² ∂/∂c², which stays O(1) where ∂/∂c² underflows.
        let c2_term = if at.d_latent_var == 0.0 {
            0.0
        } else {
            (at.d_latent_var.ln() + ln_c2).exp()
        };
        let analytic = [at.d_noise_log_mean, at.d_noise_log_var, c2_term];
        for (k, (a, f)) in analytic.iter().zip(fd).enumerate() {
            assert!(
                (a - f).abs() <= 1e-6,
                "(m {m}, ln c² {ln_c2}, μ* {mu}): partial {k} {a} vs {f}"
            );
        }
    }
}

/// The one-node rule takes the noise at its median, `e^{μ*}`, whatever
/// σ*²: the plug-in EI of eq. 5 with `s² = c*² + e^{μ*}` (the GP's EI
/// uses it with σ*² = 0).
#[test]
fn the_point_rule_is_the_plug_in_ei() {
    let point = HermiteRule::point();
    for (m, c2, mu, s2) in [
        (0.3, 0.05, -2.0, 1.5),
        (-0.8, 0.2, -1.0, 0.7),
        (1.0, 1e-3, -6.0, 0.0),
    ] {
        let s = (c2 + f64::exp(mu)).sqrt();
        let plug_in = s * psi_direct(m / s);
        let got = log_expected_improvement(m, c2, mu, s2, &point).value();
        assert!(
            (got - plug_in).abs() <= 1e-12 * plug_in,
            "(m {m}, c² {c2}, μ* {mu}, σ*² {s2}): {got} vs {plug_in}"
        );
    }
}

#[test]
fn ei_partials_match_finite_differences() {
    let rule = HermiteRule::new(DEFAULT_NODES).expect("valid");
    let mut worst: f64 = 0.0;
    for m in [-2.0, -0.3, 0.0, 0.7, 5.0] {
        for c2 in [1e-3, 0.2, 1.0] {
            for mu in [-5.0, -1.0, 0.5] {
                for s2 in [1e-6, 0.3, 2.0] {
                    let p = [m, c2, mu, s2];
                    let at = log_expected_improvement(m, c2, mu, s2, &rule);
                    let analytic = [
                        at.d_margin,
                        at.d_latent_var,
                        at.d_noise_log_mean,
                        at.d_noise_log_var,
                    ];
                    let ln = |q: &[f64]| log_expected_improvement(q[0], q[1], q[2], q[3], &rule).ln;
                    for k in 0..4 {
                        let h = 1e-5 * p[k].abs().clamp(1e-3, 1.0);
                        let (mut plus, mut minus) = (p, p);
                        plus[k] += h;
                        minus[k] -= h;
                        let fd = (ln(&plus) - ln(&minus)) / (2.0 * h);
                        // Relative to the largest partial at this point.
                        let scale = analytic.iter().fold(0.0_f64, |a, b| a.max(b.abs()));
                        let error = (analytic[k] - fd).abs() / scale;
                        worst = worst.max(error);
                        assert!(
                            error <= 1e-5,
                            "∂/∂p{k} at {p:?}: analytic {} vs fd {fd}",
                            analytic[k]
                        );
                    }
                }
            }
        }
    }
    println!("worst relative error of ∂ ln EI over (m, c², μ*, σ*²): {worst:.2e}");
}

#[test]
fn theta_gradients_match_finite_differences() {
    let surrogate = support::wavy_2d();
    let criteria = [
        Criterion::GpEi { xi: 0.1 },
        Criterion::vhgp_ei(0.1),
        Criterion::vhgp_ei(-0.5),
        Criterion::eri(1.5, 0.05),
        Criterion::eri(-1.0, 0.0),
        Criterion::Cb { kappa: 1.5 },
        Criterion::Cb { kappa: -2.0 },
        Criterion::RiskEi {
            kappa: 0.0,
            xi: 0.1,
        },
        Criterion::RiskEi {
            kappa: 1.5,
            xi: 0.0,
        },
        Criterion::RiskEi {
            kappa: -1.5,
            xi: 0.2,
        },
    ];
    let points = [
        [0.1, 0.1],
        [0.35, 0.8],
        [0.5, 0.5],
        [0.9, 0.2],
        [0.72, 0.64],
    ];
    for criterion in &criteria {
        let acquisition = Acquisition::new(&surrogate, criterion).expect("valid");
        let mut worst: f64 = 0.0;
        for z in &points {
            let (value, gradient) = acquisition.score_with_gradient(z).expect("scores");
            let fd = support::finite_difference(|z| acquisition.score(z).expect("scores"), z, 1e-6);
            let norm = fd.iter().map(|g| g * g).sum::<f64>().sqrt();
            for (a, f) in gradient.iter().zip(&fd) {
                let error = (a - f).abs() / norm;
                worst = worst.max(error);
                assert!(
                    error <= 1e-5,
                    "{} at {z:?}: {gradient:?} vs {fd:?} (value {value:e})",
                    criterion.name()
                );
            }
        }
        println!(
            "{}: worst relative gradient error {worst:.2e}",
            criterion.name()
        );
    }
}

#[test]
fn vhgp_ei_tends_to_gp_ei_as_the_noise_vanishes() {
    let rule = HermiteRule::new(DEFAULT_NODES).expect("valid");
    let mut worst: f64 = 0.0;
    for m in [-1.5, -0.2, 0.0, 0.4, 3.0] {
        for c2 in [1e-2, 0.25, 1.0, 4.0] {
            let c = f64::sqrt(c2);
            let gp = c * psi_direct(m / c);
            for (mu, s2) in [(-20.0, 1e-4), (-30.0, 1e-8), (-40.0, 1e-12)] {
                let vhgp = log_expected_improvement(m, c2, mu, s2, &rule).value();
                let error = (vhgp - gp).abs() / gp;
                println!("m {m}, c² {c2}, μ* {mu}, σ*² {s2:e}: VHGP {vhgp:.12e}, GP {gp:.12e}, rel {error:.1e}");
                if mu <= -40.0 {
                    worst = worst.max(error);
                }
            }
        }
    }
    // At μ* = −40, σ*² = 1e-12 the remaining noise shifts v² by 4e-18; what
    // is left is the round-off of ψ near u = −15 (either formula).
    assert!(worst <= 1e-9, "limit error {worst:e}");
    // And the GP criterion is the one-point rule on the same formula.
    let point = HermiteRule::point();
    let gp = log_expected_improvement(0.3, 0.5, -1.0, 0.0, &point).value();
    let s = (0.5 + f64::exp(-1.0)).sqrt();
    assert!((gp - s * psi_direct(0.3 / s)).abs() <= 1e-14);
}

#[test]
fn ei_vanishes_as_the_predictive_std_vanishes_below_the_best() {
    let rule = HermiteRule::new(DEFAULT_NODES).expect("valid");
    let m = -0.1;
    let mut last = f64::INFINITY;
    for k in 1..=12 {
        let v2 = 10f64.powi(-k);
        // c² and e^{μ*} both shrink; σ*² stays.
        let at = log_expected_improvement(m, 0.5 * v2, (0.5 * v2).ln(), 0.3, &rule);
        println!("v² ≈ {v2:e}: EI = {:e}, ln EI = {:.6e}", at.value(), at.ln);
        assert!(at.ln < last, "EI must shrink with v");
        last = at.ln;
    }
    // With c² = e^{μ*} = 5e-13 only a noise draw ~7σ* above μ* could reach
    // the margin.
    assert!(last < (1e-30f64).ln(), "ln EI {last} at v² = 1e-12");
    // ln EI follows the Gaussian tail −m²/(2 v²) to leading order.
    let v2 = 1e-6;
    let ln = log_expected_improvement(m, v2, -1000.0, 0.0, &HermiteRule::point()).ln;
    let u = m / v2.sqrt();
    let asymptotic =
        0.5 * v2.ln() - 0.5 * u * u - 0.5 * (2.0 * std::f64::consts::PI).ln() - 2.0 * u.abs().ln();
    assert!(
        (ln - asymptotic).abs() <= 3.0 / (u * u),
        "{ln} vs {asymptotic}"
    );
}

/// A 1-D surrogate whose four fields are simple closed forms, so a test can
/// write every prediction out by hand: `a = 0.3 + 0.8 (z − 0.4)² + 0.1 z`,
/// `c² = 0.05 + 0.2 z`, `μ* = −1 + 1.2 z`, `σ*² = 0.05 + 0.5 z`, σ_f = 1.7,
/// evaluated at z = 0.1, 0.45 and 0.9.
fn hand_surrogate() -> support::FieldSurrogate {
    support::FieldSurrogate {
        dim: 1,
        latent_mean: Box::new(|z: &[f64]| {
            (
                0.3 + 0.8 * (z[0] - 0.4).powi(2) + 0.1 * z[0],
                vec![1.6 * (z[0] - 0.4) + 0.1],
            )
        }),
        latent_var: Box::new(|z: &[f64]| (0.05 + 0.2 * z[0], vec![0.2])),
        noise_log_mean: Box::new(|z: &[f64]| (-1.0 + 1.2 * z[0], vec![1.2])),
        noise_log_var: Box::new(|z: &[f64]| (0.05 + 0.5 * z[0], vec![0.5])),
        sigma_f: 1.7,
        training: vec![vec![0.1], vec![0.45], vec![0.9]],
    }
}

/// The hand-written fields of [`hand_surrogate`]: (a, c², μ*, σ*²).
fn hand_fields(z: f64) -> (f64, f64, f64, f64) {
    (
        0.3 + 0.8 * (z - 0.4) * (z - 0.4) + 0.1 * z,
        0.05 + 0.2 * z,
        -1.0 + 1.2 * z,
        0.05 + 0.5 * z,
    )
}

/// `s = √(c² + exp(μ* + σ*²/2))`, written out from eq. 10.
fn hand_std(z: f64) -> f64 {
    let (_, c2, mu, s2) = hand_fields(z);
    (c2 + (mu + 0.5 * s2).exp()).sqrt()
}

/// The ERI/EI margin of the paper written out by hand:
/// `μ_best − a* + κ (s_best − s*) + ξ σ_f`, with the incumbent the training
/// point minimizing `a + κ s`.
fn hand_margin(z: f64, kappa: f64, xi: f64) -> f64 {
    let training = [0.1, 0.45, 0.9];
    let best = training
        .iter()
        .copied()
        .min_by(|&p, &q| {
            let rank = |t: f64| hand_fields(t).0 + kappa * hand_std(t);
            rank(p).total_cmp(&rank(q))
        })
        .expect("three points");
    hand_fields(best).0 - hand_fields(z).0 + kappa * (hand_std(best) - hand_std(z)) + xi * 1.7
}

#[test]
fn ei_and_eri_margins_match_a_hand_computation() {
    let surrogate = hand_surrogate();
    // The incumbent moves with κ (so a κ = 0 incumbent used for ERI fails).
    let rank = |t: f64, kappa: f64| hand_fields(t).0 + kappa * hand_std(t);
    assert!(rank(0.45, 0.0) < rank(0.1, 0.0) && rank(0.45, 0.0) < rank(0.9, 0.0));
    assert!(rank(0.1, 2.0) < rank(0.45, 2.0) && rank(0.1, 2.0) < rank(0.9, 2.0));
    assert!(rank(0.9, -2.0) < rank(0.45, -2.0) && rank(0.9, -2.0) < rank(0.1, -2.0));
    let mut worst = 0.0_f64;
    for (kappa, xi) in [
        (0.0, 0.0),
        (0.0, 0.3),
        (2.0, 0.0),
        (2.0, 0.2),
        (-2.0, 0.1),
        (0.7, -0.1),
    ] {
        let criteria = [
            Criterion::Eri {
                kappa,
                xi0: xi,
                nodes: DEFAULT_NODES,
            },
            Criterion::VhgpEi {
                xi,
                nodes: DEFAULT_NODES,
            },
        ];
        for criterion in criteria {
            let k = if matches!(criterion, Criterion::Eri { .. }) {
                kappa
            } else {
                0.0
            };
            let acquisition = Acquisition::new(&surrogate, &criterion).expect("valid");
            for z in [0.0, 0.1, 0.3, 0.62, 0.8, 1.0] {
                let (_, c2, mu, s2) = hand_fields(z);
                let m = hand_margin(z, k, xi);
                let reference = ei_brute_force(m, c2, mu, s2);
                let got = acquisition.score(&[z]).expect("scores");
                let rel = (got - reference).abs() / reference;
                worst = worst.max(rel);
                assert!(
                    rel <= 1e-6,
                    "{} κ {k} ξ {xi} z {z}: {got:e} vs hand {reference:e} (m = {m})",
                    criterion.name()
                );
            }
        }
        // The GP EI: closed form s ψ(m / s) with s² = c² + e^{μ*} (eq. 5).
        let acquisition = Acquisition::new(&surrogate, &Criterion::GpEi { xi }).expect("valid");
        for z in [0.0, 0.3, 0.8] {
            let (_, c2, mu, _) = hand_fields(z);
            let s = (c2 + mu.exp()).sqrt();
            let m = hand_margin(z, 0.0, xi);
            let reference = s * psi_direct(m / s);
            let got = acquisition.score(&[z]).expect("scores");
            let rel = (got - reference).abs() / reference;
            worst = worst.max(rel);
            assert!(rel <= 1e-12, "GP EI ξ {xi} z {z}: {got:e} vs {reference:e}");
        }
    }
    println!("worst relative difference from the hand margin: {worst:.2e}");
}

#[test]
fn eri_incumbent_minimizes_mean_plus_kappa_std() {
    let surrogate = support::wavy_2d();
    for kappa in [-2.0, 0.0, 1.0, 3.0] {
        let acquisition = Acquisition::new(&surrogate, &Criterion::eri(kappa, 0.0)).expect("valid");
        let incumbent = acquisition.incumbent().expect("ERI has one");
        let rank = |z: &Vec<f64>| {
            let p = vbo::surrogate::Surrogate::predict(&surrogate, z);
            p.mean() + kappa * p.variance().sqrt()
        };
        let best = surrogate
            .training
            .iter()
            .map(rank)
            .fold(f64::INFINITY, f64::min);
        assert_eq!(
            rank(&surrogate.training[incumbent.index]),
            best,
            "κ = {kappa}"
        );
    }
}

proptest! {
    #[test]
    fn ei_is_never_negative(
        m in -50.0..50.0f64,
        log_c2 in -30.0..5.0f64,
        mu in -60.0..5.0f64,
        s2 in 0.0..10.0f64,
        nodes in 2usize..80,
    ) {
        let rule = HermiteRule::new(nodes).expect("valid");
        let at = log_expected_improvement(m, log_c2.exp(), mu, s2, &rule);
        prop_assert!(!at.ln.is_nan());
        prop_assert!(at.value() >= 0.0);
        prop_assert!(at.d_margin.is_finite() && at.d_margin >= 0.0);
        prop_assert!(at.d_latent_var.is_finite() && at.d_noise_log_mean.is_finite() && at.d_noise_log_var.is_finite());
    }

    /// EI of the hand margin `m` lies between `max(m, 0)` (Jensen) and
    /// `max(m, 0) + s*/√(2π)` (since `ψ(u) ≤ max(u, 0) + φ(0)` and
    /// `E[v] ≤ √E[v²] = s*`): not true of a wrong margin or a wrong `s*`.
    #[test]
    fn acquisition_scores_lie_between_the_hand_bounds(z in 0.0..1.0f64, xi in -1.0..1.0f64, kappa in -3.0..3.0f64) {
        let surrogate = hand_surrogate();
        for (criterion, k) in [
            (Criterion::vhgp_ei(xi), 0.0),
            (Criterion::eri(kappa, xi), kappa),
        ] {
            let acquisition = Acquisition::new(&surrogate, &criterion).expect("valid");
            let got = acquisition.score(&[z]).expect("scores");
            let m = hand_margin(z, k, xi);
            let lower = m.max(0.0);
            let upper = m.max(0.0) + hand_std(z) / (2.0 * std::f64::consts::PI).sqrt();
            prop_assert!(got >= lower * (1.0 - 1e-6) && got <= upper * (1.0 + 1e-6),
                "{}: {got} not in [{lower}, {upper}] (m = {m})", criterion.name());
        }
    }
}

/// Round-off can leave a predicted variance slightly negative; it counts as
/// zero, so its reported gradient must not leak into the criterion's: the
/// analytic gradient equals the finite difference of the (clamped) score.
#[test]
fn clamped_negative_variances_contribute_no_gradient() {
    let surrogate = support::FieldSurrogate {
        dim: 1,
        latent_mean: Box::new(|z: &[f64]| (0.4 * z[0], vec![0.4])),
        // Negative values with non-zero reported gradients.
        latent_var: Box::new(|_: &[f64]| (-1e-4, vec![3.0])),
        noise_log_mean: Box::new(|z: &[f64]| (-1.0 + 0.5 * z[0], vec![0.5])),
        noise_log_var: Box::new(|_: &[f64]| (-1e-4, vec![2.0])),
        sigma_f: 1.0,
        training: vec![vec![0.2], vec![0.8]],
    };
    for criterion in [
        Criterion::Cb { kappa: 1.5 },
        Criterion::eri(1.5, 0.1),
        Criterion::vhgp_ei(0.1),
    ] {
        let acquisition = Acquisition::new(&surrogate, &criterion).expect("valid");
        for z in [0.3, 0.6] {
            let (_, g) = acquisition.score_with_gradient(&[z]).expect("scores");
            let h = 1e-6;
            let fd = (acquisition.score(&[z + h]).expect("scores")
                - acquisition.score(&[z - h]).expect("scores"))
                / (2.0 * h);
            assert!(
                (g[0] - fd).abs() <= 1e-6 * fd.abs().max(1e-3),
                "{} at {z}: gradient {} vs finite difference {fd}",
                criterion.name(),
                g[0]
            );
        }
    }
}

/// Ties between evaluated policies go to the first (`incumbent`'s
/// documented rule), for EI and ERI alike.
#[test]
fn incumbent_ties_go_to_the_first_evaluated_policy() {
    let surrogate = support::FieldSurrogate {
        dim: 1,
        latent_mean: support::constant(0.3),
        latent_var: support::constant(0.1),
        noise_log_mean: support::constant(-2.0),
        noise_log_var: support::constant(0.2),
        sigma_f: 1.0,
        training: vec![vec![0.1], vec![0.5], vec![0.9]],
    };
    for criterion in [Criterion::vhgp_ei(0.0), Criterion::eri(2.0, 0.0)] {
        let incumbent = Acquisition::new(&surrogate, &criterion)
            .expect("valid")
            .incumbent()
            .expect("has one");
        assert_eq!(incumbent.index, 0, "{}", criterion.name());
    }
}

/// Every rule the constructors accept has its n nodes and weights (so
/// `is_empty` is false); the counts outside 2..=MAX_NODES are refused.
#[test]
fn every_rule_holds_its_node_count() {
    for n in [2, 3, DEFAULT_NODES, HermiteRule::MAX_NODES] {
        let rule = HermiteRule::new(n).expect("valid count");
        assert_eq!(
            (rule.len(), rule.nodes().len(), rule.log_weights().len()),
            (n, n, n)
        );
        assert!(!rule.is_empty());
    }
    assert!(!HermiteRule::point().is_empty());
    for n in [0, 1, HermiteRule::MAX_NODES + 1] {
        assert!(HermiteRule::new(n).is_err(), "{n} nodes accepted");
    }
}
