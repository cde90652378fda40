//! Algorithm 1 as an ask/tell optimizer: [`Optimizer::suggest`] returns the
//! next policy (refitting the surrogate first), [`Optimizer::observe`]
//! records its cost, and [`Optimizer::fail`] records a trial that produced
//! none, per the [`FailurePolicy`] of its [`OptimizerSettings`].
//!
//! The optimizer knows nothing of scenario files, objectives or journals: it
//! is given [`OptimizerSettings`] and the trials, and answers with policies.
//!
//! Reproducibility: every random choice for trial `i` (random policies, the
//! ε coin, a randomized κ, the fit's and the acquisition's restarts) comes
//! from its own ChaCha8 stream derived from `(seed, i)`, so the suggestion
//! for trial `i` depends only on the seed and the trials before it. That is
//! what lets `--resume` reproduce an uninterrupted run exactly.

use std::sync::Arc;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

mod preset;
mod search;
mod selection;
mod settings;

pub use selection::{select, select_by, RiskSelection};

pub use preset::{Preset, PLUS_KAPPA};
pub use settings::{
    AcquisitionSettings, FailureModel, FailurePolicy, OptimizerSettings, OptimizerSettingsBuilder,
    Phase, PriorChoice, Selection, SettingsError, SurrogateKind, SurrogateSettings, MAX_COST,
    MAX_NODES,
};

use crate::acquisition::{AcquisitionError, Criterion, SelectionRule};
use crate::design::{self, Design};
use crate::optim::{uniform_start, OptimError, Slsqp};
use crate::space::{self, PolicyError};
use crate::surrogate::fit::{self, FitSettings};
use crate::surrogate::model::{Model, ModelError, WarmStart};
use crate::surrogate::prior::Priors;

/// Why the optimizer could not suggest or record a trial.
#[derive(Debug, thiserror::Error)]
pub enum BoError {
    #[error("refusing trial {iteration}: the cost {cost} is not a finite number")]
    NonFiniteCost { iteration: usize, cost: f64 },
    #[error("refusing trial {iteration}: {source}")]
    OutsideSpace {
        iteration: usize,
        #[source]
        source: PolicyError,
    },
    #[error("fitting the surrogate to {trials} trials failed: {source}")]
    Fit {
        trials: usize,
        #[source]
        source: ModelError,
    },
    #[error("maximizing the acquisition failed: {0}")]
    Acquisition(#[from] AcquisitionError),
    #[error("the policy space is invalid: {0}")]
    Space(#[from] OptimError),
    #[error("suggesting beside {pending} pending trials: {source}")]
    Pending {
        pending: usize,
        #[source]
        source: ModelError,
    },
}

/// Which purpose a random stream serves within one trial.
#[derive(Debug, Clone, Copy)]
pub enum Stream {
    /// Choosing the policy (the ε coin, κ, random policies, restarts).
    Suggest = 0,
    /// Running the trial (the objective's noise).
    Trial = 1,
}

/// The random stream for purpose `stream` of trial `index` (0-based).
pub fn stream(seed: u64, index: usize, stream: Stream) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(2 * index as u64 + stream as u64);
    rng
}

/// The next policy to try and how it was chosen.
#[derive(Debug, Clone, PartialEq)]
pub struct Suggestion {
    pub theta: Vec<f64>,
    /// The phase's name (`random`, `ei`, `cb`, `randomized_cb`, `eri`), or
    /// `retry` for a failed policy tried again.
    pub phase: &'static str,
    /// The κ used (CB, randomized CB, ERI).
    pub kappa: Option<f64>,
    /// Whether the policy was drawn at random (a random phase or the ε coin).
    pub random: bool,
}

/// Policies suggested together ([`Optimizer::suggest_batch`]), in member
/// order, and the model fitted to the real trials that chose them (`None`
/// when no member needed one: random phases, ε coins, a retry).
#[derive(Debug, Clone)]
pub struct Batch {
    pub suggestions: Vec<Suggestion>,
    pub model: Option<Model>,
}

/// The phase name of a failed policy run again ([`FailurePolicy::Retry`]).
pub(crate) const RETRY: &str = "retry";

/// A failed policy waiting to be run again, and how many more tries it gets
/// after that one.
#[derive(Debug, Clone, PartialEq)]
struct Retry {
    theta: Vec<f64>,
    left: usize,
}

/// The ask/tell optimizer: Algorithm 1, one trial at a time.
#[derive(Debug, Clone)]
pub struct Optimizer {
    settings: OptimizerSettings,
    seed: u64,
    /// The policies and costs the surrogate learns from (failed trials are
    /// absent, or present with their penalty cost).
    x: Vec<Vec<f64>>,
    y: Vec<f64>,
    /// Which of them failed (with a cost: a fall, a penalty).
    failed: Vec<bool>,
    /// Trials recorded, failed ones included: the index of the next trial.
    trials: usize,
    retry: Option<Retry>,
    /// An earlier fit's optimum, to start the next fits from when the
    /// settings ask for warm starts.
    warm: Option<Arc<WarmStart>>,
}

impl Optimizer {
    pub fn new(settings: OptimizerSettings, seed: u64) -> Self {
        Self {
            settings,
            seed,
            x: Vec::new(),
            y: Vec::new(),
            failed: Vec::new(),
            trials: 0,
            retry: None,
            warm: None,
        }
    }

