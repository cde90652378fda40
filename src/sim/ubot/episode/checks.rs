//! The failure checks of an episode, run at their fixed places in each
//! step (see the parent module): the robot touching the floor with
//! anything but its wheels, the torso tilted past `failure_tilt`, and the
//! world running away numerically before ODE would abort on it.

use super::{Episode, Progress};
use crate::sim::ubot::UbotError;

/// A body speed (m/s) no uBot episode comes near (the swinging ball peaks
/// near 3 m/s): beyond it the world is running away numerically (a stiff
/// motor at a coarse step grows each step by orders of magnitude), and one
/// more ODE step could overflow a quaternion, which ODE answers by
/// aborting the whole process (`dxNormalize4`). Checked before every step.
pub(super) const MAX_SPEED: f64 = 1e3;

/// The spin (rad/s) bound of [`MAX_SPEED`]'s check; the wheels turn at
/// tens of rad/s.
pub(super) const MAX_SPIN: f64 = 1e4;

impl Episode<'_> {
    /// The ground-contact failure check: the first non-wheel geom touching
    /// the plane.
    pub(super) fn ground_contact(&self) -> Option<&'static str> {
        let r = &self.robot;
        let mut geoms = vec![(r.base_geom, "base"), (r.torso_geom, "torso")];
        for (side, arm) in r.arms.iter().enumerate() {
            let (u, f) = if side == 0 {
                ("l_upper_arm", "l_forearm")
            } else {
                ("r_upper_arm", "r_forearm")
            };
            geoms.push((arm.upper_geom, u));
            geoms.push((arm.fore_geom, f));
        }
        geoms
            .into_iter()
            .find(|(g, _)| !self.cw.collide(*g, self.plane).is_empty())
            .map(|(_, name)| name)
    }

    /// An error when any body moves faster than [`MAX_SPEED`] or spins
    /// faster than [`MAX_SPIN`] (or not finitely).
    pub(super) fn check_motion(&self, p: &Progress) -> Result<(), UbotError> {
        let w = self.cw.world();
        let bodies = self.robot.parts.iter().map(|part| part.body);
        let within = |v: [f64; 3], bound: f64| v.iter().all(|c| c.abs() <= bound);
        let runaway = bodies.chain(self.ball.as_ref().map(|b| b.body)).any(|b| {
            !within(w.linear_velocity(b), MAX_SPEED) || !within(w.angular_velocity(b), MAX_SPIN)
        });
        if runaway {
            return Err(UbotError::Diverged { time: p.time });
        }
        Ok(())
    }

    /// The tilt failure check, keeping the largest tilt seen.
    pub(super) fn tilted_over(&self, p: &mut Progress) -> bool {
        let tilt = self.tilt();
        p.max_tilt = p.max_tilt.max(tilt);
        tilt > self.s.failure_tilt
    }
}
