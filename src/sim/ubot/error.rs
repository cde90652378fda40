//! What can go wrong setting up or running a uBot episode, as typed values
//! (the key, the value and the rule it broke), so that a caller can react
//! to the cause and a user reads which setting to fix.

use super::super::ode::SimError;
use super::lqr::LqrError;

/// What can go wrong setting up or running an episode.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum UbotError {
    /// A setting of [`super::UbotSettings`] (or of a run) is outside the
    /// range the model is valid for.
    #[error("invalid uBot setting {key} = {value:?}: {rule}")]
    Setting {
        /// The TOML key (`shoulder_motor.supply_voltage` for a motor's).
        key: &'static str,
        value: f64,
        rule: Rule,
    },
    /// θ does not have the policy's 3 entries.
    #[error("invalid uBot policy: θ has {len} entries, the uBot policy has 3")]
    PolicyLength { len: usize },
    /// An entry of θ is outside the paper's box (or not a number).
    #[error("invalid uBot policy: θ[{index}] = {value:?} is outside [{low:?}, {high:?}]")]
    PolicyOutOfBox {
        index: usize,
        value: f64,
        low: f64,
        high: f64,
    },
    /// The simulation ran away numerically (a body faster than 1 km/s or
    /// spinning faster than 10⁴ rad/s): the settings make the model stiff
    /// at this step size.
    #[error("the uBot simulation diverged at t = {time:?} s (a body ran away numerically): the settings are too stiff for dt; lower dt or soften the motors")]
    Diverged { time: f64 },
    #[error(transparent)]
    Sim(#[from] SimError),
    #[error("the balancer could not be designed: {0}")]
    Lqr(#[from] LqrError),
}

/// The rule a setting broke.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum Rule {
    /// Outside the physically sensible closed range `[low, high]` (unit
    /// `unit`) documented on the setting.
    #[error("must be a number in [{low:?}, {high:?}] {unit}")]
    Range {
        low: f64,
        high: f64,
        unit: &'static str,
    },
    /// The step must fit at least ten times into the horizon.
    #[error("must be at most a tenth of the horizon ({horizon:?} s)")]
    StepOverHorizon { horizon: f64 },
    /// The initial tilt must be inside the failure set's boundary.
    #[error("its magnitude must be below failure_tilt ({failure_tilt:?} rad)")]
    TiltBeyondFailure { failure_tilt: f64 },
}

impl UbotError {
    /// The error for `key = value` outside `[low, high] unit`.
    pub(crate) fn range(
        key: &'static str,
        value: f64,
        low: f64,
        high: f64,
        unit: &'static str,
    ) -> Self {
        Self::Setting {
            key,
            value,
            rule: Rule::Range { low, high, unit },
        }
    }
}

/// Checks that `value` is a number in `[low, high]`.
pub(crate) fn in_range(
    key: &'static str,
    value: f64,
    low: f64,
    high: f64,
    unit: &'static str,
) -> Result<(), UbotError> {
    if (low..=high).contains(&value) {
        Ok(())
    } else {
        Err(UbotError::range(key, value, low, high, unit))
    }
}