    /// The earlier fit to start later fits from
    /// ([`SurrogateSettings::warm_start`]): a fit uses it only when it was
    /// made with fewer trials with a cost than the fit has. A run sets the
    /// one with the most trials below the next fit's, kept in its folder
    /// ([`crate::experiment`]), so a resumed or hand-run fit starts where the
    /// uninterrupted run's did.
    pub fn set_warm_start(&mut self, warm: Option<WarmStart>) {
        self.warm = warm.map(Arc::new);
    }

    /// The earlier fit later fits start from, if one was set.
    pub fn warm_start(&self) -> Option<&WarmStart> {
        self.warm.as_deref()
    }

    pub fn settings(&self) -> &OptimizerSettings {
        &self.settings
    }

    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// The trials recorded so far, failed ones included.
    pub fn trials(&self) -> usize {
        self.trials
    }

    pub fn x(&self) -> &[Vec<f64>] {
        &self.x
    }

    pub fn y(&self) -> &[f64] {
        &self.y
    }

    /// Records the cost of one trial of `theta`; refuses a non-finite cost or
    /// a policy outside the box or the constraints.
    pub fn observe(&mut self, theta: &[f64], cost: f64) -> Result<(), BoError> {
        self.record(theta, Some(cost), false)?;
        self.retry = None;
        Ok(())
    }

    /// [`Optimizer::observe`] for a trial that failed and still has a
    /// cost (a uBot fall: h plus the energy spent), which the failure
    /// mixture ([`FailureModel::Mixture`]) learns as a fall.
    pub fn observe_fall(&mut self, theta: &[f64], cost: f64) -> Result<(), BoError> {
        self.record(theta, Some(cost), true)?;
        self.retry = None;
        Ok(())
    }

    /// Records a trial of `theta` that produced no cost, per the scenario's
    /// failure policy: left out of the model (stop, skip, retry) or learnt
    /// with the penalty cost, which is returned for the journal. Under
    /// `retry` the next suggestion is `theta` again while tries remain.
    pub fn fail(&mut self, theta: &[f64]) -> Result<Option<f64>, BoError> {
        let cost = match self.settings.failures() {
            FailurePolicy::Penalty { cost } => Some(cost),
            _ => None,
        };
        self.record_failure(theta, cost)?;
        Ok(cost)
    }

