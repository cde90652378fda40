//! The settings of a uBot episode: every physical and control constant
//! besides the policy and the seed, with its default, its source and the
//! range in which the model is physically meaningful.

use serde::Deserialize;

use super::error::{in_range, Rule, UbotError};
use super::impact::Rig;
use super::model::Dimensions;
use super::motor::DcMotor;

/// Everything an episode depends on besides the policy and the seed; the
/// `[objective]` section of a `ubot` scenario. Every field has a default
/// (documented on the field, gathered in [`UbotSettings::default`]) and a
/// range [`UbotSettings::check`] enforces, wide enough for any physically
/// sensible robot of this kind and narrow enough that no accepted value
/// drives the simulator into overflow or an internal abort.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct UbotSettings {
    /// Simulation and control step (s), in [1e-5, 0.01] and at most a
    /// tenth of the horizon. Default 0.001: see the step-size convergence
    /// test (costs at half the step agree within 2%).
    pub dt: f64,
    /// T of eq. 21 (s after impact), in [0.01, 60]. Default 3.5 (the
    /// paper).
    pub horizon: f64,
    /// h of eq. 21 on failure, in [0, 1e6]. Default 5 (the paper).
    pub failure_cost: f64,
    /// The energy weight of eq. 21 (1/J), in [0, 1e3]. Default 0.1 (the
    /// paper's 1/10).
    pub energy_weight: f64,
    /// Torso tilt from vertical beyond which the robot has fallen (rad),
    /// in [0.01, π/2]. Default 0.6 (34°): past it, the saturated wheels
    /// cannot bring the body back (see the fixed-arm test).
    pub failure_tilt: f64,
    /// Whether the ball is released at all. Default true.
    pub impact: bool,
    /// Mean momentum of the ball before impact (Ns), in [0.1, 20] when the
    /// ball is released (20 Ns is about what the 1 m rig gives dropped
    /// from straight up). Default 9.9 (paper).
    pub impact_momentum_mean: f64,
    /// Its standard deviation (Ns), in [0, 5]. Default 0.8 (paper).
    pub impact_momentum_std: f64,
    /// Stiffness of the padding between ball and torso (N/m), in
    /// [10, 1e6]. Default 3000: the peak impact force is then about the
    /// robot's weight (186 N), as the paper reports.
    pub impact_pad_stiffness: f64,
    /// Damping of the padding (N s/m), in [0, 1e4]. Default 30.
    pub impact_pad_damping: f64,
    /// Extra initial body pitch beyond the balance point (rad), of
    /// magnitude below `failure_tilt`. Default 0.
    pub initial_tilt: f64,
    /// Half-width of the uniform spread of each arm joint's initial angle
    /// around the nominal configuration (rad), in [0, 1]. Default 0.25.
    pub arm_spread: f64,
    /// Coulomb friction of each arm joint's gear at the joint (N m), in
    /// [0, 20]: what the motor must push through to move the joint (a
    /// held joint does not move at all, see `sim::ubot::arms`). Default
    /// 0.3: a gearhead's no-load running torque of a few mN m at the motor,
    /// times 100:1. The paper names joint friction among what makes the
    /// robot hard to model.
    pub hinge_friction: f64,
    /// Relative standard deviation of each arm joint's friction, drawn per
    /// episode (clamped at zero), in [0, 1]. Default 0.3.
    pub friction_spread: f64,
    /// Coulomb friction of each wheel bearing (N m), in [0, 5]. Default
    /// 0.05.
    pub wheel_friction: f64,
    /// Wheel gear backlash: the total play between motor and wheel (rad at
    /// the wheel; 0 = none), in [0, 0.5]. Default 0. Inside the play the
    /// motor spins its rotor freely (reflected inertia
    /// [`super::WHEEL_ROTOR_INERTIA`]) and transmits nothing; the encoders
    /// sit on the motor side, so the balancer sees the wheel angle plus the
    /// play's offset.
    pub wheel_backlash: f64,
    /// Tire-floor Coulomb friction coefficient, in [0.01, 5]. Default 0.9
    /// (rubber on a hard floor).
    pub tire_mu: f64,
    /// Tire slip (ODE force-dependent slip, m/s per N; 0 = none), in
    /// [0, 0.1]. Default 0.
    pub tire_slip: f64,
    /// Standard deviation of the IMU's pitch reading (rad), in [0, 0.1].
    /// Default 0.003.
    pub pitch_noise: f64,
    /// Standard deviation of the IMU's pitch-rate reading (rad/s), in
    /// [0, 1]. Default 0.02.
    pub rate_noise: f64,
    /// Each wheel's motor. Default 24 V, k = 80 mN m/A, R = 18.29 Ω,
    /// G = 20, η = 1: 2.1 N m stall and 15 rad/s no-load (1.5 m/s) at the
    /// wheel, the spec under which the wheel LQR alone fails against the
    /// paper's impact (the paper: "consistently unable to recover"; see
    /// the fixed-arm test). Lossless because only its torque-speed line
    /// matters: its energy is not part of eq. 21.
    pub wheel_motor: DcMotor,
    /// Shoulder pitch motors. Default 24 V, k = 24 mN m/A, R = 2.0 Ω,
    /// G = 100, η = 0.7: 20.2 N m stall, 10 rad/s no-load at the joint.
    /// Sources: a Maxon RE 25-class 24 V motor (Ø25 mm graphite-brush:
    /// torque constant about 23-24 mN m/A, terminal resistance 2-3 Ω) on a
    /// 100:1 three-stage planetary gearhead (GP 32-class, maximum
    /// efficiency 70%); k G = 2.4 V s/rad and the stall torque are those of
    /// the earlier joint-level spec (20 N m, 10 rad/s), so the arm moves as
    /// before and only the electrical side is new.
    pub shoulder_motor: DcMotor,
    /// Shoulder roll and yaw motors. Default 24 V, k = 40 mN m/A,
    /// R = 8.4 Ω, G = 100, η = 0.7: 8 N m stall, 6 rad/s no-load (the
    /// earlier spec; motor constant k/√R = 13.8 mN m/√W, about an RE 25's
    /// with a higher-voltage winding).
    pub lateral_motor: DcMotor,
    /// Elbow pitch motors. Default 24 V, k = 24 mN m/A, R = 5.0 Ω,
    /// G = 100, η = 0.7: 8.1 N m stall, 10 rad/s no-load (the earlier
    /// spec; k/√R = 10.7 mN m/√W, a motor smaller than the shoulder's).
    pub elbow_motor: DcMotor,
    /// Position gain of the arms' hold servo before impact and for fixed
    /// arms (V/rad), in [0, 1e4]. Default 150.
    pub hold_gain: f64,
    /// Its damping (V s/rad), in [0, 1e3]. Default 3.
    pub hold_damping: f64,
    /// Position gain of the low-gain retraction controller (V/rad), in
    /// [0, 1e4]. Default 3 (an arm 2 rad from nominal gets a quarter of
    /// the supply).
    pub retract_gain: f64,
    /// Its damping (V s/rad), in [0, 1e3]. Default 3.
    pub retract_damping: f64,
    /// LQR state weights for [pitch, pitch rate, wheel angle, wheel rate],
    /// each in [0, 1e6]. Default [400, 4, 0.1, 0.04] (Bryson: 0.05 rad,
    /// 0.5 rad/s, 3 rad, 5 rad/s).
    pub lqr_state_weights: [f64; 4],
    /// LQR weight on total wheel torque (1/(N m)²), in [1e-6, 1e3].
    /// Default 0.01.
    pub lqr_torque_weight: f64,
    /// Heading damping of the differential drive (N m s/rad), in [0, 100].
    /// Default 2.
    pub yaw_damping: f64,
    /// Gravity (m/s²), in [0.1, 30] (the Moon's 1.6 to Jupiter's 25).
    /// Default 9.81.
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
                torque_constant: 0.08,
                resistance: 18.29,
                gear_ratio: 20.0,
                efficiency: 1.0,
            },
            shoulder_motor: DcMotor {
                supply_voltage: 24.0,
                torque_constant: 0.024,
                resistance: 2.0,
                gear_ratio: 100.0,
                efficiency: 0.7,
            },
            lateral_motor: DcMotor {
                supply_voltage: 24.0,
                torque_constant: 0.04,
                resistance: 8.4,
                gear_ratio: 100.0,
                efficiency: 0.7,
            },
            elbow_motor: DcMotor {
                supply_voltage: 24.0,
                torque_constant: 0.024,
                resistance: 5.0,
                gear_ratio: 100.0,
                efficiency: 0.7,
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
    /// Checks every setting against its documented range, naming the first
    /// bad one.
    pub fn check(&self) -> Result<(), UbotError> {
        let ranges: [(&'static str, f64, f64, f64, &'static str); 28] = [
            ("dt", self.dt, 1e-5, 0.01, "s"),
            ("horizon", self.horizon, 0.01, 60.0, "s"),
            ("failure_cost", self.failure_cost, 0.0, 1e6, ""),
            ("energy_weight", self.energy_weight, 0.0, 1e3, "1/J"),
            (
                "failure_tilt",
                self.failure_tilt,
                0.01,
                std::f64::consts::FRAC_PI_2,
                "rad",
            ),
            (
                "impact_momentum_std",
                self.impact_momentum_std,
                0.0,
                5.0,
                "Ns",
            ),
            (
                "impact_pad_stiffness",
                self.impact_pad_stiffness,
                10.0,
                1e6,
                "N/m",
            ),
            (
                "impact_pad_damping",
                self.impact_pad_damping,
                0.0,
                1e4,
                "N s/m",
            ),
            ("arm_spread", self.arm_spread, 0.0, 1.0, "rad"),
            ("hinge_friction", self.hinge_friction, 0.0, 20.0, "N m"),
            ("friction_spread", self.friction_spread, 0.0, 1.0, ""),
            ("wheel_friction", self.wheel_friction, 0.0, 5.0, "N m"),
            ("wheel_backlash", self.wheel_backlash, 0.0, 0.5, "rad"),
            ("tire_mu", self.tire_mu, 0.01, 5.0, ""),
            ("tire_slip", self.tire_slip, 0.0, 0.1, "m/(s N)"),
            ("pitch_noise", self.pitch_noise, 0.0, 0.1, "rad"),
            ("rate_noise", self.rate_noise, 0.0, 1.0, "rad/s"),
            ("hold_gain", self.hold_gain, 0.0, 1e4, "V/rad"),
            ("hold_damping", self.hold_damping, 0.0, 1e3, "V s/rad"),
            ("retract_gain", self.retract_gain, 0.0, 1e4, "V/rad"),
            ("retract_damping", self.retract_damping, 0.0, 1e3, "V s/rad"),
            (
                "lqr_state_weights[0]",
                self.lqr_state_weights[0],
                0.0,
                1e6,
                "",
            ),
            (
                "lqr_state_weights[1]",
                self.lqr_state_weights[1],
                0.0,
                1e6,
                "",
            ),
            (
                "lqr_state_weights[2]",
                self.lqr_state_weights[2],
                0.0,
                1e6,
                "",
            ),
            (
                "lqr_state_weights[3]",
                self.lqr_state_weights[3],
                0.0,
                1e6,
                "",
            ),
            (
                "lqr_torque_weight",
                self.lqr_torque_weight,
                1e-6,
                1e3,
                "1/(N m)²",
            ),
            ("yaw_damping", self.yaw_damping, 0.0, 100.0, "N m s/rad"),
            ("gravity", self.gravity, 0.1, 30.0, "m/s²"),
        ];
        for (key, value, low, high, unit) in ranges {
            in_range(key, value, low, high, unit)?;
        }
        if !self.initial_tilt.is_finite() || self.initial_tilt.abs() >= self.failure_tilt {
            return Err(UbotError::Setting {
                key: "initial_tilt",
                value: self.initial_tilt,
                rule: Rule::TiltBeyondFailure {
                    failure_tilt: self.failure_tilt,
                },
            });
        }
        if self.dt * 10.0 > self.horizon {
            return Err(UbotError::Setting {
                key: "dt",
                value: self.dt,
                rule: Rule::StepOverHorizon {
                    horizon: self.horizon,
                },
            });
        }
        if self.impact {
            in_range(
                "impact_momentum_mean",
                self.impact_momentum_mean,
                0.1,
                20.0,
                "Ns",
            )?;
        }
        self.wheel_motor.check(WHEEL_KEYS)?;
        self.shoulder_motor.check(SHOULDER_KEYS)?;
        self.lateral_motor.check(LATERAL_KEYS)?;
        self.elbow_motor.check(ELBOW_KEYS)
    }

    /// The impact rig for the uBot-5 (3.3 kg ball of 8 cm radius on a
    /// 1 m rod, centre 47 cm above the floor at the bottom of the swing,
    /// 5 mm short of the torso front).
    pub(crate) fn impact_rig(&self) -> Rig {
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

    /// The motor of arm joint `joint` (0 shoulder pitch, 1 roll, 2 yaw,
    /// 3 elbow pitch).
    pub(crate) fn arm_motor(&self, joint: usize) -> &DcMotor {
        match joint {
            0 => &self.shoulder_motor,
            3 => &self.elbow_motor,
            _ => &self.lateral_motor,
        }
    }
}

/// The TOML keys of each motor's fields, in [`DcMotor::check`]'s order.
macro_rules! motor_keys {
    ($name:literal) => {
        [
            concat!($name, ".supply_voltage"),
            concat!($name, ".torque_constant"),
            concat!($name, ".resistance"),
            concat!($name, ".gear_ratio"),
            concat!($name, ".efficiency"),
        ]
    };
}
const WHEEL_KEYS: [&str; 5] = motor_keys!("wheel_motor");
const SHOULDER_KEYS: [&str; 5] = motor_keys!("shoulder_motor");
const LATERAL_KEYS: [&str; 5] = motor_keys!("lateral_motor");
const ELBOW_KEYS: [&str; 5] = motor_keys!("elbow_motor");
