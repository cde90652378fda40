//! Ask/tell over a journal: a program that runs its own trials (the Python
//! bindings, a user's robot loop) asks a [`Session`] for each policy and
//! tells it the cost, and the session keeps the same crash-safe
//! `evaluations.csv` that `vbo run` writes and `vbo suggest` / `vbo observe`
//! read and extend. A journal started here continues with the command line,
//! and the reverse, even while both are in use: before each suggestion and
//! each record the session re-reads the journal and, when another process
//! has added trials, replays it.
//!
//! Recorded rows carry the phase of the suggestion they answer (`random`,
//! `ei`, `retry`, …), as `vbo run` writes them, so a session told the costs
//! of a run's trials rewrites that run's journal byte for byte; a policy
//! other than the pending suggestion is recorded as `manual`.
//!
//! The journal does not record the seed: the suggestions depend on the
//! trials and the seed the reader is given. Python's `seed` defaults to 0,
//! the command line's `--seed` to 1, so a journal handed over with the
//! defaults gets other suggestions without a warning, and `vbo observe`
//! records a policy Python suggested as `manual` (with its stderr note).
//! Hand over with the same seed on both sides.
//!
//! Also here: the plain-value forms of a schedule's phases and of a named
//! policy, and predictions at many points, which the bindings convert to
//! and from their own types.

use std::path::{Path, PathBuf};

use super::hand::{append_by_hand, lock_by_hand};
use super::journal::{self, Layout, Row};
use super::{
    fall_column, io, replay, write_atomically, write_selections, ExperimentError, Outcome,
};
use crate::design::Design;
use crate::optimizer::{
    Optimizer, OptimizerSettings, Phase, Preset, RiskSelection, Selection, SettingsError,
    Suggestion,
};
use crate::scenario::{Scenario, DEFAULT_EPSILON, DEFAULT_XI};
use crate::surrogate::model::Model;

/// Why a session, a phase or a policy given as plain values was refused.
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    #[error(transparent)]
    Experiment(#[from] ExperimentError),
    #[error(transparent)]
    Settings(#[from] SettingsError),
    #[error("unknown parameter {name:?} (known: {known})")]
    UnknownParameter { name: String, known: String },
    #[error("parameter {name:?} is missing: a policy gives every parameter ({known})")]
    MissingParameter { name: String, known: String },
    #[error("`phases[{index}].kind`: unknown phase kind {kind:?} (known: random, ei, cb, randomized_cb, eri, risk_ei)")]
    UnknownPhase { index: usize, kind: String },
    #[error(
        "`phases[{index}].{option}`: does not apply to a phase of this kind (it takes: {takes})"
    )]
    PhaseOption {
        index: usize,
        option: String,
        takes: String,
    },
    #[error("`phases[{index}].{option}`: is required for this kind of phase")]
    PhaseRequired { index: usize, option: &'static str },
    #[error("unknown preset {0:?} (known: none, vbo-plus)")]
    UnknownPreset(String),
    #[error("a point has {found} values but the model has {expected} parameters")]
    Columns { found: usize, expected: usize },
}

/// The optimizer of one search whose trials are run by the caller, with its
/// journal (or none: the trials are then kept in memory only).
#[derive(Debug, Clone)]
pub struct Session {
    optimizer: Optimizer,
    journal: Option<PathBuf>,
    layout: Layout,
    /// The latest suggestion and the trial slot (0-based) it was made for.
    last: Option<(usize, Suggestion)>,
    /// Policies handed out by [`Session::suggest_batch`] and not yet
    /// recorded, in the order handed out.
    pending: Vec<Suggestion>,
}

impl Session {
    /// A session over `settings`, continuing `journal` if it exists (it is
    /// created with its header at the first record otherwise).
    pub fn new(
        settings: OptimizerSettings,
        seed: u64,
        journal: Option<&Path>,
    ) -> Result<Self, ExperimentError> {
        let layout = Layout {
            parameters: settings.space().names(),
            extras: Vec::new(),
        };
        Self::open(Optimizer::new(settings, seed), journal, layout)
    }

