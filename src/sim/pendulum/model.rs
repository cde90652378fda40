//! The pendulum as an ODE model, the integrator under the episode: one
//! body on a hinge, stepped by `dWorldStep` (or `dWorldQuickStep`) with a
//! hinge torque each step.

use super::{MassModel, PendulumError, PendulumSettings, Stepper, HINGE_ERP};
use crate::sim::ode::{Body, Hinge, MassProperties, SimError, World};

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
    /// before (mid-step, in the Störmer-Verlet reading of the
    /// [pendulum module's docs](super)); from hanging down, where gravity
    /// exerts no torque, a first kick of half the step's torque makes the
    /// start second order ([`Swingup`](super::Swingup) does this).
    pub(crate) fn set_state(&mut self, theta: f64, omega: f64) -> Result<(), PendulumError> {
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
    /// to check the hinge reading or the energy independently (the unit
    /// tests do).
    #[cfg(test)]
    pub(crate) fn body_state(&self) -> ([f64; 3], [f64; 3], [f64; 3]) {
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
