//! The noisy pendulum of the paper's §IV.B (Fig. 2-4): swing-up with an
//! actuator whose maximum torque `τ_max ~ N(4, 0.3²)` N m is drawn once per
//! episode, under a bang-bang policy `θ = [t₁, t₂]`, scored by eq. 20.
//!
//! Three layers, each usable alone:
//! - [`Pendulum`]: the ODE model, one body on a hinge to the static world,
//!   with a torque applied at the hinge each step;
//! - [`BangBang`]: the policy, `u(t) = +τ_max` for `t ≤ t₁`, `−τ_max` for
//!   `t₁ < t ≤ t₁ + t₂`, `+τ_max` after;
//! - [`Swingup`]: one episode (eq. 20's cost, whether and when it reached
//!   upright, how many swings it took), with [`run_many`] for a batch over
//!   rayon's threads.
//!
//! # Step size and accuracy
//!
//! ODE's `dWorldStep` kicks the velocity with the step's forces, then moves
//! the position with the new velocity (semi-implicit Euler). Read with the
//! velocity belonging to mid-step, that is Störmer-Verlet, second order in
//! the positions, provided the kick at `t` carries the impulse of
//! `[t − dt/2, t + dt/2]`; [`Swingup`] applies exactly that (so a torque
//! switch inside a window counts by the fraction it covers), sets the
//! hinge's error reduction to [`HINGE_ERP`], and interpolates the moment
//! `α` crosses the termination angle inside the step.
//!
//! The default `dt = 4 ms` (875 steps for T = 3.5 s) was chosen by
//! `tests/pendulum_physics.rs` against an independent RK4 integration of
//! `θ'' = (u − m g l_c sin θ)/I` at `h = 10⁻⁴ s`: eq. 20's cost agrees
//! within 0.006% on 400 random (policy, τ_max) pairs and within 0.021%
//! (uniform rod) on 10 fixed ones, with the same reach and swing counts;
//! the energy of a free swing from 2.5 rad stays within 0.033% (point mass)
//! and 0.068% (rod) over 10 s, where 5 ms would give 0.11% for the rod.
//! Numbers and commands: `/work/notes/6.md`.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

use super::ode::{Body, Hinge, MassProperties, SimError, World};

/// Weight of the angle term `0.01 α(t)` of eq. 20 (per rad s).
pub const ANGLE_WEIGHT: f64 = 0.01;
/// Weight of the effort term `0.0001 u(t)²` of eq. 20 (per N² m² s).
pub const EFFORT_WEIGHT: f64 = 0.0001;
/// ODE's error reduction parameter for the pendulum's world: the hinge's
/// position error is corrected fully in the next step. ODE's default (0.2)
/// leaves the drift of each step to linger, which measured as an O(dt)
/// energy error (0.70% over 10 s at dt = 5 ms, vs 0.05% with 1.0); the
/// manual's caution about ERP = 1 concerns approximate (iterative or
/// many-joint) solves, not one hinge under `dWorldStep`.
pub const HINGE_ERP: f64 = 1.0;
/// The box of each switching time `t₁, t₂` (s), from §IV.B.
pub const SWITCH_BOUNDS: [f64; 2] = [0.0, 1.5];

/// How the pendulum's mass is distributed along its length.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum MassModel {
    /// All the mass at the tip: `l_c = l`, inertia about the hinge `m l²`
    /// (the default; the paper gives only `l` and `m`).
    #[default]
    PointMass,
    /// A thin uniform rod: `l_c = l/2`, inertia about the hinge `m l²/3`.
    UniformRod,
}

/// Which ODE solver advances the world.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Stepper {
    /// `dWorldStep`: the exact (Dantzig LCP) constraint solver.
    #[default]
    Exact,
    /// `dWorldQuickStep`: the iterative solver. Same results to 1e-11 for
    /// this one-hinge model but 2-3x slower per step (measured in
    /// `benches/pendulum.rs`), and not bit-reproducible across worker
    /// counts: its warm start carries over from the previous episode run on
    /// the same world (measured: costs differing in the 15th digit). Not the
    /// default.
    Quick,
}