    /// Records a failed trial as a journal holds it (with or without a
    /// penalty cost), for replaying a journal.
    pub fn record_failure(&mut self, theta: &[f64], cost: Option<f64>) -> Result<(), BoError> {
        self.record(theta, cost, true)?;
        let FailurePolicy::Retry { retries } = self.settings.failures() else {
            self.retry = None;
            return Ok(());
        };
        let left = match self.retry.take() {
            Some(r) if r.theta == theta => r.left,
            _ => retries,
        };
        self.retry = (left > 0).then(|| Retry {
            theta: theta.to_vec(),
            left: left - 1,
        });
        Ok(())
    }

    fn record(&mut self, theta: &[f64], cost: Option<f64>, failed: bool) -> Result<(), BoError> {
        let iteration = self.trials + 1;
        if let Some(cost) = cost.filter(|c| !c.is_finite()) {
            return Err(BoError::NonFiniteCost { iteration, cost });
        }
        self.settings
            .space()
            .check_policy(theta)
            .map_err(|source| BoError::OutsideSpace { iteration, source })?;
        if let Some(cost) = cost {
            self.x.push(theta.to_vec());
            self.y.push(cost);
            self.failed.push(failed);
        }
        self.trials += 1;
        Ok(())
    }

    /// The policy for the next trial: a failed policy again while the
    /// `retry` policy allows, else the schedule's choice. After the
    /// schedule's last phase it keeps using that phase (for trials run by
    /// hand past the plan).
    pub fn suggest(&self) -> Result<Suggestion, BoError> {
        self.suggest_with_model().map(|(suggestion, _)| suggestion)
    }

    /// [`suggest`](Self::suggest), with the model the acquisition was
    /// maximized on (`None` when no model chose the policy: a random phase,
    /// the ε coin, a retry), so that a caller can report the prediction at
    /// the suggestion without a second fit, whose random stream would
    /// differ from the one the suggestion used.
    pub fn suggest_with_model(&self) -> Result<(Suggestion, Option<Model>), BoError> {
        let mut model = None;
        let suggestion = match self.due_retry(&[]) {
            Some(retry) => retry,
            None => self.choose(self.trials, &[], &mut model)?,
        };
        Ok((suggestion, model))
    }

    /// The policies for the next `count` trials, to run at once, while the
    /// trials of `pending` (policies suggested before and not yet recorded)
    /// are still running: the members are chosen in turn, each with the
    /// pending policies and the members before it believed at their
    /// predicted mean (the kriging believer, see
    /// [`crate::surrogate::believer`]), so that they spread instead of
    /// piling onto one optimum of the acquisition.
    ///
    /// Member `j` is the suggestion for trial `N + k + j` (N trials
    /// recorded, k pending): its phase, its ε coin, its κ and its
    /// acquisition restarts come from that trial's stream, as for a trial
    /// suggested alone. The surrogate is fitted once per batch, to the real
    /// trials only, with the stream of the first member that needs a model
    /// (right after its coin and κ, where [`suggest`](Self::suggest) fits):
    /// believing costs no refit, and with nothing pending the batch of one
    /// is [`suggest`](Self::suggest), bit for bit. A retry due under the
    /// failure policy is the first member, unless it is already pending.
    /// The same trials, pending policies, seed and `count` give the same
    /// batch.
    pub fn suggest_batch(&self, pending: &[Vec<f64>], count: usize) -> Result<Batch, BoError> {
        let mut believed = pending.to_vec();
        let mut model = None;
        let mut suggestions = Vec::with_capacity(count);
        for member in 0..count {
            let suggestion = match self.due_retry(pending).filter(|_| member == 0) {
                Some(retry) => retry,
                None => self.choose(self.trials + believed.len(), &believed, &mut model)?,
            };
            believed.push(suggestion.theta.clone());
            suggestions.push(suggestion);
        }
        Ok(Batch { suggestions, model })
    }

