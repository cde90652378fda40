//! The uBot-5's rigid bodies, joints and collision geometry in ODE, with
//! every dimension and mass in one place ([`Dimensions::UBOT5`]).
//!
//! Frame: x forward (towards the impact pendulum), y to the robot's left,
//! z up; the axle sits on the y axis at wheel-radius height. The bodies are
//! built in the *zero configuration* (upright, trunk straight, both arms
//! hanging straight down), the joints are attached there (so every hinge
//! angle reads 0 in it), and then [`Robot::pose`] moves every body to the
//! episode's initial configuration by forward kinematics.

use nalgebra::{Isometry3, Point3, Translation3, Unit, UnitQuaternion, Vector3};

use super::super::collision::{ContactWorld, Geom, Shape};
use super::super::ode::{Body, Hinge, MassProperties, SimError};
use super::super::rigid::HingeParam;
use super::lqr::PlanarModel;

/// A box-shaped link in the zero configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Link {
    pub mass: f64,
    /// Side lengths (m) along x, y, z in the zero configuration.
    pub sides: [f64; 3],
    /// Centre of mass in the zero configuration (m); for arm links, of the
    /// left arm (the right arm is its mirror image in the x-z plane).
    pub center: [f64; 3],
}

/// Every number of the robot's body. Sources: the paper (total mass 19 kg,
/// 60 cm tall, torso "roughly similar to a small adult human in scale",
/// Fig. 5) and, where the paper is silent, plausible values for the uBot-5
/// as pictured (two 20 cm wheels under a battery-laden base, a torso about
/// 30 cm wide, arms of about 45 cm reach); the mass split is a choice that
/// sums to 19 kg with most of it in the base and torso.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dimensions {
    pub wheel_radius: f64,
    pub wheel_mass: f64,
    /// Lateral distance of each wheel centre from the midline (m).
    pub wheel_track_half: f64,
    /// Base: motors, batteries, the trunk motor (bottom 8 cm above ground).
    pub base: Link,
    /// Torso: shoulders, arm drives, electronics; top at 60 cm.
    pub torso: Link,
    /// Height of the trunk (torso yaw) joint (m).
    pub trunk_height: f64,
    /// Left shoulder joint centre (m).
    pub shoulder: [f64; 3],
    /// The two small links between the shoulder's pitch, roll and yaw axes.
    pub shoulder_link: Link,
    pub upper_arm: Link,
    pub forearm: Link,
    /// Left elbow joint centre (m).
    pub elbow: [f64; 3],
}

impl Dimensions {
    pub const UBOT5: Dimensions = Dimensions {
        wheel_radius: 0.10,
        wheel_mass: 1.2,
        wheel_track_half: 0.17,
        base: Link {
            mass: 5.2,
            sides: [0.16, 0.26, 0.18],
            center: [0.0, 0.0, 0.17],
        },
        torso: Link {
            mass: 7.0,
            sides: [0.16, 0.30, 0.33],
            center: [0.0, 0.0, 0.435],
        },
        trunk_height: 0.265,
        shoulder: [0.0, 0.19, 0.55],
        shoulder_link: Link {
            mass: 0.15,
            sides: [0.04, 0.04, 0.04],
            center: [0.0, 0.19, 0.55],
        },
        upper_arm: Link {
            mass: 1.0,
            sides: [0.06, 0.06, 0.22],
            center: [0.0, 0.19, 0.44],
        },
        forearm: Link {
            mass: 0.9,
            sides: [0.05, 0.05, 0.22],
            center: [0.0, 0.19, 0.22],
        },
        elbow: [0.0, 0.19, 0.33],
    };

    /// Total mass (kg): 19.0 for the uBot-5.
    pub fn total_mass(&self) -> f64 {
        2.0 * self.wheel_mass
            + self.base.mass
            + self.torso.mass
            + 2.0 * (2.0 * self.shoulder_link.mass + self.upper_arm.mass + self.forearm.mass)
    }
}

/// Joint limits of the LEFT arm (rad, relative to hanging straight down;
/// the right arm's roll and yaw limits are mirrored). Shoulder pitch is
/// negative raising the arm forward and on up over the head (stopping short
/// of ±π, where ODE's hinge angle wraps); roll is positive abducting; yaw
/// is positive turning the bent forearm outward; elbow is negative flexing.
pub const LEFT_LIMITS: [(f64, f64); 4] = [(-3.0, 0.6), (-0.3, 1.6), (-1.3, 1.3), (-2.4, 0.0)];