/// Every number of the pendulum task: the `[objective]` section of a
/// `pendulum` scenario (see [`crate::reference::scenario`]).
/// Missing keys take the paper's values; unknown keys are an error.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct PendulumSettings {
    /// Mean of the per-episode maximum torque `τ_max` (N m).
    pub torque_mean: f64,
    /// Standard deviation of `τ_max` (N m); 0 makes the task deterministic.
    pub torque_std: f64,
    /// Pendulum length `l` (m).
    pub length: f64,
    /// Pendulum mass `m` (kg).
    pub mass: f64,
    /// How the mass is distributed.
    pub mass_model: MassModel,
    /// Episode length `T` (s).
    pub horizon: f64,
    /// The episode ends (and eq. 20's integral stops) once the angle from
    /// upright `α` falls below this (rad).
    pub termination_angle: f64,
    /// ODE step (s); see the module docs for why 4 ms.
    pub dt: f64,
    /// Gravitational acceleration (m/s²).
    pub gravity: f64,
    /// The ODE solver.
    pub stepper: Stepper,
}

impl Default for PendulumSettings {
    fn default() -> Self {
        Self {
            torque_mean: 4.0,
            torque_std: 0.3,
            length: 1.0,
            mass: 1.0,
            mass_model: MassModel::PointMass,
            horizon: 3.5,
            termination_angle: 0.1,
            dt: 4e-3,
            gravity: 9.81,
            stepper: Stepper::Exact,
        }
    }
}