    /// A session over a scenario's settings. Its objective is not run; one
    /// that records extra journal columns cannot keep a journal here (its
    /// trials are not run by hand).
    pub fn from_scenario(
        scenario: &Scenario,
        seed: u64,
        journal: Option<&Path>,
    ) -> Result<Self, ExperimentError> {
        let layout = super::journal_layout(scenario);
        if journal.is_some() && !layout.extras.is_empty() {
            return Err(ExperimentError::NotByHand {
                objective: scenario.objective().name(),
                columns: layout.extras.join(", "),
            });
        }
        let optimizer = Optimizer::new(scenario.settings().clone(), seed);
        Self::open(optimizer, journal, layout)
    }

    fn open(
        optimizer: Optimizer,
        journal: Option<&Path>,
        layout: Layout,
    ) -> Result<Self, ExperimentError> {
        let mut session = Self {
            optimizer,
            journal: journal.map(Path::to_owned),
            layout,
            last: None,
            pending: Vec::new(),
        };
        session.sync()?;
        Ok(session)
    }

    /// The optimizer holding every trial recorded so far.
    pub fn optimizer(&self) -> &Optimizer {
        &self.optimizer
    }

    pub fn journal(&self) -> Option<&Path> {
        self.journal.as_deref()
    }

    /// The policy parameters' names, in the order of a policy's values.
    pub fn parameters(&self) -> &[String] {
        &self.layout.parameters
    }

    /// The latest suggestion, if any.
    pub fn last_suggestion(&self) -> Option<&Suggestion> {
        self.last.as_ref().map(|(_, s)| s)
    }

    /// The policies handed out by [`Session::suggest_batch`] and not yet
    /// recorded.
    pub fn pending(&self) -> &[Suggestion] {
        &self.pending
    }

    /// The policy for the next trial (after catching up with the journal),
    /// believing the pending trials, if any (see
    /// [`Optimizer::suggest_batch`]); with none it is
    /// [`Optimizer::suggest`].
    pub fn suggest(&mut self) -> Result<Suggestion, ExperimentError> {
        self.sync()?;
        // With nothing pending, a batch of one is `Optimizer::suggest`.
        let mut batch = self.optimizer.suggest_batch(&self.pending_policies(), 1)?;
        self.keep_fit(&batch)?;
        let suggestion = batch.suggestions.pop().ok_or(ExperimentError::Count(0))?;
        self.last = Some((
            self.optimizer.trials() + self.pending.len(),
            suggestion.clone(),
        ));
        Ok(suggestion)
    }

    /// The policies for the next `count` trials, to run at once (Python's
    /// `ask(n)`): believing the trials already pending, and pending
    /// themselves until [`Session::observe`] records each, in any order,
    /// with the phase it was handed out with. The batch's last member is
    /// then the latest suggestion.
    pub fn suggest_batch(&mut self, count: usize) -> Result<Vec<Suggestion>, ExperimentError> {
        if count == 0 {
            return Err(ExperimentError::Count(count));
        }
        self.sync()?;
        let batch = self
            .optimizer
            .suggest_batch(&self.pending_policies(), count)?;
        self.keep_fit(&batch)?;
        self.pending.extend(batch.suggestions.iter().cloned());
        self.last = batch
            .suggestions
            .last()
            .map(|s| (self.optimizer.trials() + self.pending.len() - 1, s.clone()));
        Ok(batch.suggestions)
    }

    /// Keeps the fit that chose `batch` for the warm starts (in the
    /// journal's folder, see [`super::fits`]).
    fn keep_fit(&mut self, batch: &crate::optimizer::Batch) -> Result<(), ExperimentError> {
        let Some(model) = &batch.model else {
            return Ok(());
        };
        let folder = self.journal.as_deref().map(super::fits::folder_of);
        let trials = self.optimizer.y().len();
        super::fits::keep(folder.as_deref(), &mut self.optimizer, model, trials)
    }

