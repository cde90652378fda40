//! One whole experiment (`vbo run`): scenario → objective + optimizer → each
//! trial appended to `evaluations.csv` → the final `model.json` and the
//! risk-sensitive `selections.csv`.
//!
//! Nothing is lost on a crash: the journal holds every finished trial, and
//! `resume` continues from it, reproducing the trials an uninterrupted run
//! would have made (see [`crate::optimizer`] for how the random streams make that
//! exact).
//!
//! This module owns the run loop ([`run_batched`]: suggest, evaluate,
//! append, tell) and the replay of a journal on `--resume`; `folder` owns
//! the run folder's record (`vbo-run.json`), `fits` the fit optima that
//! warm-start the next fits (`fits.jsonl`, with `[surrogate] warm_start`),
//! `finish` the final model, the selections and their confirmation trials.

pub mod calibration;
pub mod dataset;
mod finish;
mod fits;
mod folder;
pub mod grid;
pub mod hand;
pub mod journal;
pub mod pending;
pub mod session;
pub mod table;

use journal::{Journal, JournalError, Layout, Row, RunLock};

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

use crate::objective::{checked_trial, Objective, ObjectiveError, ObjectiveSpec, Trial};
use crate::optimizer::{self, BoError, FailurePolicy, Optimizer, RiskSelection};
use crate::scenario::Scenario;
use crate::surrogate::model::ModelError;
use journal::Holder;

use finish::finish;
use folder::{check_seed, refuse_foreign, write_metadata};

pub use finish::write_selections;
pub use hand::{
    hand_trials, record_hand_trial, select_from_journal, suggest_next, suggest_pending, AtValue,
    HandSuggestion, Outcome, Recorded,
};

/// Why an experiment stopped.
#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    #[error(transparent)]
    Journal(#[from] JournalError),
    #[error(transparent)]
    Optimizer(#[from] BoError),
    #[error("trial {iteration}: {source}")]
    Trial {
        iteration: usize,
        #[source]
        source: ObjectiveError,
    },
    #[error("trial {iteration} failed and the scenario's failure policy is \"stop\": {source}. The failure is recorded in the journal; fix its cause and rerun with --resume to go on, or set [failures] policy = \"skip\", \"retry\" or \"penalty\"")]
    Stopped {
        iteration: usize,
        #[source]
        source: ObjectiveError,
    },
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error(transparent)]
    Dataset(#[from] dataset::DatasetError),
    #[error("{path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("{objective} trials record extra columns ({columns}); trials run by hand need an objective of kind \"external\"")]
    NotByHand {
        objective: &'static str,
        columns: String,
    },
    #[error("scenario {scenario} has an external objective: its trials are run by hand, not by `vbo run`; use `vbo suggest --scenario FILE --data trials.csv` for the next policy, `vbo observe` to record its cost, and `vbo select --scenario FILE --data trials.csv` for the risk-sensitive choice")]
    ByHand { scenario: String },
    #[error("{path} exists but {dir} has no evaluations.csv, so vbo did not write it; move it away, choose another --out, or pass --force to overwrite it")]
    Foreign { path: String, dir: String },
    #[error("{path}: this run was started with --seed {recorded}, not {given}; resume it with --seed {recorded}")]
    SeedMismatch {
        path: String,
        recorded: u64,
        given: u64,
    },
    #[error("{path}: this run was started with --workers {recorded}, not {given}; resume it with --workers {recorded}")]
    WorkersMismatch {
        path: String,
        recorded: usize,
        given: usize,
    },
    #[error("{path} is not a vbo run record: {message}")]
    Metadata { path: String, message: String },
    #[error("stopped after trial {done}; --resume continues")]
    Interrupted { done: usize },
    #[error("{path}:{line}: does not fit this scenario: {source}")]
    Misfit {
        path: String,
        line: usize,
        #[source]
        source: BoError,
    },
    #[error("{path}:{line}: {message}")]
    Resume {
        path: String,
        line: usize,
        message: String,
    },
    #[error("a batch needs at least one trial, got --count {0}")]
    Count(usize),
    #[error("{path}:{line}: not a pending-trials file vbo wrote: {message}")]
    PendingFile {
        path: String,
        line: usize,
        message: String,
    },
}

/// Where and how to run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    pub seed: u64,
    pub out: PathBuf,
    pub resume: bool,
    /// Overwrite a `model.json`, `selections.csv`, `selection_trials.csv`
    /// or `calibration.csv` found in a folder without `evaluations.csv`
    /// (files vbo did not write there, so refused otherwise).
    pub force: bool,
    /// Set (by a signal handler) to stop after the current trial.
    pub stop: Option<&'static AtomicBool>,
}

