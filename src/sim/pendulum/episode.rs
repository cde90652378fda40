//! One swing-up episode: the bang-bang torque applied as the impulse of
//! each step's window, eq. 20's cost integrated along the way, the
//! crossing of the termination angle interpolated inside its step, the
//! swings counted; and [`run_many`] for a batch over rayon's threads.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;
use std::f64::consts::PI;

use super::{BangBang, Pendulum, PendulumError, PendulumSettings, ANGLE_WEIGHT, EFFORT_WEIGHT};

/// The outcome of one swing-up episode.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Episode {
    /// Eq. 20: `J = ∫ 0.01 α(t) + 0.0001 u(t)² dt` from 0 to the end of the
    /// episode (the horizon, or the moment `α` first falls below the
    /// termination angle).
    pub cost: f64,
    /// Whether `α` fell below the termination angle within the horizon.
    pub reached: bool,
    /// When it did (s), interpolated inside the step.
    pub time_to_upright: Option<f64>,
    /// The number of swings: maximal stretches of one direction of motion
    /// (sign of `θ'`) from the start to the end of the episode, i.e. the
    /// reversals of the angular velocity plus one (0 if it never moved). A
    /// swing-up on the first swing counts 1; the paper's two-swing policies
    /// (`[0, 1]`: back, then up; `[1, 1.5]`: out, then up the other way)
    /// count 2. An episode that fails counts all swings up to the horizon.
    pub swings: u32,
    /// This episode's maximum torque (N m).
    pub torque_max: f64,
}

/// The state at one instant of an episode (for Fig. 4).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TracePoint {
    /// Time (s).
    pub t: f64,
    /// Angle from hanging down, unwrapped (rad): ±π is upright.
    pub theta: f64,
    /// Angular velocity (rad/s): ODE's, i.e. the mean over the step that
    /// ended at `t` (0 at `t = 0`).
    pub omega: f64,
    /// Angle from upright `α ∈ [0, π]` (rad).
    pub alpha: f64,
    /// The policy's torque `u(t)` (N m).
    pub torque: f64,
}

/// Runs swing-up episodes on one reusable ODE world (one per thread).
#[derive(Debug)]
pub struct Swingup {
    settings: PendulumSettings,
    model: Pendulum,
}

impl Swingup {
    pub fn new(settings: PendulumSettings) -> Result<Self, PendulumError> {
        let model = Pendulum::new(&settings)?;
        Ok(Self { settings, model })
    }

    pub fn settings(&self) -> &PendulumSettings {
        &self.settings
    }

    /// One episode with `τ_max` drawn from `rng` (exactly one normal draw).
    pub fn run<R: Rng + ?Sized>(
        &mut self,
        policy: &BangBang,
        rng: &mut R,
    ) -> Result<Episode, PendulumError> {
        let torque_max = self.settings.draw_torque_max(rng)?;
        self.simulate(policy, torque_max, None)
    }

    /// One episode with a given `τ_max` (deterministic).
    ///
    /// Public for the benches and the integration tests only.
    #[doc(hidden)]
    pub fn run_with_torque(
        &mut self,
        policy: &BangBang,
        torque_max: f64,
    ) -> Result<Episode, PendulumError> {
        self.simulate(policy, torque_max, None)
    }

    /// One episode with a given `τ_max`, and its state after every step
    /// (from `t = 0` to the end, the last point at the interpolated end).
    pub fn run_with_trace(
        &mut self,
        policy: &BangBang,
        torque_max: f64,
    ) -> Result<(Episode, Vec<TracePoint>), PendulumError> {
        let mut trace = Vec::new();
        let episode = self.simulate(policy, torque_max, Some(&mut trace))?;
        Ok((episode, trace))
    }

