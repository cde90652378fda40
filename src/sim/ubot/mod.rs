//! The uBot-5 balance-recovery experiment (paper §IV.C, Fig. 5-7) as a
//! rigid-body simulation in ODE.
//!
//! A two-wheeled, LQR-balanced robot with two 4-DoF arms ([`model`]) is hit
//! in the torso front by a swinging 3.3 kg ball ([`impact`]). From the
//! moment of impact, each arm joint's DC motor ([`motor`]) is commanded the
//! power of the paper's policy, `u_i(t) = e^{−θ_i t}` (the equation before
//! eq. 21), and once every `u_i < 0.25` the arms retract to the nominal
//! configuration under a fixed low-gain position controller. The episode's
//! cost is eq. 21:
//!
//! ```text
//! J(θ) = h(x(T)) + ∫₀ᵀ (1/10) I(t) V(t) dt,   T = 3.5 s,  h = 5 on failure
//! ```
//!
//! with `I(t) V(t)` the arm motors' total absolute electrical power
//! `Σ_i |I_i V_i|` (the motors share one supply).
//!
//! **Failure** (the set `FailureStates`): the torso's axis tilts more than
//! [`UbotSettings::failure_tilt`] from vertical, or any body other than the
//! wheels touches the ground. A robot in that state has fallen and stays
//! fallen (the real one is caught by its safety tether), so the episode
//! stops there: x(T) is a failure exactly when the state entered the set at
//! some t ≤ T, and the energy integral runs to that moment.
//!
//! The policy clock t = 0 is the first simulation step at which the ball
//! touches the torso (the robot's impact detector); before that the arms
//! hold their drawn initial configuration under a stiff position servo
//! whose energy is not counted.

pub mod impact;
pub mod lqr;
pub mod model;
pub mod motor;

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::Deserialize;

use super::collision::{ContactWorld, Shape, Surface};
use super::ode::{SimError, World};
use super::rigid::HingeParam;
use impact::Rig;
use lqr::{Lqr, LqrError};
use model::{Dimensions, Robot};
use motor::DcMotor;