/// What a run reports as it goes (for a progress bar or log lines).
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// Continuing from `done` trials already in the journal.
    Resumed { done: usize },
    /// Something the user should know that does not stop the run.
    Warning(String),
    /// Trial `iteration` of `total` finished.
    Trial {
        iteration: usize,
        total: usize,
        phase: &'static str,
        cost: f64,
        best: f64,
    },
    /// Trial `iteration` failed and the run goes on per the scenario's
    /// failure policy.
    Failed {
        iteration: usize,
        total: usize,
        phase: &'static str,
        reason: String,
    },
    /// Fitting the final model and selecting the κ policies.
    Finishing,
    /// Running the scenario's fresh trials of each selection.
    Confirming,
}

/// What a finished run produced.
#[derive(Debug, Clone)]
pub struct Summary {
    pub trials: usize,
    pub best_cost: f64,
    pub selections: Vec<RiskSelection>,
    pub evaluations: PathBuf,
    pub model: PathBuf,
    pub selections_csv: PathBuf,
    /// The fresh trials of each selection, when the scenario asks for them.
    pub selection_trials: Option<PathBuf>,
    /// Each selection's prediction against its fresh trials (empty
    /// without them), also in `calibration.csv`.
    pub calibration: Vec<calibration::Calibration>,
}

/// Runs (or resumes) the scenario's whole schedule, one trial at a time.
pub fn run(
    scenario: &Scenario,
    options: &RunOptions,
    progress: &mut dyn FnMut(&Event),
) -> Result<Summary, ExperimentError> {
    run_batched(scenario, options, 1, progress)
}