    fn simulate(
        &mut self,
        policy: &BangBang,
        torque_max: f64,
        mut trace: Option<&mut Vec<TracePoint>>,
    ) -> Result<Episode, PendulumError> {
        if !torque_max.is_finite() {
            return Err(PendulumError::TorqueNotFinite(torque_max));
        }
        let s = &self.settings;
        let (dt, horizon, threshold) = (s.dt, s.horizon, s.termination_angle);
        self.model.reset()?;
        let (mut wrapped, mut omega) = self.model.angle();
        let mut theta = wrapped;
        let mut alpha = from_upright(wrapped);
        let mut record = |t: f64, theta: f64, omega: f64, alpha: f64| {
            if let Some(trace) = trace.as_deref_mut() {
                trace.push(TracePoint {
                    t,
                    theta,
                    omega,
                    alpha,
                    torque: torque_max * policy.direction(t),
                });
            }
        };
        record(0.0, theta, omega, alpha);

        let mut angle_integral = 0.0;
        let mut direction = 0.0_f64;
        let mut reversals = 0_u32;
        let mut end = horizon;
        let mut reached = false;
        let steps = (horizon / dt - 1e-9).ceil() as u64;
        for k in 0..steps {
            let t0 = k as f64 * dt;
            let t1 = ((k + 1) as f64 * dt).min(horizon);
            let h = t1 - t0;
            if h <= 0.0 {
                break;
            }
            // ODE's step kicks the velocity with the forces at the step's
            // start, then drifts the position with the new velocity: the
            // velocity it keeps is the one of mid-step (Störmer-Verlet), so
            // the kick at t0 stands for the impulse over [t0 - dt/2, t0 + dt/2]
            // (none before t = 0). Starting hanging at rest, gravity exerts
            // no torque at t = 0, so no half-kick start is needed.
            let window = (t0 - 0.5 * dt).max(0.0)..(t0 + 0.5 * dt).min(horizon);
            let impulse = torque_max * policy.integral(window.start, window.end);
            self.model.step(impulse / h, h)?;
            let (new_wrapped, new_omega) = self.model.angle();
            if !(new_wrapped.is_finite() && new_omega.is_finite()) {
                return Err(PendulumError::Diverged(t1));
            }
            let new_theta = theta + wrap(new_wrapped - wrapped);
            let new_alpha = from_upright(new_wrapped);
            if new_omega != 0.0 && new_omega.signum() != direction {
                if direction != 0.0 {
                    reversals += 1;
                }
                direction = new_omega.signum();
            }
            if new_alpha < threshold {
                // α ≥ threshold > α_new: the crossing lies inside the step.
                let f = (alpha - threshold) / (alpha - new_alpha);
                angle_integral += 0.5 * (alpha + threshold) * f * h;
                end = t0 + f * h;
                reached = true;
                record(
                    end,
                    theta + f * (new_theta - theta),
                    omega + f * (new_omega - omega),
                    threshold,
                );
                break;
            }
            angle_integral += 0.5 * (alpha + new_alpha) * h;
            (wrapped, omega, theta, alpha) = (new_wrapped, new_omega, new_theta, new_alpha);
            record(t1, theta, omega, alpha);
        }
        // |u(t)| = τ_max at every instant of a bang-bang policy.
        let effort_integral = torque_max * torque_max * end;
        Ok(Episode {
            cost: ANGLE_WEIGHT * angle_integral + EFFORT_WEIGHT * effort_integral,
            reached,
            time_to_upright: reached.then_some(end),
            swings: if direction == 0.0 { 0 } else { reversals + 1 },
            torque_max,
        })
    }
}

/// Runs each `(policy, seed)` job as one episode whose `τ_max` comes from
/// `ChaCha8Rng::seed_from_u64(seed)`, in parallel (one [`Swingup`] and its
/// world per rayon worker: the pendulum does no collision detection, see
/// [`crate::sim`]). The result is in job order and the same whatever the
/// number of threads.
pub fn run_many(
    settings: &PendulumSettings,
    jobs: &[(BangBang, u64)],
) -> Result<Vec<Episode>, PendulumError> {
    settings.validate()?;
    jobs.par_iter()
        .map_init(
            || Swingup::new(settings.clone()),
            |runner, (policy, seed)| {
                let runner = runner.as_mut().map_err(|e| e.clone())?;
                runner.run(policy, &mut ChaCha8Rng::seed_from_u64(*seed))
            },
        )
        .collect()
}

/// `x` wrapped to `[−π, π]`.
fn wrap(x: f64) -> f64 {
    (x + PI).rem_euclid(2.0 * PI) - PI
}

/// The angle from upright `α ∈ [0, π]` of a pendulum at `θ` from hanging
/// down.
fn from_upright(theta: f64) -> f64 {
    PI - wrap(theta).abs()
}