/// What can go wrong setting up or running an episode.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum UbotError {
    #[error("invalid uBot setting: {0}")]
    Settings(String),
    #[error("invalid uBot policy: {0}")]
    Policy(String),
    #[error(transparent)]
    Sim(#[from] SimError),
    #[error("the balancer could not be designed: {0}")]
    Lqr(#[from] LqrError),
}

/// Everything an episode depends on besides the policy and the seed; the
/// `[objective]` section of a `ubot` scenario. Every field has a default
/// (documented on the field, gathered in [`UbotSettings::default`]).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct UbotSettings {
    /// Simulation and control step (s). Default 0.001: see the step-size
    /// convergence test (costs at half the step agree within 2%).
    pub dt: f64,
    /// T of eq. 21 (s after impact). Default 3.5 (the paper).
    pub horizon: f64,
    /// h of eq. 21 on failure. Default 5 (the paper).
    pub failure_cost: f64,
    /// The energy weight of eq. 21 (1/J). Default 0.1 (the paper's 1/10).
    pub energy_weight: f64,
    /// Torso tilt from vertical beyond which the robot has fallen (rad).
    /// Default 0.6 (34°): past it, the saturated wheels cannot bring the
    /// body back (see the fixed-arm test).
    pub failure_tilt: f64,
    /// Whether the ball is released at all. Default true.
    pub impact: bool,
    /// Mean momentum of the ball before impact (Ns). Default 9.9 (paper).
    pub impact_momentum_mean: f64,
    /// Its standard deviation (Ns). Default 0.8 (paper).
    pub impact_momentum_std: f64,
    /// Stiffness of the padding between ball and torso (N/m). Default
    /// 3000: the peak impact force is then about the robot's weight
    /// (186 N), as the paper reports.
    pub impact_pad_stiffness: f64,
    /// Damping of the padding (N s/m). Default 30.
    pub impact_pad_damping: f64,
    /// Extra initial body pitch beyond the balance point (rad). Default 0.
    pub initial_tilt: f64,
    /// Half-width of the uniform spread of each arm joint's initial angle
    /// around the nominal configuration (rad). Default 0.25.
    pub arm_spread: f64,
    /// Coulomb friction of each arm joint (N m). Default 0.3.
    pub hinge_friction: f64,
    /// Relative standard deviation of each arm joint's friction, drawn per
    /// episode (clamped at zero). Default 0.3.
    pub friction_spread: f64,
    /// Coulomb friction of each wheel bearing (N m). Default 0.05.
    pub wheel_friction: f64,
    /// Wheel gear backlash: the total play between motor and wheel (rad at
    /// the wheel; 0 = none). Default 0. Inside the play the motor spins its
    /// rotor freely (reflected inertia [`WHEEL_ROTOR_INERTIA`]) and
    /// transmits nothing; the encoders sit on the motor side, so the
    /// balancer sees the wheel angle plus the play's offset.
    pub wheel_backlash: f64,
    /// Tire-floor Coulomb friction coefficient. Default 0.9 (rubber on
    /// a hard floor).
    pub tire_mu: f64,
    /// Tire slip (ODE force-dependent slip, m/s per N; 0 = none).
    /// Default 0.
    pub tire_slip: f64,
    /// Standard deviation of the IMU's pitch reading (rad). Default 0.003.
    pub pitch_noise: f64,
    /// Standard deviation of the IMU's pitch-rate reading (rad/s).
    /// Default 0.02.
    pub rate_noise: f64,
    /// Each wheel's motor. Default 24 V, 2.1 N m stall, 15 rad/s no-load
    /// (1.5 m/s): tuned so that the wheel LQR alone fails against the
    /// paper's impact (the paper: "consistently unable to recover").
    pub wheel_motor: DcMotor,
    /// Shoulder pitch motors. Default 24 V, 20 N m stall, 10 rad/s.
    pub shoulder_motor: DcMotor,
    /// Shoulder roll and yaw motors. Default 24 V, 8 N m, 6 rad/s.
    pub lateral_motor: DcMotor,
    /// Elbow pitch motors. Default 24 V, 8 N m, 10 rad/s.
    pub elbow_motor: DcMotor,
    /// Position gain of the arms' hold servo before impact and for fixed
    /// arms (V/rad). Default 150.
    pub hold_gain: f64,
    /// Its damping (V s/rad). Default 3.
    pub hold_damping: f64,
    /// Position gain of the low-gain retraction controller (V/rad).
    /// Default 3 (an arm 2 rad from nominal gets a quarter of the supply).
    pub retract_gain: f64,
    /// Its damping (V s/rad). Default 3.
    pub retract_damping: f64,
    /// LQR state weights for [pitch, pitch rate, wheel angle, wheel rate].
    /// Default [400, 4, 0.1, 0.04] (Bryson: 0.05 rad, 0.5 rad/s, 3 rad,
    /// 5 rad/s).
    pub lqr_state_weights: [f64; 4],
    /// LQR weight on total wheel torque (1/(N m)²). Default 0.01.
    pub lqr_torque_weight: f64,
    /// Heading damping of the differential drive (N m s/rad). Default 2.
    pub yaw_damping: f64,
    /// Gravity (m/s²). Default 9.81.
    pub gravity: f64,
}

impl Default for UbotSettings {
    fn default() -> Self {
        Self {
            dt: 0.001,
            horizon: 3.5,
            failure_cost: 5.0,
            energy_weight: 0.1,
            failure_tilt: 0.6,
            impact: true,
            impact_momentum_mean: 9.9,
            impact_momentum_std: 0.8,
            impact_pad_stiffness: 3000.0,
            impact_pad_damping: 30.0,
            initial_tilt: 0.0,
            arm_spread: 0.25,
            hinge_friction: 0.3,
            friction_spread: 0.3,
            wheel_friction: 0.05,
            wheel_backlash: 0.0,
            tire_mu: 0.9,
            tire_slip: 0.0,
            pitch_noise: 0.003,
            rate_noise: 0.02,
            wheel_motor: DcMotor {
                supply_voltage: 24.0,
                stall_torque: 2.1,
                no_load_speed: 15.0,
            },
            shoulder_motor: DcMotor {
                supply_voltage: 24.0,
                stall_torque: 20.0,
                no_load_speed: 10.0,
            },
            lateral_motor: DcMotor {
                supply_voltage: 24.0,
                stall_torque: 8.0,
                no_load_speed: 6.0,
            },
            elbow_motor: DcMotor {
                supply_voltage: 24.0,
                stall_torque: 8.0,
                no_load_speed: 10.0,
            },
            hold_gain: 150.0,
            hold_damping: 3.0,
            retract_gain: 3.0,
            retract_damping: 3.0,
            lqr_state_weights: [400.0, 4.0, 0.1, 0.04],
            lqr_torque_weight: 0.01,
            yaw_damping: 2.0,
            gravity: 9.81,
        }
    }
}