/// What can be wrong with a pendulum setting, policy or episode.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum PendulumError {
    #[error("pendulum setting `{name}` = {value:?}: must be {requirement}")]
    Setting {
        name: &'static str,
        value: f64,
        requirement: &'static str,
    },
    #[error("bang-bang policy needs 2 parameters [t1, t2], got {0}")]
    PolicyLength(usize),
    #[error("policy parameter {name} = {value} is not finite")]
    PolicyNotFinite { name: &'static str, value: f64 },
    #[error("policy parameter {name} = {value:?} s is outside [{}, {}] s", SWITCH_BOUNDS[0], SWITCH_BOUNDS[1])]
    PolicyOutOfBounds { name: &'static str, value: f64 },
    #[error("maximum torque {0} N m is not finite")]
    TorqueNotFinite(f64),
    #[error("the pendulum state became non-finite at t = {0} s")]
    Diverged(f64),
    #[error(transparent)]
    Sim(#[from] SimError),
}

impl PendulumSettings {
    /// Checks every number against a physical range, naming the first bad
    /// one. The ranges cover any bench pendulum with room to spare, and keep
    /// the angular acceleration (torque or gravity over inertia) and the
    /// step count bounded, so that no setting that passes can drive ODE's
    /// state to infinity: ODE aborts the whole process then (`torque_std =
    /// 1e200` or `mass = 1e-300` did, inside `dxNormalize4`).
    pub fn validate(&self) -> Result<(), PendulumError> {
        let check = |name, value: f64, ok: bool, requirement| {
            if value.is_finite() && ok {
                Ok(())
            } else {
                Err(PendulumError::Setting {
                    name,
                    value,
                    requirement,
                })
            }
        };
        let within = |name, value: f64, low: f64, high: f64, requirement| {
            check(name, value, (low..=high).contains(&value), requirement)
        };
        within(
            "torque_mean",
            self.torque_mean,
            -1e3,
            1e3,
            "in [-1000, 1000] N m",
        )?;
        within("torque_std", self.torque_std, 0.0, 1e3, "in [0, 1000] N m")?;
        within("length", self.length, 1e-2, 1e2, "in [0.01, 100] m")?;
        within("mass", self.mass, 1e-3, 1e3, "in [0.001, 1000] kg")?;
        within("horizon", self.horizon, 1e-3, 1e2, "in [0.001, 100] s")?;
        check(
            "termination_angle",
            self.termination_angle,
            self.termination_angle > 0.0 && self.termination_angle < PI,
            "in (0, pi)",
        )?;
        check(
            "dt",
            self.dt,
            (1e-5..=0.05).contains(&self.dt) && self.dt <= self.horizon,
            "in [1e-5, 0.05] s and <= horizon",
        )?;
        within("gravity", self.gravity, 0.0, 1e2, "in [0, 100] m/s^2")?;
        Ok(())
    }

    /// Distance `l_c` from the hinge to the centre of mass (m).
    pub fn com_distance(&self) -> f64 {
        match self.mass_model {
            MassModel::PointMass => self.length,
            MassModel::UniformRod => self.length / 2.0,
        }
    }

    /// Moment of inertia `I` about the hinge (kg m²).
    pub fn hinge_inertia(&self) -> f64 {
        let ml2 = self.mass * self.length * self.length;
        match self.mass_model {
            MassModel::PointMass => ml2,
            MassModel::UniformRod => ml2 / 3.0,
        }
    }

    /// Draws one episode's `τ_max` from `N(torque_mean, torque_std²)`
    /// (one normal draw from `rng`; no truncation: a negative draw, 13 std
    /// below the default mean, would just flip the policy's sign).
    pub fn draw_torque_max<R: Rng + ?Sized>(&self, rng: &mut R) -> Result<f64, PendulumError> {
        let normal =
            Normal::new(self.torque_mean, self.torque_std).map_err(|_| PendulumError::Setting {
                name: "torque_std",
                value: self.torque_std,
                requirement: "finite and >= 0",
            })?;
        Ok(normal.sample(rng))
    }
}

/// The bang-bang policy `θ = [t₁, t₂] ∈ [0, 1.5]²` of §IV.B.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BangBang {
    t1: f64,
    t2: f64,
}

impl BangBang {
    /// A policy, if both switching times are finite and in [`SWITCH_BOUNDS`].
    pub fn new(t1: f64, t2: f64) -> Result<Self, PendulumError> {
        for (name, value) in [("t1", t1), ("t2", t2)] {
            if !value.is_finite() {
                return Err(PendulumError::PolicyNotFinite { name, value });
            }
            if !(SWITCH_BOUNDS[0]..=SWITCH_BOUNDS[1]).contains(&value) {
                return Err(PendulumError::PolicyOutOfBounds { name, value });
            }
        }
        Ok(Self { t1, t2 })
    }

    /// A policy from an optimizer's parameter vector `[t₁, t₂]`.
    pub fn from_params(theta: &[f64]) -> Result<Self, PendulumError> {
        match *theta {
            [t1, t2] => Self::new(t1, t2),
            _ => Err(PendulumError::PolicyLength(theta.len())),
        }
    }

    pub fn t1(&self) -> f64 {
        self.t1
    }

    pub fn t2(&self) -> f64 {
        self.t2
    }

    /// The sign of `u(t)`: +1 for `t ≤ t₁`, −1 for `t₁ < t ≤ t₁ + t₂`, +1
    /// after.
    pub fn direction(&self, t: f64) -> f64 {
        if t > self.t1 && t <= self.t1 + self.t2 {
            -1.0
        } else {
            1.0
        }
    }

    /// `∫ₐᵇ direction(t) dt` (`a ≤ b`): with it a switch inside a step
    /// counts by the fraction of the step it covers.
    pub fn integral(&self, a: f64, b: f64) -> f64 {
        let reversed = (b.min(self.t1 + self.t2) - a.max(self.t1)).max(0.0);
        (b - a) - 2.0 * reversed
    }
}

/// The pendulum as an ODE model: one body on a hinge (axis `y`) at the
/// origin, gravity along `−z`; angle `θ` from hanging straight down, positive
/// with a positive hinge torque, so `I θ'' = u − m g l_c sin θ`.
#[derive(Debug)]
pub struct Pendulum {
    world: World,
    body: Body,
    mass: MassProperties,
    hinge: Hinge,
    com: f64,
    stepper: Stepper,
}

impl Pendulum {
    /// The model hanging straight down at rest.
    pub fn new(settings: &PendulumSettings) -> Result<Self, PendulumError> {
        settings.validate()?;
        let mut world = World::new(settings.gravity)?;
        world.set_erp(HINGE_ERP)?;
        let (m, l) = (settings.mass, settings.length);
        // The ODE body sits at l/2 for both models. Only its mass moment
        // `m_b d` (gravity) and its inertia about the hinge `m_b d² + I_c`
        // enter θ's equation, and the hinge removes the other two rotations,
        // so the point mass is stood in for by a body of mass 2m at l/2 with
        // its own inertia m l²/2: the same m l, the same m l², but a
        // well-conditioned body (a literal point mass, with a near-zero own
        // inertia, makes dWorldQuickStep diverge within 0.2 s).
        let com = l / 2.0;
        let (body_mass, own_inertia) = match settings.mass_model {
            MassModel::PointMass => (2.0 * m, m * l * l / 2.0),
            MassModel::UniformRod => (m, m * l * l / 12.0),
        };
        let i = own_inertia;
        let mass = MassProperties {
            mass: body_mass,
            inertia: [i, i, i, 0.0, 0.0, 0.0],
        };
        let body = world.add_body(mass, [0.0, 0.0, -com])?;
        let hinge = world.add_hinge(body, None, [0.0; 3], [0.0, 1.0, 0.0])?;
        Ok(Self {
            world,
            body,
            mass,
            hinge,
            com,
            stepper: settings.stepper,
        })
    }

    /// Back to hanging straight down at rest (no new world is built).
    pub fn reset(&mut self) -> Result<(), PendulumError> {
        self.set_state(0.0, 0.0)
    }

    /// Puts the pendulum at angle `theta` (rad from hanging down) turning at
    /// `omega` (rad/s). ODE takes this velocity as the one of the step just
    /// before (mid-step, in the Störmer-Verlet reading of the module docs);
    /// from hanging down, where gravity exerts no torque, a first kick of
    /// half the step's torque makes the start second order ([`Swingup`]
    /// does this).
    pub fn set_state(&mut self, theta: f64, omega: f64) -> Result<(), PendulumError> {
        if !(theta.is_finite() && omega.is_finite()) {
            return Err(PendulumError::Sim(SimError::Invalid(format!(
                "pendulum state theta = {theta}, omega = {omega}"
            ))));
        }
        let (s, c) = theta.sin_cos();
        let (sh, ch) = (theta / 2.0).sin_cos();
        // A rotation by θ about +y carries the body's centre (0, 0, −d) to
        // (−d sin θ, 0, −d cos θ).
        self.world.set_pose(
            self.body,
            [-self.com * s, 0.0, -self.com * c],
            [ch, 0.0, sh, 0.0],
        )?;
        self.world.set_linear_velocity(
            self.body,
            [-self.com * c * omega, 0.0, self.com * s * omega],
        );
        self.world
            .set_angular_velocity(self.body, [0.0, omega, 0.0]);
        Ok(())
    }

    /// `(θ, θ')`: the hinge angle from hanging down, wrapped to `[−π, π]`,
    /// and its rate (rad/s).
    pub fn angle(&self) -> (f64, f64) {
        self.world.hinge_angle(self.hinge)
    }

    /// The body's position, linear and angular velocity (world frame), e.g.
    /// to check the hinge reading or the energy independently.
    pub fn body_state(&self) -> ([f64; 3], [f64; 3], [f64; 3]) {
        (
            self.world.position(self.body),
            self.world.linear_velocity(self.body),
            self.world.angular_velocity(self.body),
        )
    }

    /// The ODE body's mass and its inertia about its own centre (see
    /// [`Pendulum::new`] for the point mass's stand-in body).
    pub fn body_mass(&self) -> MassProperties {
        self.mass
    }

    /// Applies `torque` (N m) at the hinge for one step of `dt` seconds.
    pub fn step(&mut self, torque: f64, dt: f64) -> Result<(), PendulumError> {
        self.world.add_hinge_torque(self.hinge, torque);
        match self.stepper {
            Stepper::Exact => self.world.step(dt)?,
            Stepper::Quick => self.world.quick_step(dt)?,
        }
        Ok(())
    }
}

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
