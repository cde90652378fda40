//! The pendulum model and episode against closed forms and an independent
//! integration (fixed-step RK4 on `θ'' = (u − m g l_c sin θ)/I`, no ODE):
//! the tests that set or read the model's state directly and that need
//! eq. 20's weights. The seeded draws, bad input and the landscape shape of
//! the paper's §IV.B are in `tests/pendulum_physics.rs`.

use std::f64::consts::PI;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::{
    BangBang, MassModel, Pendulum, PendulumSettings, Stepper, Swingup, ANGLE_WEIGHT, EFFORT_WEIGHT,
};

/// The independent reference: classical RK4 with step ≤ `H`, restarted at
/// every switching time so the torque is constant within each RK4 step.
mod reference {
    use super::*;

    pub const H: f64 = 1e-4;

    /// `(θ', θ'')` of the pendulum ODE.
    fn deriv(s: &PendulumSettings, u: f64, theta: f64, omega: f64) -> (f64, f64) {
        let (i, lc) = match s.mass_model {
            MassModel::PointMass => (s.mass * s.length * s.length, s.length),
            MassModel::UniformRod => (s.mass * s.length * s.length / 3.0, s.length / 2.0),
        };
        (omega, (u - s.mass * s.gravity * lc * theta.sin()) / i)
    }

    pub fn rk4(s: &PendulumSettings, u: f64, (theta, omega): (f64, f64), h: f64) -> (f64, f64) {
        let (k1a, k1b) = deriv(s, u, theta, omega);
        let (k2a, k2b) = deriv(s, u, theta + 0.5 * h * k1a, omega + 0.5 * h * k1b);
        let (k3a, k3b) = deriv(s, u, theta + 0.5 * h * k2a, omega + 0.5 * h * k2b);
        let (k4a, k4b) = deriv(s, u, theta + h * k3a, omega + h * k3b);
        (
            theta + h / 6.0 * (k1a + 2.0 * k2a + 2.0 * k3a + k4a),
            omega + h / 6.0 * (k1b + 2.0 * k2b + 2.0 * k3b + k4b),
        )
    }

    /// Angle from upright in [0, π].
    pub fn alpha(theta: f64) -> f64 {
        let w = (theta + PI).rem_euclid(2.0 * PI) - PI;
        PI - w.abs()
    }

    /// One episode of eq. 20 by RK4: returns (cost, reached, end time, swings).
    pub fn episode(s: &PendulumSettings, t1: f64, t2: f64, tau: f64) -> (f64, bool, f64, u32) {
        let mut breaks = vec![0.0, t1.min(s.horizon), (t1 + t2).min(s.horizon), s.horizon];
        breaks.dedup();
        let mut state = (0.0, 0.0);
        let mut alpha_prev = PI;
        let mut integral = 0.0;
        let (mut direction, mut reversals) = (0.0_f64, 0_u32);
        for w in breaks.windows(2) {
            let (a, b) = (w[0], w[1]);
            if b <= a {
                continue;
            }
            let u = if a >= t1 && a < t1 + t2 { -tau } else { tau };
            let n = ((b - a) / H).ceil() as usize;
            let h = (b - a) / n as f64;
            for k in 0..n {
                let next = rk4(s, u, state, h);
                if next.1 != 0.0 && next.1.signum() != direction {
                    if direction != 0.0 {
                        reversals += 1;
                    }
                    direction = next.1.signum();
                }
                let alpha = alpha(next.0);
                if alpha < s.termination_angle {
                    let f = (alpha_prev - s.termination_angle) / (alpha_prev - alpha);
                    integral += 0.5 * (alpha_prev + s.termination_angle) * f * h;
                    let end = a + (k as f64 + f) * h;
                    let cost = ANGLE_WEIGHT * integral + EFFORT_WEIGHT * tau * tau * end;
                    return (cost, true, end, reversals + 1);
                }
                integral += 0.5 * (alpha_prev + alpha) * h;
                alpha_prev = alpha;
                state = next;
            }
        }
        let cost = ANGLE_WEIGHT * integral + EFFORT_WEIGHT * tau * tau * s.horizon;
        (cost, false, s.horizon, reversals + 1)
    }
}