impl UbotSettings {
    /// Checks every setting, naming the first bad one.
    pub fn check(&self) -> Result<(), UbotError> {
        let bad = |name: &str, v: f64| UbotError::Settings(format!("{name} = {v}"));
        let positive = [
            ("dt", self.dt),
            ("horizon", self.horizon),
            ("failure_tilt", self.failure_tilt),
            ("impact_pad_stiffness", self.impact_pad_stiffness),
            ("gravity", self.gravity),
            ("lqr_torque_weight", self.lqr_torque_weight),
            ("tire_mu", self.tire_mu),
        ];
        for (name, v) in positive {
            if !v.is_finite() || v <= 0.0 {
                return Err(bad(name, v));
            }
        }
        let nonnegative = [
            ("failure_cost", self.failure_cost),
            ("energy_weight", self.energy_weight),
            ("impact_momentum_std", self.impact_momentum_std),
            ("impact_pad_damping", self.impact_pad_damping),
            ("arm_spread", self.arm_spread),
            ("hinge_friction", self.hinge_friction),
            ("friction_spread", self.friction_spread),
            ("wheel_friction", self.wheel_friction),
            ("wheel_backlash", self.wheel_backlash),
            ("tire_slip", self.tire_slip),
            ("pitch_noise", self.pitch_noise),
            ("rate_noise", self.rate_noise),
            ("hold_gain", self.hold_gain),
            ("hold_damping", self.hold_damping),
            ("retract_gain", self.retract_gain),
            ("retract_damping", self.retract_damping),
            ("yaw_damping", self.yaw_damping),
        ];
        for (name, v) in nonnegative {
            if !v.is_finite() || v < 0.0 {
                return Err(bad(name, v));
            }
        }
        if !self.initial_tilt.is_finite() || self.initial_tilt.abs() >= self.failure_tilt {
            return Err(bad("initial_tilt", self.initial_tilt));
        }
        if self.dt > 0.01 || self.dt * 10.0 > self.horizon {
            return Err(UbotError::Settings(format!(
                "dt = {} must be at most 0.01 s and a tenth of the horizon",
                self.dt
            )));
        }
        if self.impact
            && (!self.impact_momentum_mean.is_finite() || self.impact_momentum_mean <= 0.0)
        {
            return Err(bad("impact_momentum_mean", self.impact_momentum_mean));
        }
        if self
            .lqr_state_weights
            .iter()
            .any(|w| !w.is_finite() || *w < 0.0)
        {
            return Err(UbotError::Settings(format!(
                "lqr_state_weights = {:?}",
                self.lqr_state_weights
            )));
        }
        for (name, m) in [
            ("wheel_motor", &self.wheel_motor),
            ("shoulder_motor", &self.shoulder_motor),
            ("lateral_motor", &self.lateral_motor),
            ("elbow_motor", &self.elbow_motor),
        ] {
            m.check(name).map_err(UbotError::Settings)?;
        }
        Ok(())
    }

    /// The impact rig for the uBot-5 (3.3 kg ball of 8 cm radius on a
    /// 1 m rod, centre 47 cm above the floor at the bottom of the swing,
    /// 5 mm short of the torso front).
    pub fn impact_rig(&self) -> Rig {
        let dims = Dimensions::UBOT5;
        Rig {
            mass: 3.3,
            ball_radius: 0.08,
            rod_length: 1.0,
            impact_height: 0.47,
            target_x: dims.torso.sides[0] / 2.0,
            gap: 0.005,
            gravity: self.gravity,
        }
    }

    fn arm_motor(&self, joint: usize) -> &DcMotor {
        match joint {
            0 => &self.shoulder_motor,
            3 => &self.elbow_motor,
            _ => &self.lateral_motor,
        }
    }
}

/// How the arms move after impact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ArmPolicy {
    /// The baseline: the arms stay held at their initial configuration.
    Fixed,
    /// The paper's policy, θ = [θ_left_pitch, θ_right_pitch, θ_lateral] ∈
    /// [1, 15]³: shoulder and elbow pitch of each arm get power
    /// e^{−θ_pitch t} dorsally, shoulder roll and yaw of both arms
    /// e^{−θ_lateral t}, mirrored, laterally upward.
    Exponential([f64; 3]),
}

/// The policy box of the paper.
pub const THETA_BOUNDS: (f64, f64) = (1.0, 15.0);

/// The power level below which (for every joint) the arms retract.
pub const RETRACT_BELOW: f64 = 0.25;

/// The direction of "dorsal / laterally upward" power for each LEFT arm
/// joint: the shoulder pitch rotates the raised arm up and back over the
/// shoulder (negative), the elbow straightens it (positive), so the arm
/// sweeps dorsally at full length; roll abducts (positive), yaw turns the
/// forearm outward (positive). The right arm mirrors roll and yaw. Up and
/// back is the sense whose reaction torque pitches the torso forward,
/// against the backward push of the impact on the torso front.
const LEFT_DIRECTION: [f64; 4] = [-1.0, 1.0, 1.0, 1.0];

