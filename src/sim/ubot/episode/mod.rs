//! One episode of the balance-recovery experiment: the world is built, the
//! ball swings into the torso, the arms follow the policy, and eq. 21's
//! cost is integrated until the horizon or a failure.
//!
//! Each simulation step runs the same named stages in a fixed order (the
//! order fixes the random draws, so a seed gives the same cost bit for
//! bit): [`Episode::add_contacts`] (which also detects the impact),
//! the ground-contact failure check, [`Episode::balance`] (IMU, encoders,
//! LQR, wheel motors), [`Episode::hold_trunk`], [`Episode::arm_mode`] and
//! [`Episode::drive_arms`], the ODE step, then
//! [`Episode::measure_impact_force`], [`Episode::integrate_energy`] and
//! the tilt failure check.

mod checks;

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use super::super::collision::{ContactWorld, Geom, Shape, Surface};
use super::super::ode::{SimError, World};
use super::arms::{coulomb, ArmDrive, ArmMode};
use super::backlash::Play;
use super::error::in_range;
use super::error::UbotError;
use super::impact::{Ball, Rig};
use super::lqr::Lqr;
use super::model::{self, Dimensions, Robot};
use super::outcome::{Failure, FailureCause, UbotEpisode};
use super::policy::ArmPolicy;
use super::settings::UbotSettings;
use super::trace::{Frame, Pose, TraceBody, UbotTrace};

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
/// seconds (in [1e-6, 1e3]) of simulated time.
pub fn run_traced(
    settings: &UbotSettings,
    policy: &ArmPolicy,
    rng: &mut ChaCha8Rng,
    frame_interval: f64,
) -> Result<(UbotEpisode, UbotTrace), UbotError> {
    in_range("frame_interval", frame_interval, 1e-6, 1e3, "s")?;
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

/// How long the ball may swing before it must have hit the robot (s).
const RELEASE_TIMEOUT: f64 = 3.0;

/// The trunk servo's stiffness (N m/rad) and damping (N m s/rad): stiff
/// enough that the torso's yaw on the base stays under a degree.
const TRUNK_STIFFNESS: f64 = 500.0;
const TRUNK_DAMPING: f64 = 10.0;

/// What changes from step to step while an episode runs.
struct Progress {
    /// Seconds since release.
    time: f64,
    step: usize,
    /// Seconds since release at which the ball first touched the torso
    /// (0 without a ball: the policy clock starts at once).
    impact_time: Option<f64>,
    impact_momentum: Option<f64>,
    peak_force: f64,
    /// ∫ Σ|I V| dt since impact (J), eq. 21's integral before its weight.
    energy: f64,
    work: f64,
    max_tilt: f64,
    retract_at: Option<f64>,
    /// Unwrapped wheel angles relative to the base, and the previous raw
    /// readings they were unwrapped from.
    wheel_rel: [f64; 2],
    wheel_prev: [f64; 2],
    play: [Play; 2],
}

impl Progress {
    /// Seconds since impact, if it has happened.
    fn since_impact(&self) -> Option<f64> {
        self.impact_time.map(|t0| self.time - t0)
    }
}

/// The state of one running episode.
struct Episode<'a> {
    s: &'a UbotSettings,
    policy: ArmPolicy,
    cw: ContactWorld,
    robot: Robot,
    rig: Rig,
    ball: Option<Ball>,
    plane: Geom,
    lqr: Lqr,
    balance_pitch: f64,
    initial_arms: [[f64; 4]; 2],
    tire: Surface,
    pad: Surface,
    noise_pitch: Normal<f64>,
    noise_rate: Normal<f64>,
    /// Each arm joint's Coulomb friction for this episode (N m).
    frictions: [[f64; 4]; 2],
    /// Whether each arm joint's gear held it in the last step.
    held: [[bool; 4]; 2],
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
        let initial_arms = draw_initial_arms(s.arm_spread, rng);
        let friction = Normal::new(1.0, s.friction_spread)
            .map_err(|_| UbotError::range("friction_spread", s.friction_spread, 0.0, 1.0, ""))?;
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
            .map_err(|_| UbotError::range("pitch_noise", s.pitch_noise, 0.0, 0.1, "rad"))?;
        let noise_rate = Normal::new(0.0, s.rate_noise)
            .map_err(|_| UbotError::range("rate_noise", s.rate_noise, 0.0, 1.0, "rad/s"))?;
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
            held: [[false; 4]; 2],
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

    /// Appends every body's pose at `time` to the trace.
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

    /// The progress at release: nothing integrated, the encoders zeroed at
    /// the current wheel angles.
    fn start(&self) -> Progress {
        let mut wheel_rel = [0.0; 2];
        let mut wheel_prev = [0.0; 2];
        for (i, &h) in self.robot.wheel_joints.iter().enumerate() {
            wheel_prev[i] = self.cw.world().hinge_angle(h).0;
            wheel_rel[i] = wheel_prev[i];
        }
        Progress {
            time: 0.0,
            step: 0,
            impact_time: if self.ball.is_none() { Some(0.0) } else { None },
            impact_momentum: None,
            peak_force: 0.0,
            energy: 0.0,
            work: 0.0,
            max_tilt: 0.0,
            retract_at: None,
            wheel_rel,
            wheel_prev,
            play: [Play::default(); 2],
        }
    }

    /// Runs the episode to the horizon or a failure (recording a frame
    /// every `every` steps into the trace, if any) and scores it (eq. 21).
    fn run(
        &mut self,
        rng: &mut ChaCha8Rng,
        mut trace: Option<(&mut UbotTrace, usize)>,
    ) -> Result<UbotEpisode, UbotError> {
        let mut p = self.start();
        let initial_pitch_error = (self.pitch().0 - self.balance_pitch).abs();
        let failure = loop {
            if let Some((tr, every)) = trace.as_mut() {
                if p.step.is_multiple_of(*every) {
                    self.record(tr, p.time);
                }
            }
            if self.at_horizon(&p)? {
                break None;
            }
            let ball_before = self.add_contacts(&mut p)?;
            let since = p.since_impact();
            if since.is_some() {
                if let Some(part) = self.ground_contact() {
                    break Some(FailureCause::GroundContact(part));
                }
            }
            self.balance(&mut p, rng);
            self.hold_trunk();
            let mode = self.arm_mode(&mut p, since);
            let drives = self.drive_arms(mode)?;
            self.advance(&mut p)?;
            self.measure_impact_force(&mut p, ball_before);
            if since.is_some() {
                self.integrate_energy(&mut p, &drives);
                if self.tilted_over(&mut p) {
                    break Some(FailureCause::Tilt);
                }
            }
        };
        if let Some((tr, _)) = trace {
            tr.impact_time = self.ball.and(p.impact_time);
            self.record(tr, p.time);
        }
        Ok(self.score(&p, failure, initial_pitch_error))
    }

    /// Whether the horizon T after impact is reached; an error if the ball
    /// has not hit the robot within [`RELEASE_TIMEOUT`].
    fn at_horizon(&self, p: &Progress) -> Result<bool, UbotError> {
        let s = self.s;
        if p.since_impact()
            .is_some_and(|t| t >= s.horizon - 0.5 * s.dt)
        {
            return Ok(true);
        }
        if p.impact_time.is_none() && p.time > RELEASE_TIMEOUT {
            return Err(SimError::Invalid("the ball never reached the robot".into()).into());
        }
        Ok(false)
    }

    /// Adds this step's tire and ball-pad contacts; detects the impact (the
    /// first step the ball touches the torso starts the policy clock) and
    /// returns the ball's horizontal velocity if it is in contact.
    fn add_contacts(&mut self, p: &mut Progress) -> Result<Option<f64>, UbotError> {
        let dt = self.s.dt;
        for g in self.robot.wheel_geoms {
            for c in self.cw.collide(g, self.plane) {
                self.cw.add_contact(&c, &self.tire, dt)?;
            }
        }
        let mut ball_before = None;
        if let Some(ball) = self.ball {
            let touching = self.cw.collide(ball.geom, self.robot.torso_geom);
            if !touching.is_empty() {
                if p.impact_time.is_none() {
                    p.impact_time = Some(p.time);
                    p.impact_momentum = Some(ball.momentum(self.cw.world(), self.rig.mass));
                }
                ball_before = Some(self.cw.world().linear_velocity(ball.body)[0]);
            }
            for c in touching {
                self.cw.add_contact(&c, &self.pad, dt)?;
            }
        }
        Ok(ball_before)
    }

    /// The balancer: reads the IMU (with noise) and the wheel encoders
    /// (through the gear play), computes the LQR's total wheel torque and
    /// the heading damping, and applies what the wheel motors deliver.
    fn balance(&mut self, p: &mut Progress, rng: &mut ChaCha8Rng) {
        let s = self.s;
        let (pitch, rate) = self.pitch();
        let pitch_m = pitch + self.noise_pitch.sample(rng);
        let rate_m = rate + self.noise_rate.sample(rng);
        let mut wheel_rate = [0.0; 2];
        for (i, &h) in self.robot.wheel_joints.iter().enumerate() {
            let (a, r) = self.cw.world().hinge_angle(h);
            let mut d = a - p.wheel_prev[i];
            d -= (d / std::f64::consts::TAU).round() * std::f64::consts::TAU;
            p.wheel_rel[i] += d;
            p.wheel_prev[i] = a;
            wheel_rate[i] = r;
        }
        let motor_rel = [0, 1].map(|i| p.wheel_rel[i] + p.play[i].offset);
        let motor_rate = [0, 1].map(|i| wheel_rate[i] + p.play[i].rate);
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
            let transmitted = p.play[i].transmit(out.torque, s.wheel_backlash / 2.0, s.dt);
            let friction = coulomb(s.wheel_friction, wheel_rate[i]);
            self.cw
                .world_mut()
                .add_hinge_torque(h, transmitted + friction);
        }
    }

    /// The trunk servo holds the torso straight on the base.
    fn hold_trunk(&mut self) {
        let (q_trunk, qd_trunk) = self.cw.world().hinge_angle(self.robot.trunk);
        let trunk = -TRUNK_STIFFNESS * q_trunk - TRUNK_DAMPING * qd_trunk;
        self.cw
            .world_mut()
            .add_hinge_torque(self.robot.trunk, trunk);
    }

    /// What the arms do at `since` seconds after impact: hold before it
    /// (and always for fixed arms), the policy's power until every
    /// `u_i < 0.25`, retraction from then on.
    fn arm_mode(&self, p: &mut Progress, since: Option<f64>) -> ArmMode {
        match (since, self.policy) {
            (None, _) | (Some(_), ArmPolicy::Fixed) => ArmMode::Hold,
            (Some(t), ArmPolicy::Exponential(th)) => {
                if p.retract_at.is_none() && t >= ArmPolicy::retract_time(&th) {
                    p.retract_at = Some(t);
                }
                if p.retract_at.is_some() {
                    ArmMode::Retract
                } else {
                    ArmMode::Power(ArmPolicy::power(&th, t))
                }
            }
        }
    }

    /// Sets every arm joint's motor for this step from the mode's voltage
    /// law, and applies the joint friction.
    fn drive_arms(&mut self, mode: ArmMode) -> Result<Vec<ArmDrive>, UbotError> {
        let s = self.s;
        let mut drives = Vec::with_capacity(8);
        for side in 0..2 {
            let joints = self.robot.arms[side].joints;
            for (j, h) in joints.into_iter().enumerate() {
                let (q, qd) = self.cw.world().hinge_angle(h);
                let law = mode.voltage_law(s, side, j, q, self.initial_arms[side][j]);
                let friction = self.frictions[side][j];
                let w = self.cw.world_mut();
                drives.push(ArmDrive::apply(
                    w,
                    h,
                    s.arm_motor(j),
                    law,
                    (side, j),
                    (q, qd),
                    friction,
                    &mut self.held[side][j],
                )?);
            }
        }
        Ok(drives)
    }

    /// Steps the world by dt and clears the step's contacts; refuses to
    /// step a world already running away (see [`checks::MAX_SPEED`]).
    fn advance(&mut self, p: &mut Progress) -> Result<(), UbotError> {
        self.check_motion(p)?;
        self.cw.world_mut().step(self.s.dt)?;
        self.cw.clear_contacts();
        p.step += 1;
        p.time += self.s.dt;
        Ok(())
    }

    /// The ball-torso contact force over the step, from the ball's change
    /// of horizontal momentum, into the peak.
    fn measure_impact_force(&self, p: &mut Progress, ball_before: Option<f64>) {
        if let (Some(v0), Some(ball)) = (ball_before, self.ball) {
            let v1 = self.cw.world().linear_velocity(ball.body)[0];
            p.peak_force = p
                .peak_force
                .max(self.rig.mass * (v1 - v0).abs() / self.s.dt);
        }
    }

    /// Adds the step's arm-motor electrical energy Σ|I_i V_i| dt (eq. 21's
    /// integrand) and mechanical work Σ τ_i q̇_i dt, at the joint rates at
    /// the step's end.
    fn integrate_energy(&self, p: &mut Progress, drives: &[ArmDrive]) {
        let dt = self.s.dt;
        for d in drives {
            let qd = self.cw.world().hinge_angle(d.hinge).1;
            let out = d.output(qd);
            p.energy += (out.current * out.voltage).abs() * dt;
            p.work += out.torque * qd * dt;
        }
    }

    /// Eq. 21 and the episode's record.
    fn score(
        &self,
        p: &Progress,
        failure: Option<FailureCause>,
        initial_pitch_error: f64,
    ) -> UbotEpisode {
        let s = self.s;
        let t0 = p.impact_time.unwrap_or(0.0);
        let failed = failure.is_some();
        let cost = if failed { s.failure_cost } else { 0.0 } + s.energy_weight * p.energy;
        UbotEpisode {
            cost,
            failed,
            failure: failure.map(|cause| Failure {
                time: p.time - t0,
                cause,
            }),
            energy: p.energy,
            mechanical_work: p.work,
            impact_momentum: p.impact_momentum,
            peak_impact_force: p.peak_force,
            max_tilt: p.max_tilt,
            balance_pitch: self.balance_pitch,
            initial_pitch_error,
            final_pitch_error: (self.pitch().0 - self.balance_pitch).abs(),
            retract_time: p.retract_at,
            initial_arms: self.initial_arms,
        }
    }
}

/// Draws each arm joint's initial angle uniformly within `spread` of the
/// nominal configuration, kept 0.01 rad inside the joint limits.
fn draw_initial_arms(spread: f64, rng: &mut ChaCha8Rng) -> [[f64; 4]; 2] {
    let mut initial_arms = [[0.0; 4]; 2];
    for (side, arm) in initial_arms.iter_mut().enumerate() {
        for (j, q) in arm.iter_mut().enumerate() {
            let (lo, hi) = model::limits(side, j);
            let d = if spread > 0.0 {
                rng.gen_range(-spread..=spread)
            } else {
                0.0
            };
            *q = (model::nominal(side, j) + d).clamp(lo + 0.01, hi - 0.01);
        }
    }
    initial_arms
}