fn point_mass() -> PendulumSettings {
    PendulumSettings::default()
}

fn rod() -> PendulumSettings {
    PendulumSettings {
        mass_model: MassModel::UniformRod,
        ..PendulumSettings::default()
    }
}

/// Complete elliptic integral of the first kind K(k), by the AGM.
fn elliptic_k(k: f64) -> f64 {
    let (mut a, mut b) = (1.0_f64, (1.0 - k * k).sqrt());
    while (a - b).abs() > 1e-15 {
        (a, b) = (0.5 * (a + b), (a * b).sqrt());
    }
    PI / (2.0 * a)
}

#[test]
fn hinge_reads_back_the_state_it_was_set_to_and_positive_torque_raises_theta() {
    for s in [point_mass(), rod()] {
        let mut p = Pendulum::new(&s).unwrap();
        p.set_state(0.7, -1.3).unwrap();
        let (theta, omega) = p.angle();
        assert!((theta - 0.7).abs() < 1e-12, "{theta}");
        assert!((omega + 1.3).abs() < 1e-12, "{omega}");
        p.reset().unwrap();
        assert_eq!(p.angle(), (0.0, 0.0));
        p.step(3.0, s.dt).unwrap();
        assert!(p.angle().1 > 0.0, "positive torque gives positive rate");
    }
}

/// Times at which θ' crosses zero going negative (the pendulum at its
/// positive extreme), interpolated linearly.
fn extremes(p: &mut Pendulum, dt: f64, duration: f64) -> Vec<f64> {
    let mut times = Vec::new();
    let mut prev = p.angle().1;
    for k in 1..=(duration / dt).round() as usize {
        p.step(0.0, dt).unwrap();
        let w = p.angle().1;
        if prev > 0.0 && w <= 0.0 {
            times.push((k as f64 - 1.0 + prev / (prev - w)) * dt);
        }
        prev = w;
    }
    times
}

#[test]
fn small_release_period_matches_the_pendulum_period() {
    let s = point_mass();
    let theta0 = 0.2_f64;
    let mut p = Pendulum::new(&s).unwrap();
    p.set_state(theta0, 0.0).unwrap();
    let times = extremes(&mut p, s.dt, 20.0);
    let measured = (times[times.len() - 1] - times[0]) / (times.len() - 1) as f64;
    let small = 2.0 * PI * (s.length / s.gravity).sqrt();
    let exact = 4.0 * (s.length / s.gravity).sqrt() * elliptic_k((theta0 / 2.0).sin());
    let (err_small, err_exact) = (measured / small - 1.0, measured / exact - 1.0);
    println!(
        "period over {} cycles: {measured:.6} s; 2π√(l/g) = {small:.6} ({:+.4}%); \
         exact (elliptic) = {exact:.6} ({:+.4}%)",
        times.len() - 1,
        100.0 * err_small,
        100.0 * err_exact
    );
    // The integrator's error on the period is about 1e-5; 1e-4 allows ten
    // times that (a 0.5% tolerance would pass a wrong g or l).
    assert!(err_exact.abs() < 1e-4, "vs exact: {err_exact}");
    // The small-angle period is short by the first correction θ₀²/16.
    assert!(
        (err_small - theta0 * theta0 / 16.0).abs() < 1e-4,
        "vs small-angle: {err_small}"
    );
}

/// Energy of the ODE body from a Cartesian state (not the hinge reading):
/// height `z` above hanging at rest, velocity `v`, angular velocity `w`.
fn energy(p: &Pendulum, g: f64, z: f64, v: [f64; 3], w: [f64; 3]) -> f64 {
    let mp = p.body_mass();
    let sq = |a: [f64; 3]| a.iter().map(|c| c * c).sum::<f64>();
    0.5 * mp.mass * sq(v) + 0.5 * mp.inertia[1] * sq(w) + mp.mass * g * z
}

