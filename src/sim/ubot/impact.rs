//! The impact pendulum (Fig. 5): a 3.3 kg ball on a rigid rod from a pivot
//! above the robot, pulled back to a release angle and let go, so it hits
//! the torso front at the bottom of its swing.
//!
//! The paper gives the momentum just before impact, 9.9 ± 0.8 Ns; each
//! episode draws a target momentum p ~ N(9.9, 0.8²) and releases the ball
//! from the angle that energy conservation says gives it:
//!
//! ```text
//! ½ (m L² + I) ω² = m g L (1 − cos α),   p = m L ω
//! ⇒ cos α = 1 − p² (1 + I / (m L²)) / (2 g L m²)
//! ```
//!
//! (I = ⅖ m ρ² the ball's own inertia). The simulated momentum at first
//! contact is what the episode reports and what the test measures.

use rand::Rng;
use rand_distr::{Distribution, Normal};

use super::super::collision::{ContactWorld, Geom, Shape};
use super::super::ode::{Body, MassProperties, SimError, World};

/// The rig's numbers. Mass from the paper; rod length, ball radius and
/// impact height chosen for a ceiling rig of Fig. 5's proportions (the
/// ball's centre level with the torso's upper middle at the bottom).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rig {
    pub mass: f64,
    pub ball_radius: f64,
    pub rod_length: f64,
    /// Height of the ball's centre at the bottom of the swing (m).
    pub impact_height: f64,
    /// x of the surface the ball hits (the torso front, m).
    pub target_x: f64,
    /// Horizontal gap between ball and target at the bottom (m).
    pub gap: f64,
    pub gravity: f64,
}

impl Rig {
    /// The pivot, above the ball's bottom position.
    pub fn pivot(&self) -> [f64; 3] {
        [
            self.target_x + self.ball_radius + self.gap,
            0.0,
            self.impact_height + self.rod_length,
        ]
    }

    /// `1 + I / (m L²)`: the share of the swing's energy that is rotation
    /// of the ball about its own centre.
    fn inertia_factor(&self) -> f64 {
        1.0 + 0.4 * self.ball_radius.powi(2) / self.rod_length.powi(2)
    }

    /// The largest momentum the rig can give (released from straight up).
    pub fn max_momentum(&self) -> f64 {
        self.mass * (4.0 * self.gravity * self.rod_length / self.inertia_factor()).sqrt()
    }

    /// The release angle (rad from hanging) that gives momentum `p` at the
    /// bottom.
    pub fn release_angle(&self, p: f64) -> Result<f64, SimError> {
        if !p.is_finite() || p <= 0.0 || p >= self.max_momentum() {
            return Err(SimError::Invalid(format!(
                "impact momentum {p} Ns is outside (0, {}) for this rig",
                self.max_momentum()
            )));
        }
        let c = 1.0
            - p * p * self.inertia_factor()
                / (2.0 * self.gravity * self.rod_length * self.mass * self.mass);
        Ok(c.clamp(-1.0, 1.0).acos())
    }

    /// Draws the episode's target momentum from N(mean, std²), redrawn in
    /// the (vanishingly rare) case it falls outside what the rig can give.
    pub fn draw_momentum<R: Rng>(&self, mean: f64, std: f64, rng: &mut R) -> Result<f64, SimError> {
        let normal = Normal::new(mean, std)
            .map_err(|e| SimError::Invalid(format!("impact momentum N({mean}, {std}²): {e}")))?;
        for _ in 0..1000 {
            let p = normal.sample(rng);
            if p > 0.0 && p < self.max_momentum() {
                return Ok(p);
            }
        }
        Err(SimError::Invalid(format!(
            "impact momentum N({mean}, {std}²) is outside what the rig can give"
        )))
    }

    /// Adds the ball at release angle `alpha`, at rest, hinged to the
    /// ceiling; returns its body and collision geom.
    pub fn add(&self, cw: &mut ContactWorld, alpha: f64) -> Result<Ball, SimError> {
        let [px, py, pz] = self.pivot();
        let l = self.rod_length;
        let centre = [px + l * alpha.sin(), py, pz - l * alpha.cos()];
        let r2 = self.ball_radius * self.ball_radius;
        let i = 0.4 * self.mass * r2;
        let props = MassProperties {
            mass: self.mass,
            inertia: [i, i, i, 0.0, 0.0, 0.0],
        };
        let body = cw.world_mut().add_body(props, centre)?;
        cw.world_mut()
            .add_hinge(body, None, self.pivot(), [0.0, 1.0, 0.0])?;
        let geom = cw.add_geom(
            Shape::Sphere {
                radius: self.ball_radius,
            },
            Some(body),
            [0.0; 3],
        )?;
        Ok(Ball { body, geom })
    }
}

/// The swinging ball in a world.
#[derive(Debug, Clone, Copy)]
pub struct Ball {
    pub body: Body,
    pub geom: Geom,
}

impl Ball {
    /// Its linear momentum's magnitude (Ns).
    pub fn momentum(&self, world: &World, mass: f64) -> f64 {
        let v = world.linear_velocity(self.body);
        mass * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use super::super::UbotSettings;
    use super::*;

    /// Swings the ball alone (the torso replaced by a fixed box with the same
    /// front face) from release angle `alpha` and returns its momentum at the
    /// first step that finds it touching the box: the same build and the same
    /// contact test as an episode, without the robot.
    fn swing_momentum(rig: &Rig, alpha: f64, dt: f64) -> Result<f64, SimError> {
        let mut cw = ContactWorld::new(World::new(rig.gravity)?)?;
        let ball = rig.add(&mut cw, alpha)?;
        let wall = cw.add_geom(
            Shape::Cuboid {
                sides: [0.2, 0.3, 0.3],
            },
            None,
            [rig.target_x - 0.1, 0.0, rig.impact_height],
        )?;
        let max_steps = (10.0 / dt).ceil() as usize;
        for _ in 0..max_steps {
            if !cw.collide(ball.geom, wall).is_empty() {
                return Ok(ball.momentum(cw.world(), rig.mass));
            }
            cw.world_mut().step(dt)?;
        }
        Err(SimError::Invalid(format!(
            "the ball released at {alpha} rad never reached the target"
        )))
    }

    #[test]
    fn impact_momentum_matches_the_paper() {
        let s = UbotSettings::default();
        let rig = s.impact_rig();
        let mut rng = ChaCha8Rng::seed_from_u64(2012);
        let ps: Vec<f64> = (0..1000)
            .map(|_| {
                let target = rig
                    .draw_momentum(s.impact_momentum_mean, s.impact_momentum_std, &mut rng)
                    .unwrap();
                swing_momentum(&rig, rig.release_angle(target).unwrap(), s.dt).unwrap()
            })
            .collect();
        let n = ps.len() as f64;
        let mean = ps.iter().sum::<f64>() / n;
        let std = (ps.iter().map(|p| (p - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        assert!((mean - 9.9).abs() <= 0.1, "mean {mean}");
        assert!((std - 0.8).abs() <= 0.1, "std {std}");
    }
}