/// The nominal LEFT arm configuration (the mean of the initial
/// configurations, and where retraction goes): upper arms raised about 60°
/// forward, forearms bent up further, slightly abducted.
pub const LEFT_NOMINAL: [f64; 4] = [-1.1, 0.15, 0.0, -0.8];

/// The mirror factor of each joint (pitch joints are the same on both
/// sides, roll and yaw flip sign).
pub const MIRROR: [f64; 4] = [1.0, -1.0, -1.0, 1.0];

/// Limits of arm `side` (0 left, 1 right), joint `j`.
pub fn limits(side: usize, j: usize) -> (f64, f64) {
    let (lo, hi) = LEFT_LIMITS[j];
    if side == 0 || MIRROR[j] > 0.0 {
        (lo, hi)
    } else {
        (-hi, -lo)
    }
}

/// Nominal angle of arm `side`, joint `j`.
pub fn nominal(side: usize, j: usize) -> f64 {
    if side == 0 {
        LEFT_NOMINAL[j]
    } else {
        MIRROR[j] * LEFT_NOMINAL[j]
    }
}

/// One arm's bodies, joints and ground-contact geoms.
#[derive(Debug, Clone, Copy)]
pub struct Arm {
    /// pitch link, roll link, upper arm, forearm.
    pub bodies: [Body; 4],
    pub joints: [Hinge; 4],
    pub upper_geom: Geom,
    pub fore_geom: Geom,
}

/// The robot in a [`ContactWorld`].
#[derive(Debug, Clone)]
pub struct Robot {
    pub dims: Dimensions,
    pub base: Body,
    pub torso: Body,
    pub wheels: [Body; 2],
    pub wheel_joints: [Hinge; 2],
    pub trunk: Hinge,
    pub arms: [Arm; 2],
    pub wheel_geoms: [Geom; 2],
    pub base_geom: Geom,
    pub torso_geom: Geom,
    /// Every body with its zero-configuration box (for poses and traces).
    pub parts: Vec<Part>,
}

/// A body of the robot and its box in the zero configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Part {
    pub name: &'static str,
    pub body: Body,
    pub mass: f64,
    /// Centre (m) in the zero configuration.
    pub center: [f64; 3],
    /// Box side lengths (m) along the body's axes.
    pub sides: [f64; 3],
}

fn mirror(p: [f64; 3], side: usize) -> [f64; 3] {
    if side == 0 {
        p
    } else {
        [p[0], -p[1], p[2]]
    }
}