impl ArmPolicy {
    /// The exponential policy for θ, checked against the box.
    pub fn from_theta(theta: &[f64]) -> Result<Self, UbotError> {
        let arr: [f64; 3] = theta.try_into().map_err(|_| {
            UbotError::Policy(format!(
                "θ has {} entries, the uBot policy has 3",
                theta.len()
            ))
        })?;
        let (lo, hi) = THETA_BOUNDS;
        for (i, v) in arr.iter().enumerate() {
            if !v.is_finite() || *v < lo || *v > hi {
                return Err(UbotError::Policy(format!(
                    "θ[{i}] = {v} is outside [{lo}, {hi}]"
                )));
            }
        }
        Ok(Self::Exponential(arr))
    }

    /// Commanded power [left pitch, right pitch, lateral] at policy time t.
    fn power(theta: &[f64; 3], t: f64) -> [f64; 3] {
        theta.map(|th| (-th * t).exp())
    }

    /// When every u_i has dropped below 0.25: t = ln 4 / min θ.
    fn retract_time(theta: &[f64; 3]) -> f64 {
        let min = theta.iter().copied().fold(f64::INFINITY, f64::min);
        (1.0 / RETRACT_BELOW).ln() / min
    }
}

/// Why an episode failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FailureCause {
    /// The torso tilted beyond [`UbotSettings::failure_tilt`].
    Tilt,
    /// This body touched the ground.
    GroundContact(&'static str),
}

/// When and why an episode failed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Failure {
    /// Seconds after impact (after the start if there is no impact).
    pub time: f64,
    pub cause: FailureCause,
}

/// The result of one episode.
#[derive(Debug, Clone, PartialEq)]
pub struct UbotEpisode {
    /// Eq. 21.
    pub cost: f64,
    pub failed: bool,
    pub failure: Option<Failure>,
    /// ∫ Σ|I_i V_i| dt of the arm motors over [0, T] (J).
    pub energy: f64,
    /// ∫ Σ τ_i q̇_i dt: the mechanical work the arm motors did on the arms
    /// over the same interval (J).
    pub mechanical_work: f64,
    /// The ball's momentum at first contact (Ns), if it was released.
    pub impact_momentum: Option<f64>,
    /// Largest ball-torso contact force (N), from the ball's change of
    /// horizontal momentum per step.
    pub peak_impact_force: f64,
    /// Largest torso tilt from vertical over the episode (rad).
    pub max_tilt: f64,
    /// The balancer's set point: the base pitch that puts the centre of
    /// mass over the axle in the initial arm configuration (rad).
    pub balance_pitch: f64,
    /// |pitch − balance pitch| at the start and at the end (rad).
    pub initial_pitch_error: f64,
    pub final_pitch_error: f64,
    /// Policy time at which the arms began retracting, if they did.
    pub retract_time: Option<f64>,
    /// The drawn initial arm configuration, `[side][joint]` (rad).
    pub initial_arms: [[f64; 4]; 2],
}

/// One body's pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    pub position: [f64; 3],
    /// [w, x, y, z].
    pub quaternion: [f64; 4],
}

/// The poses of every body at one time.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Seconds since release (the start of the simulation).
    pub time: f64,
    /// In the order of [`UbotTrace::bodies`].
    pub poses: Vec<Pose>,
}

/// A body's name and its box (a sphere of the given diameter for the
/// wheels and the ball).
#[derive(Debug, Clone, PartialEq)]
pub struct TraceBody {
    pub name: &'static str,
    pub sides: [f64; 3],
}

/// Poses over time of one episode, for rendering.
#[derive(Debug, Clone, PartialEq)]
pub struct UbotTrace {
    pub bodies: Vec<TraceBody>,
    pub frames: Vec<Frame>,
    /// Seconds since release at which the ball first touched the torso.
    pub impact_time: Option<f64>,
}

/// Runs one episode of the exponential policy θ (eq. 21's cost).
pub fn run_episode(
    settings: &UbotSettings,
    theta: &[f64],
    rng: &mut ChaCha8Rng,
) -> Result<UbotEpisode, UbotError> {
    run_policy(settings, &ArmPolicy::from_theta(theta)?, rng)
}

/// Runs one episode of any arm policy.
pub fn run_policy(
    settings: &UbotSettings,
    policy: &ArmPolicy,
    rng: &mut ChaCha8Rng,
) -> Result<UbotEpisode, UbotError> {
    Episode::new(settings, policy, rng)?.run(rng, None)
}