    /// The failed policy to run again, if the failure policy has a retry
    /// due and it is not among `pending` already.
    fn due_retry(&self, pending: &[Vec<f64>]) -> Option<Suggestion> {
        let retry = self
            .retry
            .as_ref()
            .filter(|r| !pending.contains(&r.theta))?;
        Some(Suggestion {
            theta: retry.theta.clone(),
            phase: RETRY,
            kappa: None,
            random: false,
        })
    }

    /// The schedule's choice for trial `index` with the policies of
    /// `believed` pending, fitting `model` first if this is the batch's
    /// first member that needs one.
    fn choose(
        &self,
        index: usize,
        believed: &[Vec<f64>],
        model: &mut Option<Model>,
    ) -> Result<Suggestion, BoError> {
        let phases = self.settings.phases();
        let selection = self
            .settings
            .phase_of(index)
            .or(phases.last())
            .map_or(Selection::Random, |p| p.selection);
        let mut rng = stream(self.seed, index, Stream::Suggest);
        let space = self.settings.space().slsqp()?;
        let random_policy = |rng: &mut ChaCha8Rng| uniform_start(&space, rng);
        let phase = selection.name();
        let (criterion, kappa) = match selection {
            Selection::Random => {
                let theta = match self.settings.phase_at(index) {
                    Some((start, p)) if p.design == Design::Lhs => design::latin_hypercube(
                        self.settings.space(),
                        self.seed,
                        start,
                        p.count,
                        index - start,
                        &mut rng,
                        random_policy,
                    ),
                    _ => random_policy(&mut rng),
                };
                return Ok(Suggestion {
                    theta,
                    phase,
                    kappa: None,
                    random: true,
                });
            }
            Selection::Ei { xi, epsilon } => {
                if rng.gen::<f64>() < epsilon {
                    return Ok(Suggestion {
                        theta: random_policy(&mut rng),
                        phase,
                        kappa: None,
                        random: true,
                    });
                }
                let criterion = match self.settings.surrogate().kind {
                    SurrogateKind::Gp => Criterion::GpEi { xi },
                    SurrogateKind::Vhgp => Criterion::VhgpEi {
                        xi,
                        nodes: self.settings.acquisition().nodes,
                    },
                };
                (criterion, None)
            }
            Selection::Cb { kappa } => (Criterion::Cb { kappa }, Some(kappa)),
            Selection::RandomizedCb => {
                let kappa: f64 = rng.sample(StandardNormal);
                (Criterion::Cb { kappa }, Some(kappa))
            }
            Selection::RiskEi { kappa, xi, epsilon } => {
                if epsilon > 0.0 && rng.gen::<f64>() < epsilon {
                    return Ok(Suggestion {
                        theta: random_policy(&mut rng),
                        phase,
                        kappa: None,
                        random: true,
                    });
                }
                (Criterion::RiskEi { kappa, xi }, Some(kappa))
            }
            Selection::Eri { kappa, xi0 } => (
                Criterion::Eri {
                    kappa,
                    xi0,
                    nodes: self.settings.acquisition().nodes,
                },
                Some(kappa),
            ),
        };
        let model: &Model = match model {
            Some(model) => model,
            None => model.insert(self.fit_with(&mut rng, self.flags())?),
        };
        let z = search::maximize(
            model,
            &criterion,
            believed,
            self.settings.acquisition(),
            &mut rng,
        )?;
        Ok(Suggestion {
            theta: self.settings.space().clamp(model.from_model_space(&z)),
            phase,
            kappa,
            random: false,
        })
    }

    /// Fits the scenario's surrogate to every trial so far, with the stream
    /// of the next trial (the final model of a run uses index = N).
    pub fn fit(&self) -> Result<Model, BoError> {
        self.fit_with(
            &mut stream(self.seed, self.trials(), Stream::Suggest),
            self.flags(),
        )
    }

    /// The failure flags of the trials with a cost, when the scenario
    /// models failures as falls ([`FailureModel::Mixture`]).
    fn flags(&self) -> Option<&[bool]> {
        (self.settings.surrogate().failures == FailureModel::Mixture).then_some(&self.failed[..])
    }

