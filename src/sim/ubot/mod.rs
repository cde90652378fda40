//! The uBot-5 balance-recovery experiment (paper §IV.C, Fig. 5-7) as a
//! rigid-body simulation in ODE.
//!
//! A two-wheeled, LQR-balanced robot with two 4-DoF arms (model) is hit in
//! the torso front by a swinging 3.3 kg ball (impact). From the moment of
//! impact, each arm joint's DC motor ([`DcMotor`], motor) is commanded the
//! power of the paper's policy, `u_i(t) = e^{−θ_i t}` (the equation before
//! eq. 21, [`ArmPolicy`]), and once every `u_i < 0.25` the arms retract to
//! the nominal configuration under a fixed low-gain position controller.
//! The episode's cost is eq. 21:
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
//!
//! Files: [`UbotSettings`] (settings), [`ArmPolicy`] (policy), the episode
//! runner [`run_episode`] (episode) with its arm drives (arms) and wheel
//! gear play (backlash), what it reports ([`UbotEpisode`], outcome), the
//! poses it records ([`UbotTrace`], trace), and [`UbotError`] (error); the
//! body (model), the ball (impact), the motors (motor) and the balancer
//! (lqr, [`LqrError`]) are private to the episode.

mod arms;
mod backlash;
mod episode;
mod error;
mod impact;
mod lqr;
mod model;
mod motor;
mod outcome;
mod policy;
mod settings;
mod trace;

pub use arms::FRICTION_SMOOTHING;
pub use backlash::WHEEL_ROTOR_INERTIA;
pub use episode::{run_episode, run_policy, run_traced};
pub use error::{Rule, UbotError};
pub use lqr::LqrError;
pub use motor::DcMotor;
pub use outcome::{Failure, FailureCause, UbotEpisode};
pub use policy::{ArmPolicy, RETRACT_BELOW, THETA_BOUNDS};
pub use settings::UbotSettings;
pub use trace::{Frame, Pose, TraceBody, UbotTrace};