/// Runs one episode and records every body's pose every `frame_interval`
/// seconds of simulated time.
pub fn run_traced(
    settings: &UbotSettings,
    policy: &ArmPolicy,
    rng: &mut ChaCha8Rng,
    frame_interval: f64,
) -> Result<(UbotEpisode, UbotTrace), UbotError> {
    if !frame_interval.is_finite() || frame_interval <= 0.0 {
        return Err(UbotError::Settings(format!(
            "frame interval {frame_interval}"
        )));
    }
    let mut episode = Episode::new(settings, policy, rng)?;
    let mut bodies: Vec<TraceBody> = episode
        .robot
        .parts
        .iter()
        .map(|p| TraceBody {
            name: p.name,
            sides: p.sides,
        })
        .collect();
    if episode.ball.is_some() {
        let d = 2.0 * episode.rig.ball_radius;
        bodies.push(TraceBody {
            name: "ball",
            sides: [d, d, d],
        });
    }
    let mut trace = UbotTrace {
        bodies,
        frames: Vec::new(),
        impact_time: None,
    };
    let every = ((frame_interval / settings.dt).round() as usize).max(1);
    let result = episode.run(rng, Some((&mut trace, every)))?;
    Ok((result, trace))
}

/// The state of one running episode.
struct Episode<'a> {
    s: &'a UbotSettings,
    policy: ArmPolicy,
    cw: ContactWorld,
    robot: Robot,
    rig: Rig,
    ball: Option<impact::Ball>,
    plane: super::collision::Geom,
    lqr: Lqr,
    balance_pitch: f64,
    initial_arms: [[f64; 4]; 2],
    tire: Surface,
    pad: Surface,
    noise_pitch: Normal<f64>,
    noise_rate: Normal<f64>,
    /// Each arm joint's Coulomb friction for this episode (N m).
    frictions: [[f64; 4]; 2],
}

impl<'a> Episode<'a> {
    /// Builds the world and draws the episode's randomness in a fixed order:
    /// impact momentum, initial arm angles, joint frictions (sensor noise
    /// is drawn per step while running).
    fn new(
        s: &'a UbotSettings,
        policy: &ArmPolicy,
        rng: &mut ChaCha8Rng,
    ) -> Result<Self, UbotError> {
        s.check()?;
        if let ArmPolicy::Exponential(theta) = policy {
            ArmPolicy::from_theta(theta)?;
        }
        let dims = Dimensions::UBOT5;
        let rig = s.impact_rig();
        let momentum = if s.impact {
            Some(rig.draw_momentum(s.impact_momentum_mean, s.impact_momentum_std, rng)?)
        } else {
            None
        };
        let mut initial_arms = [[0.0; 4]; 2];
        for (side, arm) in initial_arms.iter_mut().enumerate() {
            for (j, q) in arm.iter_mut().enumerate() {
                let (lo, hi) = model::limits(side, j);
                let spread = if s.arm_spread > 0.0 {
                    rng.gen_range(-s.arm_spread..=s.arm_spread)
                } else {
                    0.0
                };
                *q = (model::nominal(side, j) + spread).clamp(lo + 0.01, hi - 0.01);
            }
        }
        let friction = Normal::new(1.0, s.friction_spread)
            .map_err(|e| UbotError::Settings(format!("friction_spread: {e}")))?;
        let mut frictions = [[0.0; 4]; 2];
        for arm in frictions.iter_mut() {
            for f in arm.iter_mut() {
                *f = s.hinge_friction * friction.sample(rng).max(0.0);
            }
        }

        let mut cw = ContactWorld::new(World::new(s.gravity)?)?;
        let robot = Robot::build(&mut cw, dims)?;
        let plane = cw.add_geom(
            Shape::Plane {
                normal: [0.0, 0.0, 1.0],
                d: 0.0,
            },
            None,
            [0.0; 3],
        )?;
        let balance_pitch = robot.balance_pitch(&initial_arms);
        robot.pose(&mut cw, balance_pitch + s.initial_tilt, &initial_arms)?;
        let nominal = [
            [0, 1, 2, 3].map(|j| model::nominal(0, j)),
            [0, 1, 2, 3].map(|j| model::nominal(1, j)),
        ];
        let lqr = Lqr::design(
            &robot.planar_model(&nominal, s.gravity),
            s.dt,
            s.lqr_state_weights,
            s.lqr_torque_weight,
        )?;
        let ball = match momentum {
            Some(p) => Some(rig.add(&mut cw, rig.release_angle(p)?)?),
            None => None,
        };
        let m_robot = dims.total_mass();
        let tire = Surface {
            mu: s.tire_mu,
            stiffness: 1.0e5,
            // About critical for the robot's mass on the two tires.
            damping: 2.0 * (1.0e5 * m_robot / 2.0).sqrt(),
            slip: s.tire_slip,
        };
        let pad = Surface {
            mu: 0.3,
            stiffness: s.impact_pad_stiffness,
            damping: s.impact_pad_damping,
            slip: 0.0,
        };
        let noise_pitch = Normal::new(0.0, s.pitch_noise)
            .map_err(|e| UbotError::Settings(format!("pitch_noise: {e}")))?;
        let noise_rate = Normal::new(0.0, s.rate_noise)
            .map_err(|e| UbotError::Settings(format!("rate_noise: {e}")))?;
        Ok(Self {
            s,
            policy: *policy,
            cw,
            robot,
            rig,
            ball,
            plane,
            lqr,
            balance_pitch,
            initial_arms,
            tire,
            pad,
            noise_pitch,
            noise_rate,
            frictions,
        })
    }

