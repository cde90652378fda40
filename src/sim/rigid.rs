//! Orientation, external forces and hinge parameters of a [`World`]'s bodies
//! and joints: the part of ODE's body and joint API that articulated robots
//! need beyond [`super::ode`]'s positions and velocities.

use ode_sys as sys;

use super::ode::{Body, Hinge, SimError, World};

/// A hinge's limits and motor, as ODE's joint parameters
/// (`D_ALL_PARAM_NAMES(0)` in `ode/common.h`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum HingeParam {
    /// Lower stop (rad, ≥ −π).
    LoStop(f64),
    /// Upper stop (rad, ≤ π).
    HiStop(f64),
    /// Error reduction at the stops, in [0, 1].
    StopErp(f64),
    /// Constraint force mixing at the stops (softness), ≥ 0.
    StopCfm(f64),
    /// Target speed of the joint motor (rad/s).
    MotorVelocity(f64),
    /// The largest torque the joint motor may apply (N m, ≥ 0, may be
    /// infinite: an unbounded row, solved without LCP pivoting). With a
    /// zero target speed and a finite limit this is Coulomb friction.
    MotorMaxTorque(f64),
    /// Constraint force mixing of the joint motor (rad/s per N m, ≥ 0).
    /// ODE solves the motor row as `ω_next = Vel − CFM τ`, so a positive
    /// CFM makes the motor a viscous drive `τ = (Vel − ω_next) / CFM`,
    /// implicit in the new velocity (ODE user guide, "Soft constraint and
    /// constraint force mixing": a damper of gain kd has CFM = 1/kd).
    MotorCfm(f64),
}

impl World {
    /// The body's orientation as a unit quaternion `[w, x, y, z]`.
    pub fn quaternion(&self, body: Body) -> [f64; 4] {
        // SAFETY: the body is live; ODE returns a pointer to its 4 reals,
        // copied before any further ODE call.
        unsafe {
            let q = sys::dBodyGetQuaternion(self.raw_body(body));
            [*q, *q.add(1), *q.add(2), *q.add(3)]
        }
    }

    /// Sets the body's orientation (`[w, x, y, z]`, normalized here).
    pub fn set_quaternion(&mut self, body: Body, q: [f64; 4]) -> Result<(), SimError> {
        let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
        if !n.is_finite() || n < 1e-12 {
            return Err(SimError::Invalid(format!("quaternion {q:?}")));
        }
        let q = q.map(|v| v / n);
        // SAFETY: the body is live; q holds the 4 reals ODE reads.
        unsafe { sys::dBodySetQuaternion(self.raw_body(body), q.as_ptr()) };
        Ok(())
    }

    /// Sets the body's centre of mass position.
    pub fn set_position(&mut self, body: Body, p: [f64; 3]) {
        // SAFETY: the body is live.
        unsafe { sys::dBodySetPosition(self.raw_body(body), p[0], p[1], p[2]) };
    }

    /// The body's rotation matrix, row-major 3×3 (ODE pads rows to 4).
    pub fn rotation(&self, body: Body) -> [[f64; 3]; 3] {
        // SAFETY: the body is live; ODE returns a pointer to its 12 reals
        // (3 rows of 4), copied before any further ODE call.
        unsafe {
            let r = sys::dBodyGetRotation(self.raw_body(body));
            let row = |i: usize| [*r.add(4 * i), *r.add(4 * i + 1), *r.add(4 * i + 2)];
            [row(0), row(1), row(2)]
        }
    }

    /// Adds a force (N, world frame) at the centre of mass for the next step.
    pub fn add_force(&mut self, body: Body, f: [f64; 3]) {
        // SAFETY: the body is live.
        unsafe { sys::dBodyAddForce(self.raw_body(body), f[0], f[1], f[2]) };
    }

    /// Adds a torque (N m, world frame) for the next step.
    pub fn add_torque(&mut self, body: Body, t: [f64; 3]) {
        // SAFETY: the body is live.
        unsafe { sys::dBodyAddTorque(self.raw_body(body), t[0], t[1], t[2]) };
    }

    /// Sets one of the hinge's limit or motor parameters.
    pub fn set_hinge_param(&mut self, hinge: Hinge, param: HingeParam) -> Result<(), SimError> {
        let (code, value, ok) = match param {
            HingeParam::LoStop(v) => (sys::dParamLoStop, v, v >= -std::f64::consts::PI),
            HingeParam::HiStop(v) => (sys::dParamHiStop, v, v <= std::f64::consts::PI),
            HingeParam::StopErp(v) => (sys::dParamStopERP, v, (0.0..=1.0).contains(&v)),
            HingeParam::StopCfm(v) => (sys::dParamStopCFM, v, v >= 0.0),
            HingeParam::MotorVelocity(v) => (sys::dParamVel, v, true),
            HingeParam::MotorMaxTorque(v) => (sys::dParamFMax, v, v >= 0.0),
            HingeParam::MotorCfm(v) => (sys::dParamCFM, v, v >= 0.0),
        };
        let finite = value.is_finite() || value == f64::INFINITY && code == sys::dParamFMax;
        if !finite || !ok {
            return Err(SimError::Invalid(format!("hinge parameter {param:?}")));
        }
        // SAFETY: the joint is live and a hinge; the code is one of ODE's
        // hinge parameters.
        unsafe { sys::dJointSetHingeParam(self.raw_hinge(hinge), code, value) };
        Ok(())
    }

    /// Sets ODE's global error reduction and constraint force mixing.
    pub fn set_erp_cfm(&mut self, erp: f64, cfm: f64) -> Result<(), SimError> {
        if !(0.0..=1.0).contains(&erp) || !cfm.is_finite() || cfm < 0.0 {
            return Err(SimError::Invalid(format!("world ERP {erp} / CFM {cfm}")));
        }
        // SAFETY: the world is live.
        unsafe {
            sys::dWorldSetERP(self.raw_world(), erp);
            sys::dWorldSetCFM(self.raw_world(), cfm);
        }
        Ok(())
    }
}
