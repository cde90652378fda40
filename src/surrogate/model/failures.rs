//! The failure part of a model fitted with failure flags (issue #17): the
//! failed trials, the classifier of failures over every trial, and the
//! failed trials' cost, so that [`Model::predict_mixture`] gives the
//! mixture of [`crate::surrogate::mixture`]. The cost model of the
//! [`Model`] itself then holds the trials that did not fail.

use rand::Rng;

use super::{fit, to_unit, Model, ModelError};
use crate::surrogate::classifier::Classifier;
use crate::surrogate::failure_cost::FailureCostModel;
use crate::surrogate::fit::FitSettings;
use crate::surrogate::mixture::{FailureCost, MixturePrediction};

/// The failed trials and what the model learned from them.
#[derive(Debug, Clone)]
pub struct Failures {
    /// The failed trials' policies, in original units.
    x: Vec<Vec<f64>>,
    /// Their costs.
    y: Vec<f64>,
    /// `p(fail | z)`, fitted to the trials that did not fail (first) and
    /// the failed ones, in model space.
    classifier: Classifier,
    /// What a failed trial costs, fitted to the failed ones in model space.
    cost: FailureCostModel,
}

impl Failures {
    /// The failed trials' policies, in original units.
    pub fn x(&self) -> &[Vec<f64>] {
        &self.x
    }

    /// The failed trials' costs.
    pub fn y(&self) -> &[f64] {
        &self.y
    }

    pub fn classifier(&self) -> &Classifier {
        &self.classifier
    }

    /// What a failed trial costs, at a model-space policy.
    pub fn cost(&self) -> &FailureCostModel {
        &self.cost
    }
}

/// The classifier's training flags: the model's own (successful) trials
/// first, then the failed ones.
fn flags(ok: usize, failed: usize) -> Vec<bool> {
    let mut flags = vec![false; ok];
    flags.resize(ok + failed, true);
    flags
}

/// The failure cost fitted to the failed trials' model-space policies `z`
/// (the tail of [`Model::classifier_inputs`]) and their costs.
fn failure_cost(z: &[Vec<f64>], y: &[f64]) -> Result<FailureCostModel, ModelError> {
    FailureCostModel::fit(z, y).ok_or_else(|| {
        ModelError::Inconsistent("failures needs at least one finite cost".to_owned())
    })
}

impl Model {
    /// Fits the cost model of `kind` to the trials that did not fail and a
    /// GP classifier of failures to all of them (`failed[i]` flags trial
    /// `i`); the failed trials' costs give the [`FailureCostModel`]. Without a failed
    /// trial this is [`Model::fit_from`]. At least 2 trials must not have
    /// failed. `warm` starts the cost model ([`Model::fit_from`]).
    #[allow(clippy::too_many_arguments)]
    pub fn fit_with_failures<R: Rng + ?Sized>(
        warm: Option<&super::WarmStart>,
        kind: super::SurrogateKind,
        parameters: Vec<String>,
        bounds: &[(f64, f64)],
        constraints: Vec<super::LinearConstraint>,
        x: &[Vec<f64>],
        y: &[f64],
        failed: &[bool],
        settings: &FitSettings,
        rng: &mut R,
    ) -> Result<Model, ModelError> {
        fit::validate(x, y)?;
        if failed.len() != x.len() {
            return Err(ModelError::FlagCount {
                flags: failed.len(),
                trials: x.len(),
            });
        }
        let pick = |want: bool| -> (Vec<Vec<f64>>, Vec<f64>) {
            x.iter()
                .zip(y)
                .zip(failed)
                .filter(|(_, &f)| f == want)
                .map(|((x, &y), _)| (x.clone(), y))
                .unzip()
        };
        let (x_ok, y_ok) = pick(false);
        let (x_fail, y_fail) = pick(true);
        if FailureCost::of(&y_fail).is_none() {
            return Model::fit_from(
                warm,
                kind,
                parameters,
                bounds,
                constraints,
                x,
                y,
                settings,
                rng,
            );
        };
        if x_ok.len() < 2 {
            return Err(ModelError::TooFewSuccesses {
                ok: x_ok.len(),
                failed: x_fail.len(),
            });
        }
        let mut model = Model::fit_from(
            warm,
            kind,
            parameters,
            bounds,
            constraints,
            &x_ok,
            &y_ok,
            settings,
            rng,
        )?;
        let z = model.classifier_inputs(&x_fail);
        let classifier = Classifier::fit(&z, &flags(x_ok.len(), x_fail.len()), settings, rng)?;
        let cost = failure_cost(&z[x_ok.len()..], &y_fail)?;
        model.failures = Some(Failures {
            x: x_fail,
            y: y_fail,
            classifier,
            cost,
        });
        Ok(model)
    }

    /// The failure part, for a model fitted with failure flags.
    pub fn failures(&self) -> Option<&Failures> {
        self.failures.as_ref()
    }

    /// The mixture's predictive at θ (original units), for a model with a
    /// failure part.
    pub fn predict_mixture(&self, theta: &[f64]) -> Option<MixturePrediction> {
        let failures = self.failures.as_ref()?;
        let z = self.to_model_space(theta);
        Some(MixturePrediction {
            fail_probability: failures.classifier.probability(&z),
            ok: self.predict(theta),
            failure: failures.cost.at(&z),
        })
    }

    /// The classifier's inputs in model space: this model's trials, then
    /// `failed`.
    fn classifier_inputs(&self, failed: &[Vec<f64>]) -> Vec<Vec<f64>> {
        self.x
            .iter()
            .chain(failed)
            .map(|t| to_unit(&self.input, t))
            .collect()
    }

    /// Rebuilds the failure part from `model.json`'s: the classifier at its
    /// saved hyperparameters (no fit).
    pub(super) fn with_failures(
        mut self,
        x: Vec<Vec<f64>>,
        y: Vec<f64>,
        log_hyperparameters: &[f64],
    ) -> Result<Model, ModelError> {
        let dim = self.parameters.len();
        if x.len() != y.len() || x.iter().any(|t| t.len() != dim) {
            return Err(ModelError::Inconsistent(format!(
                "failures needs as many costs as policies, each of {dim} parameters"
            )));
        }
        let z = self.classifier_inputs(&x);
        let cost = failure_cost(&z[self.x.len()..], &y)?;
        let classifier = Classifier::at(&z, &flags(self.x.len(), x.len()), log_hyperparameters)?;
        self.failures = Some(Failures {
            x,
            y,
            classifier,
            cost,
        });
        Ok(self)
    }
}