    /// Body pitch (rad, forward positive) of the base and its rate.
    fn pitch(&self) -> (f64, f64) {
        let w = self.cw.world();
        let r = w.rotation(self.robot.base);
        let pitch = r[0][2].atan2(r[2][2]);
        (pitch, w.angular_velocity(self.robot.base)[1])
    }

    /// Torso tilt from vertical (rad).
    fn tilt(&self) -> f64 {
        let r = self.cw.world().rotation(self.robot.torso);
        r[2][2].clamp(-1.0, 1.0).acos()
    }

    fn record(&self, trace: &mut UbotTrace, time: f64) {
        let w = self.cw.world();
        let mut poses: Vec<Pose> = self
            .robot
            .parts
            .iter()
            .map(|p| Pose {
                position: w.position(p.body),
                quaternion: w.quaternion(p.body),
            })
            .collect();
        if let Some(ball) = &self.ball {
            poses.push(Pose {
                position: w.position(ball.body),
                quaternion: w.quaternion(ball.body),
            });
        }
        trace.frames.push(Frame { time, poses });
    }

    /// The ground-contact failure check: the first non-wheel geom touching
    /// the plane.
    fn ground_contact(&self) -> Option<&'static str> {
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

    fn run(
        &mut self,
        rng: &mut ChaCha8Rng,
        mut trace: Option<(&mut UbotTrace, usize)>,
    ) -> Result<UbotEpisode, UbotError> {
        let s = self.s;
        let dt = s.dt;
        let release_timeout = 3.0;
        let mut time = 0.0;
        let mut step: usize = 0;
        let mut impact_time: Option<f64> = if self.ball.is_none() { Some(0.0) } else { None };
        let mut impact_momentum = None;
        let mut peak_force: f64 = 0.0;
        let mut energy = 0.0;
        let mut work = 0.0;
        let mut max_tilt: f64 = 0.0;
        let mut failure = None;
        let mut retract_at: Option<f64> = None;
        // Unwrapped relative wheel angles.
        let mut wheel_rel = [0.0; 2];
        let mut wheel_prev = [0.0; 2];
        let mut play = [Play::default(); 2];
        for (i, &h) in self.robot.wheel_joints.iter().enumerate() {
            wheel_prev[i] = self.cw.world().hinge_angle(h).0;
            wheel_rel[i] = wheel_prev[i];
        }
        let initial_pitch_error = (self.pitch().0 - self.balance_pitch).abs();
        loop {
            if let Some((tr, every)) = trace.as_mut() {
                if step.is_multiple_of(*every) {
                    self.record(tr, time);
                }
            }
            let since = impact_time.map(|t0| time - t0);
            if since.is_some_and(|t| t >= s.horizon - 0.5 * dt) {
                break;
            }
            if impact_time.is_none() && time > release_timeout {
                return Err(SimError::Invalid("the ball never reached the robot".into()).into());
            }

            // Contacts for this step.
            for g in self.robot.wheel_geoms {
                for c in self.cw.collide(g, self.plane) {
                    self.cw.add_contact(&c, &self.tire, dt)?;
                }
            }
            let mut ball_before = None;
            if let Some(ball) = self.ball {
                let touching = self.cw.collide(ball.geom, self.robot.torso_geom);
                if !touching.is_empty() {
                    if impact_time.is_none() {
                        impact_time = Some(time);
                        impact_momentum = Some(ball.momentum(self.cw.world(), self.rig.mass));
                    }
                    ball_before = Some(self.cw.world().linear_velocity(ball.body)[0]);
                }
                for c in touching {
                    self.cw.add_contact(&c, &self.pad, dt)?;
                }
            }
            let since = impact_time.map(|t0| time - t0);
            if since.is_some() {
                if let Some(part) = self.ground_contact() {
                    failure = Some(FailureCause::GroundContact(part));
                    break;
                }
            }

            // Balancer.
            let (pitch, rate) = self.pitch();
            let pitch_m = pitch + self.noise_pitch.sample(rng);
            let rate_m = rate + self.noise_rate.sample(rng);
            let mut wheel_rate = [0.0; 2];
            for (i, &h) in self.robot.wheel_joints.iter().enumerate() {
                let (a, r) = self.cw.world().hinge_angle(h);
                let mut d = a - wheel_prev[i];
                d -= (d / std::f64::consts::TAU).round() * std::f64::consts::TAU;
                wheel_rel[i] += d;
                wheel_prev[i] = a;
                wheel_rate[i] = r;
            }
            let motor_rel = [0, 1].map(|i| wheel_rel[i] + play[i].offset);
            let motor_rate = [0, 1].map(|i| wheel_rate[i] + play[i].rate);
            let theta = 0.5 * (motor_rel[0] + motor_rel[1]) + pitch_m;
            let theta_rate = 0.5 * (motor_rate[0] + motor_rate[1]) + rate_m;
            let tau = self
                .lqr
                .torque([pitch_m - self.balance_pitch, rate_m, theta, theta_rate]);
            let yaw_rate = self.cw.world().angular_velocity(self.robot.base)[2];
            let diff = -s.yaw_damping * yaw_rate;
            for (i, &h) in self.robot.wheel_joints.iter().enumerate() {
                let want = 0.5 * tau + if i == 0 { -0.5 * diff } else { 0.5 * diff };
                let out = s.wheel_motor.drive_torque(want, motor_rate[i]);
                let transmitted = play[i].transmit(out.torque, s.wheel_backlash / 2.0, dt);
                let friction = coulomb(s.wheel_friction, wheel_rate[i]);
                self.cw
                    .world_mut()
                    .add_hinge_torque(h, transmitted + friction);
            }

            // The trunk servo holds the torso straight on the base.
            let (q_trunk, qd_trunk) = self.cw.world().hinge_angle(self.robot.trunk);
            let trunk = -TRUNK_STIFFNESS * q_trunk - TRUNK_DAMPING * qd_trunk;
            self.cw
                .world_mut()
                .add_hinge_torque(self.robot.trunk, trunk);

            // Arms.
            let mode = match (since, self.policy) {
                (None, _) | (Some(_), ArmPolicy::Fixed) => ArmMode::Hold,
                (Some(t), ArmPolicy::Exponential(th)) => {
                    if retract_at.is_none() && t >= ArmPolicy::retract_time(&th) {
                        retract_at = Some(t);
                    }
                    if retract_at.is_some() {
                        ArmMode::Retract
                    } else {
                        ArmMode::Power(ArmPolicy::power(&th, t))
                    }
                }
            };
            let mut drives = Vec::with_capacity(8);
            for side in 0..2 {
                let joints = self.robot.arms[side].joints;
                for (j, h) in joints.into_iter().enumerate() {
                    let (q, qd) = self.cw.world().hinge_angle(h);
                    let motor = s.arm_motor(j);
                    let (v0, kd) = match mode {
                        ArmMode::Hold => (
                            s.hold_gain * (self.initial_arms[side][j] - q),
                            s.hold_damping,
                        ),
                        ArmMode::Retract => (
                            s.retract_gain * (model::nominal(side, j) - q),
                            s.retract_damping,
                        ),
                        ArmMode::Power(u) => {
                            let level = match j {
                                0 | 3 => u[side],
                                _ => u[2],
                            };
                            let dir =
                                LEFT_DIRECTION[j] * if side == 0 { 1.0 } else { model::MIRROR[j] };
                            (dir * level * motor.supply_voltage, 0.0)
                        }
                    };
                    let drive = motor.viscous(v0, kd, qd);
                    let (lo, hi) = model::limits(side, j);
                    let at_stop = q <= lo + STOP_MARGIN || q >= hi - STOP_MARGIN;
                    let w = self.cw.world_mut();
                    let friction = coulomb(self.frictions[side][j], qd);
                    let explicit = if at_stop {
                        // ODE applies a powered joint's full FMax against an
                        // active stop, so at a stop the motor is off and its
                        // torque explicit (the joint barely moves there).
                        w.set_hinge_param(h, HingeParam::MotorMaxTorque(0.0))?;
                        let out = drive.output(qd);
                        w.add_hinge_torque(h, out.torque + friction);
                        Some(out)
                    } else {
                        w.set_hinge_param(h, HingeParam::MotorMaxTorque(f64::INFINITY))?;
                        w.set_hinge_param(h, HingeParam::MotorVelocity(drive.free_speed))?;
                        w.set_hinge_param(h, HingeParam::MotorCfm(1.0 / drive.gain))?;
                        w.add_hinge_torque(h, friction);
                        None
                    };
                    drives.push((h, drive, explicit));
                }
            }

            self.cw.world_mut().step(dt)?;
            self.cw.clear_contacts();
            step += 1;
            time += dt;

            if let (Some(v0), Some(ball)) = (ball_before, self.ball) {
                let v1 = self.cw.world().linear_velocity(ball.body)[0];
                peak_force = peak_force.max(self.rig.mass * (v1 - v0).abs() / dt);
            }
            if since.is_some() {
                for (h, drive, explicit) in &drives {
                    let qd = self.cw.world().hinge_angle(*h).1;
                    let out = explicit.unwrap_or_else(|| drive.output(qd));
                    energy += (out.current * out.voltage).abs() * dt;
                    work += out.torque * qd * dt;
                }
                let tilt = self.tilt();
                max_tilt = max_tilt.max(tilt);
                if tilt > s.failure_tilt {
                    failure = Some(FailureCause::Tilt);
                    break;
                }
            }
        }
        let t0 = impact_time.unwrap_or(0.0);
        if let Some((tr, _)) = trace {
            tr.impact_time = self.ball.and(impact_time);
            self.record(tr, time);
        }
        let failed = failure.is_some();
        let cost = if failed { s.failure_cost } else { 0.0 } + s.energy_weight * energy;
        Ok(UbotEpisode {
            cost,
            failed,
            failure: failure.map(|cause| Failure {
                time: time - t0,
                cause,
            }),
            energy,
            mechanical_work: work,
            impact_momentum,
            peak_impact_force: peak_force,
            max_tilt,
            balance_pitch: self.balance_pitch,
            initial_pitch_error,
            final_pitch_error: (self.pitch().0 - self.balance_pitch).abs(),
            retract_time: retract_at,
            initial_arms: self.initial_arms,
        })
    }
}