/// Runs (or resumes) the scenario's whole schedule in batches of `workers`
/// trials evaluated at once (`vbo run --workers W`, issue #19).
///
/// The trials are cut into batches at multiples of W (trials 1..W, W+1..2W,
/// …). Each batch is one [`Optimizer::suggest_batch`] of the trials
/// recorded before it (member j believes members 0..j, so the batch
/// spreads, and its random choices come from the streams of its own trial
/// slots), its trials run in parallel on rayon's threads, each with its own
/// trial stream, and its rows are appended in member order once all have
/// finished, each fsync'd. So the files depend only on the seed and W,
/// never on the thread count or on which trial finished first, and W = 1
/// is the one-at-a-time run exactly. A run killed mid-batch keeps the rows
/// appended before the kill (a prefix of the batch); `--resume` recomputes
/// that batch from the trials before it (it must be given the same W,
/// recorded in `vbo-run.json`), checks the recorded prefix against it, and
/// runs the rest. Under the failure policy `stop`, a batch's rows are all
/// appended before the run stops at its first failed trial; a `retry` is
/// due when the batch's last row failed (the optimizer reads the journal
/// in order, as for W = 1).
pub fn run_batched(
    scenario: &Scenario,
    options: &RunOptions,
    workers: usize,
    progress: &mut dyn FnMut(&Event),
) -> Result<Summary, ExperimentError> {
    if workers == 0 {
        return Err(ExperimentError::Count(workers));
    }
    // Refused before the folder exists: an external objective's trials
    // would each fail and leave a journal of junk rows.
    if matches!(scenario.objective_spec(), ObjectiveSpec::External {}) {
        return Err(ExperimentError::ByHand {
            scenario: scenario.name().to_owned(),
        });
    }
    let objective = scenario.objective();
    std::fs::create_dir_all(&options.out).map_err(io(&options.out))?;
    let _lock = RunLock::acquire(&options.out, Holder::Run)?;
    let evaluations = options.out.join("evaluations.csv");
    let layout = journal_layout(scenario);
    let falls = fall_column(&layout);
    let mut optimizer = Optimizer::new(scenario.settings().clone(), options.seed);
    let metadata = options.out.join("vbo-run.json");
    let mut journal = if options.resume && evaluations.exists() {
        check_seed(&metadata, options.seed, workers)?;
        let (journal, contents) = Journal::resume(&evaluations, layout)?;
        if let Some(torn) = &contents.torn {
            progress(&Event::Warning(format!(
                "{}: dropped an incomplete last line (a crash mid-write): {torn:?}",
                evaluations.display()
            )));
        }
        replay(&mut optimizer, &contents.rows, &evaluations, falls)?;
        fits::load(&options.out, &mut optimizer)?;
        if contents.rows.len() > scenario.trials() {
            return Err(ExperimentError::Resume {
                path: evaluations.display().to_string(),
                line: scenario.trials() + 2,
                message: format!(
                    "{} trials recorded but the scenario plans only {}",
                    contents.rows.len(),
                    scenario.trials()
                ),
            });
        }
        progress(&Event::Resumed {
            done: contents.rows.len(),
        });
        journal
    } else {
        if !options.force && !evaluations.exists() {
            refuse_foreign(&options.out)?;
        }
        let journal = Journal::create(&evaluations, layout)?;
        write_metadata(&metadata, options.seed, workers)?;
        fits::reset(&options.out, &optimizer)?;
        journal
    };
    let stop = || options.stop.is_some_and(|flag| flag.load(Ordering::SeqCst));

    let total = scenario.trials();
    let mut best = optimizer.y().iter().copied().fold(f64::INFINITY, f64::min);
    let extras = objective.extra_columns().len();
    while optimizer.trials() < total {
        let done = optimizer.trials();
        if stop() {
            return Err(ExperimentError::Interrupted { done });
        }
        let start = done - done % workers;
        let (batch, fitted) = batch_from(
            scenario,
            options.seed,
            &options.out,
            &optimizer,
            start,
            workers,
        )?;
        if let Some((model, trials)) = &fitted {
            fits::keep(Some(&options.out), &mut optimizer, model, *trials)?;
        }
        let todo: Vec<(usize, &optimizer::Suggestion)> = batch
            .iter()
            .enumerate()
            .skip(done - start)
            .map(|(j, s)| (start + j, s))
            .collect();
        let results: Vec<Result<Trial, ObjectiveError>> = if todo.len() == 1 {
            todo.iter()
                .map(|(index, s)| attempt(objective, options.seed, *index, &s.theta))
                .collect()
        } else {
            use rayon::prelude::*;
            todo.par_iter()
                .map(|(index, s)| attempt(objective, options.seed, *index, &s.theta))
                .collect()
        };
        let mut stopped = None;
        for ((index, suggestion), result) in todo.into_iter().zip(results) {
            let iteration = index + 1;
            let theta = &suggestion.theta;
            match result {
                Ok(trial) => {
                    let fall = fell(falls, &trial.extras);
                    journal.append(&Row::succeeded(
                        iteration,
                        suggestion.phase,
                        theta,
                        trial.cost,
                        trial.extras,
                    ))?;
                    if fall {
                        optimizer.observe_fall(theta, trial.cost)?;
                    } else {
                        optimizer.observe(theta, trial.cost)?;
                    }
                    best = best.min(trial.cost);
                    progress(&Event::Trial {
                        iteration,
                        total,
                        phase: suggestion.phase,
                        cost: trial.cost,
                        best,
                    });
                }
                Err(source) => {
                    let cost = optimizer.fail(theta)?;
                    let reason = source.to_string();
                    journal.append(&Row {
                        iteration,
                        phase: suggestion.phase.to_owned(),
                        theta: theta.clone(),
                        cost,
                        failure: Some(reason.clone()),
                        extras: vec![String::new(); extras],
                    })?;
                    if scenario.settings().failures() == FailurePolicy::Stop {
                        stopped.get_or_insert(ExperimentError::Stopped { iteration, source });
                        continue;
                    }
                    if let Some(cost) = cost {
                        best = best.min(cost);
                    }
                    progress(&Event::Failed {
                        iteration,
                        total,
                        phase: suggestion.phase,
                        reason,
                    });
                }
            }
        }
        if let Some(stopped) = stopped {
            return Err(stopped);
        }
    }

    if stop() {
        return Err(ExperimentError::Interrupted { done: total });
    }
    finish(scenario, options, &optimizer, best, evaluations, progress)
}

/// A batch's suggestions, and the model that chose them with the trials
/// with a cost it was fitted to (`None` when no member needed a model).
type FittedBatch = (
    Vec<optimizer::Suggestion>,
    Option<(crate::surrogate::model::Model, usize)>,
);