/// The largest relative energy error of a free swing from `theta0` over
/// 10 s, measured two ways: (same-index, centred).
///
/// ODE's step is semi-implicit Euler: `v ← v + h a(x)`, then `x ← x + h v`,
/// so the velocity after a step is the step's mean velocity, belonging to
/// its midpoint; the velocity at the instant of a position is the mean of
/// the velocities of the two steps around it (the Störmer-Verlet reading of
/// the same trajectory). Same-index pairs a position with a velocity half a
/// step away, which shows an O(h) oscillation that is not in the motion.
fn energy_error(s: &PendulumSettings, theta0: f64) -> (f64, f64) {
    let mut p = Pendulum::new(s).unwrap();
    let z_rest = p.body_state().0[2];
    p.set_state(theta0, 0.0).unwrap();
    let (x0, v0, w0) = p.body_state();
    let e0 = energy(&p, s.gravity, x0[2] - z_rest, v0, w0);
    let (mut naive, mut centred) = (0.0_f64, 0.0_f64);
    let mut prev: Option<(f64, [f64; 3], [f64; 3])> = None;
    for _ in 0..(10.0 / s.dt).round() as usize {
        p.step(0.0, s.dt).unwrap();
        let (x, v, w) = p.body_state();
        let z = x[2] - z_rest;
        naive = naive.max((energy(&p, s.gravity, z, v, w) / e0 - 1.0).abs());
        if let Some((z_prev, v_prev, w_prev)) = prev {
            let mean = |a: [f64; 3], b: [f64; 3]| [0, 1, 2].map(|k| 0.5 * (a[k] + b[k]));
            let e = energy(&p, s.gravity, z_prev, mean(v_prev, v), mean(w_prev, w));
            centred = centred.max((e / e0 - 1.0).abs());
        }
        prev = Some((z, v, w));
    }
    (naive, centred)
}

#[test]
fn large_release_conserves_energy_over_ten_seconds() {
    for s in [point_mass(), rod()] {
        let (naive, centred) = energy_error(&s, 2.5);
        println!(
            "{:?}, dt = {}: released at 2.5 rad, max |ΔE/E0| over 10 s: {:.4}% centred, {:.4}% same-index",
            s.mass_model,
            s.dt,
            100.0 * centred,
            100.0 * naive
        );
        assert!(centred < 1e-3, "{centred}");
    }
    for base in [point_mass(), rod()] {
        for dt in [1e-3, 2e-3, 2.5e-3, 3.5e-3, 4e-3, 5e-3, 1e-2] {
            let s = PendulumSettings { dt, ..base.clone() };
            let (naive, centred) = energy_error(&s, 2.5);
            println!(
                "{:?}, dt = {dt}: {:.4}% centred, {:.4}% same-index",
                s.mass_model,
                100.0 * centred,
                100.0 * naive
            );
        }
    }
}

#[test]
fn constant_torque_trajectory_matches_rk4() {
    for s in [point_mass(), rod()] {
        let u = 3.0;
        let mut p = Pendulum::new(&s).unwrap();
        let mut reference = (0.0, 0.0);
        let per_step = (s.dt / reference::H).round() as usize;
        let mut theta = 0.0_f64;
        let mut prev = 0.0;
        let (mut worst_theta, mut worst_omega) = (0.0_f64, 0.0_f64);
        for k in 0..(s.horizon / s.dt).round() as usize {
            // ODE's step is Störmer-Verlet with the velocity kept at
            // mid-step: the first kick carries the impulse of [0, dt/2]
            // only (as the episode does, see `Swingup`).
            p.step(if k == 0 { 0.5 * u } else { u }, s.dt).unwrap();
            let before = reference.0;
            for _ in 0..per_step {
                reference = reference::rk4(&s, u, reference, s.dt / per_step as f64);
            }
            let (w, omega) = p.angle();
            theta += (w - prev + PI).rem_euclid(2.0 * PI) - PI;
            prev = w;
            worst_theta = worst_theta.max((theta - reference.0).abs());
            // The velocity ODE keeps is the step's mean velocity: compare
            // it with the reference's secant over the step.
            let secant = (reference.0 - before) / s.dt;
            worst_omega = worst_omega.max((omega - secant).abs());
        }
        println!(
            "{:?}, u = {u} N m for {} s: max |Δθ| = {worst_theta:.2e} rad, max |Δθ' vs secant| = {worst_omega:.2e} rad/s (θ(T) = {:.4})",
            s.mass_model, s.horizon, reference.0
        );
        assert!(worst_theta < 1e-3 && worst_omega < 1e-3);
    }
}