/// Hinge friction: Coulomb friction `f` smoothed below
/// [`FRICTION_SMOOTHING`] rad/s (`−f tanh(ω/ω_s)`), applied as an explicit
/// torque. ODE's own joint-motor friction is exact but makes every hinge a
/// bounded row of the LCP and doubled the step time; the smoothing keeps
/// the explicit torque's damping slope (f/ω_s ≤ 0.6 N m s/rad at the
/// defaults) well inside the stable range for the lightest joint at
/// dt = 1 ms.
fn coulomb(f: f64, rate: f64) -> f64 {
    -f * (rate / FRICTION_SMOOTHING).tanh()
}

/// How close to a joint stop (rad) the arm motor switches from ODE's
/// implicit joint motor to an explicit torque.
const STOP_MARGIN: f64 = 0.005;

/// The rate (rad/s) below which hinge friction is smoothed.
pub const FRICTION_SMOOTHING: f64 = 0.5;

/// The trunk servo's stiffness (N m/rad) and damping (N m s/rad): stiff
/// enough that the torso's yaw on the base stays under a degree.
const TRUNK_STIFFNESS: f64 = 500.0;
const TRUNK_DAMPING: f64 = 10.0;

/// The reflected rotor inertia of a wheel motor at the wheel (kg m²),
/// which moves alone inside the backlash.
pub const WHEEL_ROTOR_INERTIA: f64 = 0.002;