    /// [`Optimizer::fit`] with a failure part ([`Model::fit_with_failures`]):
    /// `failed[i]` flags the trial of [`Optimizer::x`]`[i]` (a uBot fall,
    /// a failure recorded with its penalty), on the same random stream.
    pub fn fit_with_failures(&self, failed: &[bool]) -> Result<Model, BoError> {
        if failed.len() != self.x.len() {
            return Err(BoError::Fit {
                trials: self.x.len(),
                source: ModelError::FlagCount {
                    flags: failed.len(),
                    trials: self.x.len(),
                },
            });
        }
        let rng = &mut stream(self.seed, self.trials(), Stream::Suggest);
        self.fit_with(rng, Some(failed))
    }

    /// Fits to the trials with a cost, or to the latest
    /// [`max_points`](SurrogateSettings::max_points) of them; with their
    /// failure flags, a model with a failure part.
    fn fit_with(&self, rng: &mut ChaCha8Rng, failed: Option<&[bool]>) -> Result<Model, BoError> {
        let surrogate = self.settings.surrogate();
        let start = surrogate
            .max_points
            .map_or(0, |m| self.y.len().saturating_sub(m));
        let settings = FitSettings {
            restarts: surrogate.restarts,
            priors: match surrogate.priors {
                PriorChoice::Default => Priors::default(),
                PriorChoice::None => Priors::None,
            },
            flat_fit: surrogate.flat_fit,
            screening_max_evals: surrogate.screening_evals.unwrap_or(fit::MAX_EVALS),
            lambda_scale: surrogate.lambda_scale,
            ..FitSettings::default()
        };
        let space = self.settings.space();
        let (x, y) = (&self.x[start..], &self.y[start..]);
        let warm = self
            .warm
            .as_deref()
            .filter(|w| surrogate.warm_start && w.trials < self.y.len());
        // With fewer than 2 trials that did not fail, the failures count
        // as costs for now.
        let failed = failed
            .map(|f| f.get(start..).unwrap_or_default())
            .filter(|f| f.iter().filter(|&&fell| !fell).count() >= 2);
        match failed {
            None => Model::fit_from(
                warm,
                surrogate.kind,
                space.names(),
                &space.bounds(),
                space.linear_constraints(),
                x,
                y,
                &settings,
                rng,
            ),
            Some(failed) => Model::fit_with_failures(
                warm,
                surrogate.kind,
                space.names(),
                &space.bounds(),
                space.linear_constraints(),
                x,
                y,
                failed,
                &settings,
                rng,
            ),
        }
        .map_err(|source| BoError::Fit {
            trials: self.y.len() - start,
            source,
        })
    }

    /// For each κ, the policy maximizing CB (eq. 19) on `model`, with its
    /// predicted mean and std in original units. No new trials.
    pub fn select(&self, model: &Model, kappas: &[f64]) -> Result<Vec<RiskSelection>, BoError> {
        self.select_by(model, SelectionRule::Cb, kappas)
    }

    /// [`Optimizer::select`] by `rule` (eq. 19 or the risk bound), on the
    /// same random stream, so the rules differ only through their scores.
    pub fn select_by(
        &self,
        model: &Model,
        rule: SelectionRule,
        kappas: &[f64],
    ) -> Result<Vec<RiskSelection>, BoError> {
        let mut rng = stream(self.seed, self.trials(), Stream::Trial);
        select_by(
            model,
            rule,
            kappas,
            self.settings.acquisition().restarts,
            &mut rng,
        )
    }
}

/// The model-space problem: the unit box and the model's constraints there.
pub(crate) fn model_space(model: &Model) -> Result<Slsqp, OptimError> {
    let d = model.parameters().len();
    space::problem(
        (vec![0.0; d], vec![1.0; d]),
        model.constraints_in_model_space(),
    )
}
