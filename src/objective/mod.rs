//! What a trial runs: the [`Objective`] trait and its kinds.
//!
//! An objective takes a policy θ (in original units) and a random stream for
//! that trial, and returns one noisy cost. The synthetic kinds also know
//! their true cost mean and standard deviation, which the tests and the
//! comparison study score selections against.

mod branin;
mod external;
mod hartmann3;
mod noisy;
#[cfg(feature = "sim")]
mod pendulum;
mod two_minima;
#[cfg(feature = "sim")]
mod ubot;

pub use branin::Branin;
pub use external::External;
pub use hartmann3::Hartmann3;
pub use noisy::{FailureRate, NoisyFunction};
#[cfg(feature = "sim")]
pub use pendulum::Pendulum;
pub use two_minima::TwoMinima;
#[cfg(feature = "sim")]
pub use ubot::Ubot;

use rand_chacha::ChaCha8Rng;
use serde::Deserialize;

#[cfg(feature = "sim")]
use crate::sim::pendulum::{PendulumError, PendulumSettings};
#[cfg(feature = "sim")]
use crate::sim::ubot::{UbotError, UbotSettings};
use crate::space::Parameter;

/// A trial that produced no cost, or an objective that cannot be built.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum ObjectiveError {
    #[error("policy {theta:?} is invalid for {objective}: expected {expected} values")]
    PolicyLength {
        objective: &'static str,
        theta: Vec<f64>,
        expected: usize,
    },
    #[error("policy {theta:?} is invalid for {objective}: value {index} = {value:?} is outside [{low:?}, {high:?}]")]
    OutsideDomain {
        objective: &'static str,
        theta: Vec<f64>,
        index: usize,
        value: f64,
        low: f64,
        high: f64,
    },
    #[error("{objective} produced a non-finite cost ({cost}) at {theta:?}")]
    NonFiniteCost {
        objective: &'static str,
        theta: Vec<f64>,
        cost: f64,
    },
    #[error("{objective} failed: injected failure (failure_rate = {rate:?})")]
    Injected { objective: &'static str, rate: f64 },
    #[error("{objective} failed: failure_rate must be in [0, 1), got {rate:?}")]
    FailureRate { objective: &'static str, rate: f64 },
    #[error("external failed: its trials are run by hand: use `vbo suggest` and `vbo observe`")]
    ByHand,
    #[error("{objective} takes {expected} parameters, the scenario declares {got}")]
    ParameterCount {
        objective: &'static str,
        expected: usize,
        got: usize,
    },
    #[error("parameter {name} = [{low:?}, {high:?}] leaves {objective}'s domain [{domain_low:?}, {domain_high:?}]")]
    OutsideObjectiveDomain {
        objective: &'static str,
        name: String,
        low: f64,
        high: f64,
        domain_low: f64,
        domain_high: f64,
    },
    #[cfg(feature = "sim")]
    #[error("pendulum failed: {0}")]
    Pendulum(#[source] PendulumError),
    #[cfg(feature = "sim")]
    #[error("ubot failed: {0}")]
    Ubot(#[source] UbotError),
}

impl ObjectiveError {
    /// The key of the setting this error is about, when it is one (as the
    /// scenario file spells it below `[objective]`), so a scenario error can
    /// point at the key's own line.
    pub fn setting_key(&self) -> Option<&'static str> {
        match self {
            Self::FailureRate { .. } => Some("failure_rate"),
            #[cfg(feature = "sim")]
            Self::Pendulum(PendulumError::Setting { name, .. }) => Some(name),
            #[cfg(feature = "sim")]
            Self::Ubot(UbotError::Setting { key, .. }) => Some(key),
            _ => None,
        }
    }
}

/// One trial's outcome: the cost and any extra columns (after `cost` in the
/// journal, named by [`Objective::extra_columns`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Trial {
    pub cost: f64,
    pub extras: Vec<String>,
}

/// The true cost distribution at a policy, where it is known.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Truth {
    pub mean: f64,
    pub std: f64,
}

/// Something that runs one trial of a policy.
pub trait Objective: Send + Sync {
    /// A short name for messages.
    fn name(&self) -> &'static str;

    /// The domain the objective is defined on, one (low, high) per parameter.
    fn domain(&self) -> Vec<(f64, f64)>;

    /// Runs one trial of `theta` with the trial's own random stream.
    fn evaluate(&self, theta: &[f64], rng: &mut ChaCha8Rng) -> Result<Trial, ObjectiveError>;

    /// Names of the columns [`Trial::extras`] fills.
    fn extra_columns(&self) -> Vec<String> {
        Vec::new()
    }