/// The state of one wheel gear's play: the motor side's offset from the
/// wheel (within ±half the backlash) and its rate relative to the wheel.
#[derive(Debug, Clone, Copy, Default)]
struct Play {
    offset: f64,
    rate: f64,
}

impl Play {
    /// The torque that reaches the wheel this step when the motor makes
    /// `torque`. Engaged (at one end of the play and pushing into it) the
    /// gear transmits all of it; otherwise the rotor accelerates through
    /// the gap and transmits nothing, engaging without rebound at the end.
    /// (The stator's reaction to the free rotor is neglected: crossing
    /// 0.05 rad of play at 1 N m takes about 14 ms.)
    fn transmit(&mut self, torque: f64, half: f64, dt: f64) -> f64 {
        if half <= 0.0 {
            return torque;
        }
        let engaged =
            (self.offset >= half && torque > 0.0) || (self.offset <= -half && torque < 0.0);
        if engaged {
            self.rate = 0.0;
            return torque;
        }
        self.rate += torque / WHEEL_ROTOR_INERTIA * dt;
        self.offset += self.rate * dt;
        if self.offset.abs() >= half {
            self.offset = half.copysign(self.offset);
            self.rate = 0.0;
        }
        0.0
    }
}

/// What the arm motors do in one step.
#[derive(Debug, Clone, Copy)]
enum ArmMode {
    Hold,
    Retract,
    Power([f64; 3]),
}
