//! The pendulum task's numbers (the `[objective]` section of a `pendulum`
//! scenario), their physical ranges, the mass model's `l_c` and `I`, and the
//! per-episode draw of `τ_max`.

use rand::Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

use super::PendulumError;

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
    /// ODE step (s); see the [pendulum module's docs](super) for why 4 ms.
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