    fn pending_policies(&self) -> Vec<Vec<f64>> {
        self.pending.iter().map(|s| s.theta.clone()).collect()
    }

    /// Records one trial of `theta`: validated (box, constraints, finite
    /// cost) like `vbo observe`, then appended to the journal and fsync'd
    /// under the folder's lock, as `vbo observe` does. Returns the row
    /// recorded.
    pub fn observe(&mut self, theta: &[f64], outcome: &Outcome) -> Result<Row, ExperimentError> {
        let _lock = match &self.journal {
            Some(path) => Some(lock_by_hand(path, &self.layout)?),
            None => None,
        };
        self.sync()?;
        let closed = self.pending.iter().position(|s| s.theta == theta);
        let slot = self.optimizer.trials() + self.pending.len();
        let phase = match (closed, &self.last) {
            (Some(i), _) => self.pending[i].phase,
            (None, Some((at, s))) if *at == slot && s.theta == theta => s.phase,
            _ => "manual",
        };
        let (cost, failure) = outcome.record(&mut self.optimizer, theta)?;
        let row = Row {
            iteration: self.optimizer.trials(),
            phase: phase.to_owned(),
            theta: theta.to_vec(),
            cost,
            failure,
            extras: Vec::new(),
        };
        if let Some(path) = &self.journal {
            append_by_hand(path, self.layout.clone(), &row)?;
        }
        if let Some(i) = closed {
            self.pending.remove(i);
        }
        Ok(row)
    }

    /// The surrogate fitted to every trial so far (the model `vbo run`
    /// saves at its end).
    pub fn fit(&self) -> Result<Model, ExperimentError> {
        Ok(self.optimizer.fit()?)
    }

    /// For each κ, the policy maximizing eq. 19 on `model`, as `vbo run`
    /// selects at its end.
    pub fn select(
        &self,
        model: &Model,
        kappas: &[f64],
    ) -> Result<Vec<RiskSelection>, ExperimentError> {
        Ok(self.optimizer.select(model, kappas)?)
    }

    /// Writes `selections` as `selections.csv` (the file `vbo run` writes),
    /// atomically.
    pub fn write_selections(
        &self,
        path: &Path,
        selections: &[RiskSelection],
    ) -> Result<(), ExperimentError> {
        let mut text = Vec::new();
        write_selections(&mut text, &self.layout.parameters, selections).map_err(io(path))?;
        write_atomically(path, &text)
    }

    /// Replays the journal when it holds another number of trials than the
    /// optimizer (another process added some, or a record was lost).
    fn sync(&mut self) -> Result<(), ExperimentError> {
        let Some(path) = &self.journal else {
            return Ok(());
        };
        let rows = if path.exists() {
            journal::read_by_hand(path, &self.layout)?.rows
        } else {
            Vec::new()
        };
        if rows.len() != self.optimizer.trials() {
            let mut optimizer =
                Optimizer::new(self.optimizer.settings().clone(), self.optimizer.seed());
            replay(&mut optimizer, &rows, path, fall_column(&self.layout))?;
            super::fits::load(&super::fits::folder_of(path), &mut optimizer)?;
            self.optimizer = optimizer;
        }
        Ok(())
    }
}

/// A preset by its scenario spelling (`none`, `vbo-plus`).
pub fn preset(name: &str) -> Result<Preset, SessionError> {
    [Preset::None, Preset::VboPlus]
        .into_iter()
        .find(|p| p.name() == name)
        .ok_or_else(|| SessionError::UnknownPreset(name.to_owned()))
}

