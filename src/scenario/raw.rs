//! The scenario file as written: flat tables that serde reads with the
//! spans the error messages need. The validator in the parent module turns
//! them into a [`Scenario`](super::Scenario).

use std::collections::BTreeMap;

use serde::Deserialize;
use toml::Spanned;

use crate::design::Design;
use crate::objective::ObjectiveSpec;
use crate::optimizer::{FailureModel, Preset, PriorChoice, SurrogateKind};
use crate::surrogate::fit::FlatFit;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawScenario {
    pub(super) name: Spanned<String>,
    pub(super) objective: Spanned<ObjectiveSpec>,
    pub(super) parameters: Spanned<Vec<RawParameter>>,
    #[serde(default)]
    pub(super) constraints: Vec<RawConstraint>,
    pub(super) surrogate: RawSurrogate,
    pub(super) phases: Spanned<Vec<RawPhase>>,
    #[serde(default)]
    pub(super) acquisition: RawAcquisition,
    #[serde(default)]
    pub(super) report: RawReport,
    pub(super) failures: Option<RawFailures>,
    #[serde(default)]
    pub(super) preset: Preset,
}

#[derive(Deserialize, Clone, Copy, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub(super) enum FailureKind {
    Stop,
    Skip,
    Retry,
    Penalty,
}

/// The `[failures]` section as written: flat, like a phase, so that a
/// setting of another policy is refused by name.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawFailures {
    pub(super) policy: Spanned<FailureKind>,
    pub(super) retries: Option<Spanned<i64>>,
    pub(super) penalty: Option<Spanned<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawParameter {
    pub(super) name: Spanned<String>,
    pub(super) low: Spanned<f64>,
    pub(super) high: Spanned<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawConstraint {
    pub(super) a: Spanned<BTreeMap<String, f64>>,
    pub(super) b: Spanned<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawSurrogate {
    pub(super) kind: SurrogateKind,
    #[serde(default = "default_model_restarts")]
    pub(super) restarts: Spanned<i64>,
    #[serde(default = "default_priors")]
    pub(super) priors: PriorChoice,
    pub(super) max_points: Option<Spanned<i64>>,
    #[serde(default)]
    pub(super) flat_fit: FlatFit,
    #[serde(default)]
    pub(super) failures: FailureModel,
    #[serde(default)]
    pub(super) warm_start: bool,
    pub(super) screening_evals: Option<Spanned<i64>>,
    pub(super) lambda_scale: Option<Spanned<f64>>,
}

pub(super) fn default_model_restarts() -> Spanned<i64> {
    Spanned::new(0..0, 10)
}

pub(super) fn default_priors() -> PriorChoice {
    PriorChoice::Default
}

#[derive(Deserialize, Clone, Copy, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub(super) enum PhaseKind {
    Random,
    Ei,
    Cb,
    RandomizedCb,
    Eri,
    RiskEi,
}

/// A phase as written: a flat table, since serde's tagged enums cannot carry
/// the spans the error messages need; settings that do not belong to the
/// kind are refused in validation.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawPhase {
    pub(super) kind: Spanned<PhaseKind>,
    pub(super) count: Spanned<i64>,
    pub(super) xi: Option<Spanned<f64>>,
    pub(super) epsilon: Option<Spanned<f64>>,
    pub(super) kappa: Option<Spanned<f64>>,
    pub(super) xi0: Option<Spanned<f64>>,
    pub(super) design: Option<Spanned<Design>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawAcquisition {
    #[serde(default = "default_acquisition_restarts")]
    pub(super) restarts: Spanned<i64>,
    #[serde(default = "default_nodes")]
    pub(super) nodes: Spanned<i64>,
}

impl Default for RawAcquisition {
    fn default() -> Self {
        Self {
            restarts: default_acquisition_restarts(),
            nodes: default_nodes(),
        }
    }
}

pub(super) fn default_acquisition_restarts() -> Spanned<i64> {
    Spanned::new(0..0, 25)
}

/// The Gauss-Hermite node count used unless a scenario says otherwise
/// (chosen by the acquisition's accuracy test).
pub(super) fn default_nodes() -> Spanned<i64> {
    Spanned::new(0..0, crate::acquisition::DEFAULT_NODES as i64)
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawReport {
    #[serde(default = "no_kappas")]
    pub(super) kappas: Spanned<Vec<f64>>,
    #[serde(default = "no_trials")]
    pub(super) trials: Spanned<i64>,
    pub(super) selection: Option<Spanned<String>>,
    pub(super) ignorance: Option<Spanned<f64>>,
}

pub(super) fn no_trials() -> Spanned<i64> {
    Spanned::new(0..0, 0)
}

impl Default for RawReport {
    fn default() -> Self {
        Self {
            kappas: no_kappas(),
            trials: no_trials(),
            selection: None,
            ignorance: None,
        }
    }
}

pub(super) fn no_kappas() -> Spanned<Vec<f64>> {
    Spanned::new(0..0, Vec::new())
}