impl Robot {
    /// Builds the robot in the zero configuration, with joint limits,
    /// trunk lock and collision geoms.
    pub fn build(cw: &mut ContactWorld, dims: Dimensions) -> Result<Self, SimError> {
        let mut parts = Vec::new();
        let add_link = |cw: &mut ContactWorld,
                        parts: &mut Vec<Part>,
                        name: &'static str,
                        link: Link,
                        side: usize|
         -> Result<Body, SimError> {
            let c = mirror(link.center, side);
            let b = cw
                .world_mut()
                .add_body(MassProperties::cuboid(link.mass, link.sides), c)?;
            parts.push(Part {
                name,
                body: b,
                mass: link.mass,
                center: c,
                sides: link.sides,
            });
            Ok(b)
        };
        let base = add_link(cw, &mut parts, "base", dims.base, 0)?;
        let torso = add_link(cw, &mut parts, "torso", dims.torso, 0)?;
        let r = dims.wheel_radius;
        let mut wheels = Vec::new();
        for side in 0..2 {
            let c = mirror([0.0, dims.wheel_track_half, r], side);
            let (m, r2) = (dims.wheel_mass, r * r);
            // A solid disc: ½ m r² about the axle (y), ¼ m r² across it.
            let inertia = MassProperties {
                mass: m,
                inertia: [m * r2 / 4.0, m * r2 / 2.0, m * r2 / 4.0, 0.0, 0.0, 0.0],
            };
            let b = cw.world_mut().add_body(inertia, c)?;
            parts.push(Part {
                name: if side == 0 {
                    "wheel_left"
                } else {
                    "wheel_right"
                },
                body: b,
                mass: m,
                center: c,
                sides: [2.0 * r, 0.04, 2.0 * r],
            });
            wheels.push(b);
        }
        let wheels = [wheels[0], wheels[1]];
        let mut wheel_joints = Vec::new();
        for (side, &w) in wheels.iter().enumerate() {
            let c = mirror([0.0, dims.wheel_track_half, r], side);
            wheel_joints.push(
                cw.world_mut()
                    .add_hinge(w, Some(base), c, [0.0, 1.0, 0.0])?,
            );
        }
        let wheel_joints = [wheel_joints[0], wheel_joints[1]];
        let trunk = cw.world_mut().add_hinge(
            torso,
            Some(base),
            [0.0, 0.0, dims.trunk_height],
            [0.0, 0.0, 1.0],
        )?;
        let mut arms = Vec::new();
        for side in 0..2 {
            let names = if side == 0 {
                ["l_shoulder_a", "l_shoulder_b", "l_upper_arm", "l_forearm"]
            } else {
                ["r_shoulder_a", "r_shoulder_b", "r_upper_arm", "r_forearm"]
            };
            let links = [
                dims.shoulder_link,
                dims.shoulder_link,
                dims.upper_arm,
                dims.forearm,
            ];
            let mut bodies = Vec::new();
            for (name, link) in names.into_iter().zip(links) {
                bodies.push(add_link(cw, &mut parts, name, link, side)?);
            }
            let sh = mirror(dims.shoulder, side);
            let el = mirror(dims.elbow, side);
            let anchors = [sh, sh, sh, el];
            let axes = [
                [0.0, 1.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.0, 0.0, 1.0],
                [0.0, 1.0, 0.0],
            ];
            let parents = [torso, bodies[0], bodies[1], bodies[2]];
            let mut joints = Vec::new();
            for j in 0..4 {
                let h =
                    cw.world_mut()
                        .add_hinge(bodies[j], Some(parents[j]), anchors[j], axes[j])?;
                let (lo, hi) = limits(side, j);
                let w = cw.world_mut();
                w.set_hinge_param(h, HingeParam::LoStop(lo))?;
                w.set_hinge_param(h, HingeParam::HiStop(hi))?;
                w.set_hinge_param(h, HingeParam::StopErp(0.2))?;
                joints.push(h);
            }
            let upper_geom = cw.add_geom(
                Shape::Cuboid {
                    sides: dims.upper_arm.sides,
                },
                Some(bodies[2]),
                [0.0; 3],
            )?;
            let fore_geom = cw.add_geom(
                Shape::Cuboid {
                    sides: dims.forearm.sides,
                },
                Some(bodies[3]),
                [0.0; 3],
            )?;
            arms.push(Arm {
                bodies: [bodies[0], bodies[1], bodies[2], bodies[3]],
                joints: [joints[0], joints[1], joints[2], joints[3]],
                upper_geom,
                fore_geom,
            });
        }
        let wheel_geoms = [
            cw.add_geom(Shape::Sphere { radius: r }, Some(wheels[0]), [0.0; 3])?,
            cw.add_geom(Shape::Sphere { radius: r }, Some(wheels[1]), [0.0; 3])?,
        ];
        let base_geom = cw.add_geom(
            Shape::Cuboid {
                sides: dims.base.sides,
            },
            Some(base),
            [0.0; 3],
        )?;
        let torso_geom = cw.add_geom(
            Shape::Cuboid {
                sides: dims.torso.sides,
            },
            Some(torso),
            [0.0; 3],
        )?;
        Ok(Self {
            dims,
            base,
            torso,
            wheels,
            wheel_joints,
            trunk,
            arms: [arms[0], arms[1]],
            wheel_geoms,
            base_geom,
            torso_geom,
            parts,
        })
    }

    /// Displacements (relative to the zero configuration) of every body for
    /// body pitch `pitch` about the axle and arm angles `q[side][joint]`.
    fn displacements(&self, pitch: f64, q: &[[f64; 4]; 2]) -> Vec<(Body, Isometry3<f64>)> {
        let d = &self.dims;
        let about = |point: [f64; 3], axis: Vector3<f64>, angle: f64| {
            let p = Vector3::from(point);
            Translation3::from(p)
                * UnitQuaternion::from_axis_angle(&Unit::new_normalize(axis), angle)
                * Translation3::from(-p)
        };
        let tilt = about([0.0, 0.0, d.wheel_radius], Vector3::y(), pitch);
        let mut out = vec![
            (self.base, tilt),
            (self.torso, tilt),
            (self.wheels[0], Isometry3::identity()),
            (self.wheels[1], Isometry3::identity()),
        ];
        for (side, arm) in self.arms.iter().enumerate() {
            let sh = mirror(d.shoulder, side);
            let el = mirror(d.elbow, side);
            let axes = [Vector3::y(), Vector3::x(), Vector3::z(), Vector3::y()];
            let anchors = [sh, sh, sh, el];
            let mut disp = tilt;
            for j in 0..4 {
                disp *= about(anchors[j], axes[j], q[side][j]);
                out.push((arm.bodies[j], disp));
            }
        }
        out
    }

