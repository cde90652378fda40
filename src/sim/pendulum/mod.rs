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
//! The default `dt = 4 ms` (875 steps for T = 3.5 s) was chosen by the
//! unit tests in `src/sim/pendulum/tests.rs` against an independent RK4
//! integration of `θ'' = (u − m g l_c sin θ)/I` at `h = 10⁻⁴ s`: eq. 20's
//! cost agrees within 0.006% on 400 random (policy, τ_max) pairs and
//! within 0.021% (uniform rod) on 10 fixed ones, with the same reach and
//! swing counts; the energy of a free swing from 2.5 rad stays within
//! 0.033% (point mass) and 0.068% (rod) over 10 s, where 5 ms would give
//! 0.11% for the rod.
//! Numbers and commands: `/work/notes/6.md`.
//!
//! This module owns the weights of eq. 20, the policy and the errors;
//! `settings` owns the task's numbers and their ranges, `model` the ODE
//! model (the integrator), `episode` one swing-up scored by eq. 20.

mod episode;
mod model;
mod settings;
#[cfg(test)]
mod tests;

pub use episode::{run_many, Episode, Swingup, TracePoint};
pub use model::Pendulum;
pub use settings::{MassModel, PendulumSettings, Stepper};

use super::ode::SimError;

/// Weight of the angle term `0.01 α(t)` of eq. 20 (per rad s).
pub(crate) const ANGLE_WEIGHT: f64 = 0.01;
/// Weight of the effort term `0.0001 u(t)²` of eq. 20 (per N² m² s).
pub(crate) const EFFORT_WEIGHT: f64 = 0.0001;
/// ODE's error reduction parameter for the pendulum's world: the hinge's
/// position error is corrected fully in the next step. ODE's default (0.2)
/// leaves the drift of each step to linger, which measured as an O(dt)
/// energy error (0.70% over 10 s at dt = 5 ms, vs 0.05% with 1.0); the
/// manual's caution about ERP = 1 concerns approximate (iterative or
/// many-joint) solves, not one hinge under `dWorldStep`.
pub const HINGE_ERP: f64 = 1.0;
/// The box of each switching time `t₁, t₂` (s), from §IV.B.
pub const SWITCH_BOUNDS: [f64; 2] = [0.0, 1.5];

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