/// Policies and torques across the landscape: two- and three-swing
/// attempts, weak and strong actuators, failures.
const CASES: [(f64, f64, f64); 10] = [
    (0.0, 1.0, 4.0),
    (1.0, 1.5, 4.0),
    (1.03, 1.5, 4.6),
    (1.03, 1.5, 3.4),
    (0.63, 1.14, 3.4),
    (0.63, 1.14, 4.0),
    (0.63, 1.14, 4.6),
    (0.3, 1.0, 4.0),
    (1.5, 0.2, 4.0),
    (0.2, 0.4, 3.8),
];

/// Worst |ΔJ/J| against RK4 over [`CASES`], and how many cases disagree in
/// reach or swing count.
fn against_rk4(s: &PendulumSettings, verbose: bool) -> (f64, usize) {
    let mut runner = Swingup::new(s.clone()).unwrap();
    let mut worst = 0.0_f64;
    let mut mismatches = 0;
    for (t1, t2, tau) in CASES {
        let e = runner
            .run_with_torque(&BangBang::new(t1, t2).unwrap(), tau)
            .unwrap();
        let (cost, reached, end, swings) = reference::episode(s, t1, t2, tau);
        let rel = e.cost / cost - 1.0;
        worst = worst.max(rel.abs());
        let end_off = e.time_to_upright.map_or(0.0, |t| (t - end).abs());
        if e.reached != reached || e.swings != swings || end_off > 0.01 {
            mismatches += 1;
        }
        if verbose {
            println!(
                "{:?} [{t1}, {t2}] τ={tau}: ODE J={:.6} reached={} t={:.4} swings={} | RK4 J={cost:.6} reached={reached} t={end:.4} swings={swings} | ΔJ/J={:+.4}%",
                s.mass_model,
                e.cost,
                e.reached,
                e.time_to_upright.unwrap_or(s.horizon),
                e.swings,
                100.0 * rel
            );
        }
    }
    (worst, mismatches)
}

#[test]
fn episodes_match_an_independent_rk4_integration() {
    for s in [point_mass(), rod()] {
        let (worst, mismatches) = against_rk4(&s, true);
        println!("{:?}: worst |ΔJ/J| = {:.4}%", s.mass_model, 100.0 * worst);
        assert!(worst < 0.01, "{worst}");
        assert_eq!(mismatches, 0);
    }
    // How the error grows with the step and the solver (the default is 4 ms,
    // dWorldStep): printed for the notes, the default asserted above.
    for stepper in [Stepper::Exact, Stepper::Quick] {
        for dt in [5e-4, 1e-3, 2e-3, 5e-3, 1e-2] {
            let s = PendulumSettings {
                dt,
                stepper,
                ..point_mass()
            };
            let (worst, mismatches) = against_rk4(&s, false);
            println!(
                "{stepper:?} dt = {dt}: worst |ΔJ/J| = {:.4}%, reach/swing/time mismatches {mismatches}/10",
                100.0 * worst
            );
        }
    }
}