    /// Puts every body at rest in the configuration: body pitch `pitch`
    /// about the axle, arm angles `q`.
    pub fn pose(
        &self,
        cw: &mut ContactWorld,
        pitch: f64,
        q: &[[f64; 4]; 2],
    ) -> Result<(), SimError> {
        for (body, disp) in self.displacements(pitch, q) {
            let c = self.part(body)?.center;
            let p = disp * Point3::from(c);
            let r = disp.rotation;
            let w = cw.world_mut();
            w.set_position(body, [p.x, p.y, p.z]);
            w.set_quaternion(body, [r.w, r.i, r.j, r.k])?;
            w.set_linear_velocity(body, [0.0; 3]);
            w.set_angular_velocity(body, [0.0; 3]);
        }
        Ok(())
    }

    /// Centre of mass (x, z) of everything above the axle for arm angles
    /// `q` with the body upright, and that mass.
    pub fn upper_com(&self, q: &[[f64; 4]; 2]) -> (f64, f64, f64) {
        let mut m = 0.0;
        let (mut x, mut z) = (0.0, 0.0);
        for (body, disp) in self.displacements(0.0, q) {
            if self.wheels.contains(&body) {
                continue;
            }
            let Ok(part) = self.part(body) else {
                continue;
            };
            let mass = part.mass;
            let p = disp * Point3::from(part.center);
            m += mass;
            x += mass * p.x;
            z += mass * p.z;
        }
        (x / m, z / m, m)
    }

    fn part(&self, body: Body) -> Result<&Part, SimError> {
        self.parts
            .iter()
            .find(|p| p.body == body)
            .ok_or_else(|| SimError::Invalid("a body that is not part of the robot".into()))
    }

    /// The body pitch at which the centre of mass above the axle is right
    /// over it, for arm angles `q` (the balancer's set point).
    pub fn balance_pitch(&self, q: &[[f64; 4]; 2]) -> f64 {
        let (x, z, _) = self.upper_com(q);
        (-x).atan2(z - self.dims.wheel_radius)
    }

    /// The sagittal-plane model of the robot in arm configuration `q`
    /// (mass, centre-of-mass height and pitch inertia of everything above
    /// the axle; box inertias of the zero configuration).
    pub fn planar_model(&self, q: &[[f64; 4]; 2], gravity: f64) -> PlanarModel {
        let (xc, zc, m) = self.upper_com(q);
        let mut inertia = 0.0;
        for (body, disp) in self.displacements(0.0, q) {
            if self.wheels.contains(&body) {
                continue;
            }
            let Ok(part) = self.part(body) else {
                continue;
            };
            let mass = part.mass;
            let [sx, _, sz] = part.sides;
            let p = disp * Point3::from(part.center);
            inertia += mass * (sx * sx + sz * sz) / 12.0
                + mass * ((p.x - xc).powi(2) + (p.z - zc).powi(2));
        }
        let d = &self.dims;
        let r = d.wheel_radius;
        PlanarModel {
            body_mass: m,
            com_height: zc - r,
            body_inertia: inertia,
            wheel_mass: 2.0 * d.wheel_mass,
            wheel_inertia: 2.0 * d.wheel_mass * r * r / 2.0,
            wheel_radius: r,
            gravity,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The paper's 19 kg robot, its torso's top 0.60 m above the ground.
    #[test]
    fn dimensions_are_the_papers() {
        let d = Dimensions::UBOT5;
        assert!((d.total_mass() - 19.0).abs() < 1e-9, "{}", d.total_mass());
        let height = d.torso.center[2] + d.torso.sides[2] / 2.0;
        assert!((height - 0.60).abs() < 1e-9, "{height}");
    }
}