/// Phase `index` of a schedule from its kind (`random`, `ei`, `cb`,
/// `randomized_cb`, `eri`, `risk_ei`), its count and its options by name,
/// with a scenario's rules: `ei` takes `xi` (default [`DEFAULT_XI`]) and
/// `epsilon` (default [`DEFAULT_EPSILON`]); `cb` needs `kappa`; `eri` needs
/// `kappa` and takes `xi0` (default 0); `risk_ei` needs `kappa` and takes
/// `xi` and `epsilon` as `ei` does. The ranges are checked by
/// [`OptimizerSettingsBuilder::build`](crate::optimizer::OptimizerSettingsBuilder::build).
pub fn phase(
    index: usize,
    kind: &str,
    count: usize,
    options: &[(String, f64)],
) -> Result<Phase, SessionError> {
    let takes: &[&str] = match kind {
        "random" | "randomized_cb" => &[],
        "ei" => &["xi", "epsilon"],
        "cb" => &["kappa"],
        "eri" => &["kappa", "xi0"],
        "risk_ei" => &["kappa", "xi", "epsilon"],
        _ => {
            return Err(SessionError::UnknownPhase {
                index,
                kind: kind.to_owned(),
            })
        }
    };
    if let Some((option, _)) = options.iter().find(|(o, _)| !takes.contains(&o.as_str())) {
        return Err(SessionError::PhaseOption {
            index,
            option: option.clone(),
            takes: if takes.is_empty() {
                "only count".to_owned()
            } else {
                takes.join(", ")
            },
        });
    }
    let given = |name: &str| options.iter().rev().find(|(o, _)| o == name).map(|o| o.1);
    let required = |name: &'static str| {
        given(name).ok_or(SessionError::PhaseRequired {
            index,
            option: name,
        })
    };
    let selection = match kind {
        "random" => Selection::Random,
        "ei" => Selection::Ei {
            xi: given("xi").unwrap_or(DEFAULT_XI),
            epsilon: given("epsilon").unwrap_or(DEFAULT_EPSILON),
        },
        "cb" => Selection::Cb {
            kappa: required("kappa")?,
        },
        "eri" => Selection::Eri {
            kappa: required("kappa")?,
            xi0: given("xi0").unwrap_or(0.0),
        },
        "risk_ei" => Selection::RiskEi {
            kappa: required("kappa")?,
            xi: given("xi").unwrap_or(DEFAULT_XI),
            epsilon: given("epsilon").unwrap_or(DEFAULT_EPSILON),
        },
        _ => Selection::RandomizedCb,
    };
    Ok(Phase {
        selection,
        count,
        design: Design::Uniform,
    })
}

/// A policy given by parameter name, as values in `names`' order; refuses
/// an unknown or a missing name.
pub fn policy(names: &[String], named: &[(String, f64)]) -> Result<Vec<f64>, SessionError> {
    let known = || names.join(", ");
    if let Some((name, _)) = named.iter().find(|(n, _)| !names.contains(n)) {
        return Err(SessionError::UnknownParameter {
            name: name.clone(),
            known: known(),
        });
    }
    names
        .iter()
        .map(|name| {
            named
                .iter()
                .rev()
                .find(|(n, _)| n == name)
                .map(|(_, v)| *v)
                .ok_or_else(|| SessionError::MissingParameter {
                    name: name.clone(),
                    known: known(),
                })
        })
        .collect()
}

/// A model's predictions at many points, column by column (original cost
/// units).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Predictions {
    /// E\[Ĵ*\].
    pub mean: Vec<f64>,
    /// √V\[Ĵ*\]: model uncertainty and noise together.
    pub std: Vec<f64>,
    /// The noise's standard deviation, √E\[exp(g*)\] = exp((μ* + σ*²/2)/2).
    pub noise_std: Vec<f64>,
    /// The model's uncertainty about the mean, c*.
    pub latent_std: Vec<f64>,
}

/// Predicts at each point (one value per parameter).
pub fn predict(model: &Model, points: &[Vec<f64>]) -> Result<Predictions, SessionError> {
    let expected = model.parameters().len();
    let mut out = Predictions::default();
    for theta in points {
        if theta.len() != expected {
            return Err(SessionError::Columns {
                found: theta.len(),
                expected,
            });
        }
        let p = model.predict(theta);
        out.mean.push(p.mean);
        out.std.push(p.std);
        out.noise_std.push(p.noise_std());
        out.latent_std.push(p.latent_var.sqrt());
    }
    Ok(out)
}

#[cfg(test)]
mod tests;