    /// The true mean and standard deviation of the cost, if known in closed
    /// form.
    fn truth(&self, _theta: &[f64]) -> Option<Truth> {
        None
    }
}

/// Runs one trial and refuses a non-finite cost: the one gate between any
/// objective and the files (journal, grid), so no objective has to check.
pub fn checked_trial(
    objective: &dyn Objective,
    theta: &[f64],
    rng: &mut ChaCha8Rng,
) -> Result<Trial, ObjectiveError> {
    let trial = objective.evaluate(theta, rng)?;
    if !trial.cost.is_finite() {
        return Err(ObjectiveError::NonFiniteCost {
            objective: objective.name(),
            theta: theta.to_vec(),
            cost: trial.cost,
        });
    }
    Ok(trial)
}

/// The `[objective]` section of a scenario: which objective and its
/// settings.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum ObjectiveSpec {
    /// The 1-D cost of Fig. 1 ([`TwoMinima`]).
    TwoMinima {
        #[serde(default)]
        failure_rate: FailureRate,
    },
    /// Hartmann-3 with input-dependent noise ([`Hartmann3`]).
    Hartmann3 {
        #[serde(default)]
        failure_rate: FailureRate,
    },
    /// Branin with three minima of different risk ([`Branin`]).
    Branin {
        #[serde(default)]
        failure_rate: FailureRate,
    },
    /// The noisy pendulum swing-up of Fig. 2-4 ([`crate::sim::pendulum`]);
    /// every physical number is a setting of this section.
    #[cfg(feature = "sim")]
    Pendulum(PendulumSettings),
    /// The uBot-5 balance recovery of Fig. 5-7 ([`crate::sim::ubot`]);
    /// θ = [θ_left_pitch, θ_right_pitch, θ_lateral] ∈ [1, 15]³.
    #[cfg(feature = "sim")]
    Ubot(Box<UbotSettings>),
    /// Trials run outside vbo (a real robot), recorded by hand with
    /// `vbo suggest` / `vbo observe`; any number of parameters.
    External {},
}

impl ObjectiveSpec {
    /// Builds the objective, checking its settings.
    pub fn build(&self) -> Result<Box<dyn Objective>, ObjectiveError> {
        Ok(match self {
            ObjectiveSpec::TwoMinima { failure_rate } => failure_rate.wrap(TwoMinima)?,
            ObjectiveSpec::Hartmann3 { failure_rate } => failure_rate.wrap(Hartmann3)?,
            ObjectiveSpec::Branin { failure_rate } => failure_rate.wrap(Branin)?,
            ObjectiveSpec::External {} => Box::new(External),
            #[cfg(feature = "sim")]
            ObjectiveSpec::Ubot(settings) => Box::new(Ubot::new(settings.as_ref().clone())?),
            #[cfg(feature = "sim")]
            ObjectiveSpec::Pendulum(settings) => Box::new(Pendulum::new(settings.clone())?),
        })
    }
}

/// Checks that a scenario's parameters fit an objective: the right count,
/// each box inside the objective's domain. An objective with no domain of
/// its own ([`External`]) takes any parameters.
pub fn check_parameters(
    objective: &dyn Objective,
    parameters: &[Parameter],
) -> Result<(), ObjectiveError> {
    let domain = objective.domain();
    if domain.is_empty() {
        return Ok(());
    }
    if domain.len() != parameters.len() {
        return Err(ObjectiveError::ParameterCount {
            objective: objective.name(),
            expected: domain.len(),
            got: parameters.len(),
        });
    }
    for (p, &(domain_low, domain_high)) in parameters.iter().zip(&domain) {
        if p.low < domain_low || p.high > domain_high {
            return Err(ObjectiveError::OutsideObjectiveDomain {
                objective: objective.name(),
                name: p.name.clone(),
                low: p.low,
                high: p.high,
                domain_low,
                domain_high,
            });
        }
    }
    Ok(())
}

/// Refuses a policy outside the objective's own domain (the gate before a
/// simulator is handed θ).
fn check_domain(objective: &dyn Objective, theta: &[f64]) -> Result<(), ObjectiveError> {
    let domain = objective.domain();
    if theta.len() != domain.len() {
        return Err(ObjectiveError::PolicyLength {
            objective: objective.name(),
            theta: theta.to_vec(),
            expected: domain.len(),
        });
    }
    for (index, (&value, &(low, high))) in theta.iter().zip(&domain).enumerate() {
        if !value.is_finite() || value < low || value > high {
            return Err(ObjectiveError::OutsideDomain {
                objective: objective.name(),
                theta: theta.to_vec(),
                index,
                value,
                low,
                high,
            });
        }
    }
    Ok(())
}