#[test]
fn random_episodes_match_rk4_at_the_default_step() {
    use rand::Rng;
    let s = point_mass();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut runner = Swingup::new(s.clone()).unwrap();
    let (mut worst, mut mismatches, n) = (0.0_f64, 0, 400);
    for _ in 0..n {
        let (t1, t2) = (rng.gen_range(0.0..1.5), rng.gen_range(0.0..1.5));
        let tau = s.draw_torque_max(&mut rng).unwrap();
        let e = runner
            .run_with_torque(&BangBang::new(t1, t2).unwrap(), tau)
            .unwrap();
        let (cost, reached, _, swings) = reference::episode(&s, t1, t2, tau);
        worst = worst.max((e.cost / cost - 1.0).abs());
        if e.reached != reached || e.swings != swings {
            mismatches += 1;
            println!("[{t1}, {t2}] τ={tau}: ODE {e:?}, RK4 reached={reached} swings={swings}");
        }
    }
    println!(
        "{n} random (policy, τ_max) at dt = {}: worst |ΔJ/J| = {:.4}%, reach/swing mismatches {mismatches}",
        s.dt,
        100.0 * worst
    );
    assert!(worst < 1e-3, "{worst}");
    assert_eq!(mismatches, 0);
}

#[test]
fn cost_matches_hand_computations() {
    // A pendulum with no torque stays hanging: J = 0.01 π T exactly.
    let s = point_mass();
    let mut runner = Swingup::new(s.clone()).unwrap();
    let policy = BangBang::new(0.63, 1.14).unwrap();
    let e = runner.run_with_torque(&policy, 0.0).unwrap();
    let hand = ANGLE_WEIGHT * PI * s.horizon;
    println!("τ = 0: J = {} vs 0.01 π T = {hand}", e.cost);
    assert!((e.cost - hand).abs() < 1e-12 * hand);
    assert_eq!((e.reached, e.swings), (false, 0));

    // A 0.2 s episode under +τ: small angles, so θ = (τ/g)(1 − cos √g t)
    // and ∫α = πT − (τ/g)(T − sin(√g T)/√g); the effort is τ² T.
    let short = PendulumSettings {
        horizon: 0.2,
        ..point_mass()
    };
    let (tau, t, g) = (4.0, short.horizon, short.gravity);
    let mut runner = Swingup::new(short).unwrap();
    let e = runner
        .run_with_torque(&BangBang::new(1.5, 1.5).unwrap(), tau)
        .unwrap();
    let deficit = tau / g * (t - (g.sqrt() * t).sin() / g.sqrt());
    let hand = ANGLE_WEIGHT * (PI * t - deficit) + EFFORT_WEIGHT * tau * tau * t;
    let measured_deficit =
        (ANGLE_WEIGHT * PI * t + EFFORT_WEIGHT * tau * tau * t - e.cost) / ANGLE_WEIGHT;
    println!(
        "T = 0.2 s, τ = 4: J = {:.9} vs hand {hand:.9}; ∫(π − α) = {measured_deficit:.6e} vs {deficit:.6e} ({:+.3}%)",
        e.cost,
        100.0 * (measured_deficit / deficit - 1.0)
    );
    assert!((measured_deficit / deficit - 1.0).abs() < 0.01);

    // The trace re-integrated by the trapezoid rule gives the episode's cost.
    let mut runner = Swingup::new(point_mass()).unwrap();
    for (t1, t2, tau) in CASES {
        let (e, trace) = runner
            .run_with_trace(&BangBang::new(t1, t2).unwrap(), tau)
            .unwrap();
        let mut j = 0.0;
        for w in trace.windows(2) {
            let h = w[1].t - w[0].t;
            assert!(h > 0.0);
            let (a, b) = (&w[0], &w[1]);
            j += 0.5 * h * (ANGLE_WEIGHT * (a.alpha + b.alpha))
                + 0.5 * h * EFFORT_WEIGHT * (a.torque.powi(2) + b.torque.powi(2));
            assert!((b.alpha - reference::alpha(b.theta)).abs() < 1e-9);
        }
        let last = trace[trace.len() - 1];
        assert_eq!(last.t, e.time_to_upright.unwrap_or(point_mass().horizon));
        assert!((j - e.cost).abs() < 1e-9 * e.cost, "{j} vs {}", e.cost);
    }
}