/// The batch of up to `workers` trials starting at trial `start` (a
/// multiple of `workers`), suggested from the trials before it. Mid-batch
/// (a resumed run whose journal ends inside a batch) the optimizer holds
/// more than `start` trials: the batch is recomputed from a replay of the
/// first `start` rows, and the rows recorded since are checked against its
/// first members. Also returns the model that chose the batch, with the
/// trials with a cost it was fitted to (for the warm starts).
fn batch_from(
    scenario: &Scenario,
    seed: u64,
    out: &Path,
    optimizer: &Optimizer,
    start: usize,
    workers: usize,
) -> Result<FittedBatch, ExperimentError> {
    let count = workers.min(scenario.trials() - start);
    let fitted = |batch: optimizer::Batch, by: &Optimizer| {
        let trials = by.y().len();
        (batch.suggestions, batch.model.map(|m| (m, trials)))
    };
    if optimizer.trials() == start {
        return Ok(fitted(optimizer.suggest_batch(&[], count)?, optimizer));
    }
    let evaluations = &out.join("evaluations.csv");
    let layout = journal_layout(scenario);
    let rows = journal::read(evaluations, &layout)?.rows;
    let mut before = Optimizer::new(scenario.settings().clone(), seed);
    replay(
        &mut before,
        &rows[..start],
        evaluations,
        fall_column(&layout),
    )?;
    fits::load(out, &mut before)?;
    let (batch, model) = fitted(before.suggest_batch(&[], count)?, &before);
    for (j, row) in rows[start..].iter().enumerate() {
        if batch.get(j).is_none_or(|s| s.theta != row.theta) {
            return Err(ExperimentError::Resume {
                path: evaluations.display().to_string(),
                line: start + j + 2,
                message: format!(
                    "trial {} is not member {} of its batch of {workers}: the journal was written by another --workers or scenario",
                    start + j + 1,
                    j + 1
                ),
            });
        }
    }
    Ok((batch, model))
}

/// One trial of `theta` with the trial's own stream; a non-finite cost is an
/// error (never recorded).
pub fn run_trial(
    objective: &dyn Objective,
    seed: u64,
    index: usize,
    theta: &[f64],
) -> Result<Trial, ExperimentError> {
    attempt(objective, seed, index, theta).map_err(|source| ExperimentError::Trial {
        iteration: index + 1,
        source,
    })
}

fn attempt(
    objective: &dyn Objective,
    seed: u64,
    index: usize,
    theta: &[f64],
) -> Result<Trial, ObjectiveError> {
    checked_trial(
        objective,
        theta,
        &mut optimizer::stream(seed, index, optimizer::Stream::Trial),
    )
}

/// Feeds a journal's rows back into the optimizer, checking that they belong
/// to this scenario (consecutive iterations, policies inside the box); a
/// failed trial is replayed as recorded (its penalty cost, if it has one).
fn replay(
    optimizer: &mut Optimizer,
    rows: &[Row],
    path: &Path,
    fall_column: Option<usize>,
) -> Result<(), ExperimentError> {
    for (i, row) in rows.iter().enumerate() {
        let line = i + 2;
        let bad = |message: String| ExperimentError::Resume {
            path: path.display().to_string(),
            line,
            message,
        };
        if row.iteration != i + 1 {
            return Err(bad(format!(
                "iteration {} where {} was expected",
                row.iteration,
                i + 1
            )));
        }
        let recorded = match (&row.failure, row.cost) {
            (None, Some(cost)) if fell(fall_column, &row.extras) => {
                optimizer.observe_fall(&row.theta, cost)
            }
            (None, Some(cost)) => optimizer.observe(&row.theta, cost),
            (Some(_), cost) => optimizer.record_failure(&row.theta, cost),
            (None, None) => return Err(bad("no cost and no failure".to_owned())),
        };
        recorded.map_err(|source| ExperimentError::Misfit {
            path: path.display().to_string(),
            line,
            source,
        })?;
    }
    Ok(())
}

/// The extra column that flags a trial that failed and still has a cost
/// (the uBot's `failed`: a fall), if the journal has one.
pub(crate) fn fall_column(layout: &Layout) -> Option<usize> {
    layout.extras.iter().position(|c| c == FALL_COLUMN)
}

/// The name of that column.
pub const FALL_COLUMN: &str = "failed";

/// Whether the extras flag a fall in `column`.
fn fell(column: Option<usize>, extras: &[String]) -> bool {
    column
        .and_then(|c| extras.get(c))
        .is_some_and(|v| v == "true")
}

/// The journal columns of a scenario: its parameters and its objective's
/// extra columns.
pub fn journal_layout(scenario: &Scenario) -> Layout {
    Layout {
        parameters: scenario.space().names(),
        extras: scenario.objective().extra_columns(),
    }
}

/// Writes `path` whole or not at all ([`crate::durable::replace`]).
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), ExperimentError> {
    crate::durable::replace(path, bytes).map_err(|f| ExperimentError::Io {
        path: f.path.display().to_string(),
        source: f.source,
    })
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> ExperimentError + '_ {
    move |source| ExperimentError::Io {
        path: path.display().to_string(),
        source,
    }
}
