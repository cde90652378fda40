//! Trials run by hand (`vbo suggest`, `vbo observe`, `vbo select
//! --scenario`): the journal is the only state. Each call replays the
//! journal into a fresh [`Optimizer`], so the suggestion for a slot, the
//! phase recorded in it and the final selections depend only on the
//! scenario, the journal and the seed — exactly as in `vbo run`, whose
//! journal these functions read as well.
//!
//! `observe` recomputes the slot's suggestion rather than reading a sidecar
//! file written by `suggest`: a sidecar can go stale (a second `suggest`
//! with another seed, a journal edited or copied by hand, a trial recorded
//! from another machine), and a stale sidecar would silently record the
//! wrong phase. The price is one fit per observe for a model phase (seconds
//! for the few dozen trials of a hand-run search, small next to running the
//! trial), and none for a random phase or a retry.
//!
//! Several trials at once (`vbo suggest --count q`, issue #19) are the one
//! exception: their policies are recorded as pending in a file beside the
//! journal ([`super::pending`]), because once one of them is observed the
//! others can no longer be recomputed from the journal. While trials are
//! pending, every suggestion believes them (see
//! [`Optimizer::suggest_batch`]), and `observe` of a pending policy records
//! it with its phase and closes it.

use std::path::{Path, PathBuf};
use std::str::FromStr;

use super::journal::{self, Holder, Journal, Layout, Row, RunLock};
use super::pending::{self, Pending};
use super::{dataset, fall_column, journal_layout, replay, ExperimentError};
use crate::acquisition::SelectionRule;
use crate::optimizer::{Optimizer, RiskSelection, Suggestion};
use crate::scenario::Scenario;
use crate::surrogate::model::{Model, ModelError, OriginalPrediction};

/// The phase recorded for a trial whose policy is not the slot's
/// suggestion.
pub const MANUAL: &str = "manual";

/// The finest display rounding, as a fraction of a parameter's range, that
/// still counts as "the suggested value": a value typed with `k` decimals
/// matches the suggestion when rounding the suggestion to `k` decimals
/// gives it and `½·10^-k` is at most this fraction of `high − low`, so a
/// value is never taken for the suggestion when it could be a visibly
/// different policy.
pub const ROUNDING_FRACTION: f64 = 1e-3;

/// The optimizer holding the trials recorded so far in a hand-kept journal
/// (`vbo suggest`; the file may not exist yet), and the torn last line it
/// ignored, if any. Hand trials may go past the scenario's plan.
pub fn hand_trials(
    scenario: &Scenario,
    data: &Path,
    seed: u64,
) -> Result<(Optimizer, Option<String>), ExperimentError> {
    let state = hand_state(scenario, data, seed)?;
    Ok((state.optimizer, state.torn))
}

/// A hand-kept journal replayed, with its open pending trials.
struct HandState {
    optimizer: Optimizer,
    /// The journal's folder (where `fits.jsonl` is kept).
    folder: PathBuf,
    pending: Vec<Pending>,
    rows: usize,
    torn: Option<String>,
}

impl HandState {
    fn pending_policies(&self) -> Vec<Vec<f64>> {
        self.pending.iter().map(|p| p.theta.clone()).collect()
    }
}

fn hand_state(scenario: &Scenario, data: &Path, seed: u64) -> Result<HandState, ExperimentError> {
    let mut optimizer = Optimizer::new(scenario.settings().clone(), seed);
    let (rows, torn) = if data.exists() {
        let layout = journal_layout(scenario);
        let contents = journal::read_by_hand(data, &layout)?;
        replay(&mut optimizer, &contents.rows, data, fall_column(&layout))?;
        (contents.rows, contents.torn)
    } else {
        (Vec::new(), None)
    };
    let folder = super::fits::folder_of(data);
    super::fits::load(&folder, &mut optimizer)?;
    let pending = pending::open(data, &scenario.space().names(), &rows)?;
    Ok(HandState {
        optimizer,
        folder,
        pending,
        rows: rows.len(),
        torn,
    })
}

/// The next trial of a hand-kept journal: its slot and how it was chosen.
#[derive(Debug, Clone, PartialEq)]
pub struct HandSuggestion {
    /// The slot's iteration (1-based: the journal's rows plus the pending
    /// trials before it, plus one).
    pub iteration: usize,
    pub suggestion: Suggestion,
    /// The predictive cost distribution at the suggestion, from the model
    /// the acquisition was maximized on; `None` when no model chose it (a
    /// random phase, the ε coin, a retry), rather than a second fit whose
    /// random stream would differ from the suggestion's.
    pub prediction: Option<OriginalPrediction>,
}

/// What `vbo suggest` prints: the next policy for a hand-kept journal with
/// `seed` (believing its pending trials, if any; nothing is recorded), and
/// the torn last line ignored, if any.
pub fn suggest_next(
    scenario: &Scenario,
    data: &Path,
    seed: u64,
) -> Result<(HandSuggestion, Option<String>), ExperimentError> {
    let mut state = hand_state(scenario, data, seed)?;
    let mut next = batch_of(&mut state, 1)?;
    let one = next.pop().ok_or(ExperimentError::Count(0))?;
    Ok((one, state.torn))
}

/// What `vbo suggest --count q` prints: the next `count` policies for a
/// hand-kept journal, believing the trials already pending, and recorded
/// as pending themselves (under the journal's folder lock, durably) until
/// `vbo observe` closes each. Also returns the torn last line ignored.
pub fn suggest_pending(
    scenario: &Scenario,
    data: &Path,
    seed: u64,
    count: usize,
) -> Result<(Vec<HandSuggestion>, Option<String>), ExperimentError> {
    if count == 0 {
        return Err(ExperimentError::Count(count));
    }
    let layout = journal_layout(scenario);
    if !layout.extras.is_empty() {
        return Err(ExperimentError::NotByHand {
            objective: scenario.objective().name(),
            columns: layout.extras.join(", "),
        });
    }
    let _lock = lock_with(data, &layout, Holder::Suggest)?;
    let mut state = hand_state(scenario, data, seed)?;
    let next = batch_of(&mut state, count)?;
    state.pending.extend(next.iter().map(|n| Pending {
        slot: n.iteration,
        after: state.rows,
        phase: n.suggestion.phase.to_owned(),
        theta: n.suggestion.theta.clone(),
    }));
    pending::write(data, &layout.parameters, &state.pending)?;
    Ok((next, state.torn))
}

/// The next `count` suggestions beside the pending trials of `state`
/// (whose fit is kept for the warm starts, see [`super::fits`]).
fn batch_of(state: &mut HandState, count: usize) -> Result<Vec<HandSuggestion>, ExperimentError> {
    let batch = state
        .optimizer
        .suggest_batch(&state.pending_policies(), count)?;
    if let Some(model) = &batch.model {
        let trials = state.optimizer.y().len();
        super::fits::keep(Some(&state.folder), &mut state.optimizer, model, trials)?;
    }
    let first = state.optimizer.trials() + state.pending.len() + 1;
    Ok(batch
        .suggestions
        .into_iter()
        .enumerate()
        .map(|(j, suggestion)| HandSuggestion {
            iteration: first + j,
            prediction: batch.model.as_ref().map(|m| m.predict(&suggestion.theta)),
            suggestion,
        })
        .collect())
}

/// One value of `vbo observe --at`: the number and how many decimals it was
/// written with (`None`: compare exactly, as for a value given in code or
/// in exponent form).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AtValue {
    pub value: f64,
    pub decimals: Option<u32>,
}

impl From<f64> for AtValue {
    fn from(value: f64) -> Self {
        Self {
            value,
            decimals: None,
        }
    }
}

impl FromStr for AtValue {
    type Err = std::num::ParseFloatError;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let text = text.trim();
        let value = text.parse::<f64>()?;
        let decimals = if text.contains(['e', 'E']) {
            None
        } else {
            Some(text.split_once('.').map_or(0, |(_, d)| d.len() as u32))
        };
        Ok(Self { value, decimals })
    }
}

impl AtValue {
    /// Whether this is `exact`, or `exact` as displayed with this value's
    /// decimals for a parameter whose range is `width` (see
    /// [`ROUNDING_FRACTION`]).
    pub fn matches(&self, exact: f64, width: f64) -> bool {
        if self.value == exact {
            return true;
        }
        match self.decimals {
            None => false,
            Some(k) => {
                let half_step = 0.5 * 10f64.powi(-(k.min(300) as i32));
                half_step <= ROUNDING_FRACTION * width
                    && format!("{exact:.*}", k as usize).parse::<f64>() == Ok(self.value)
            }
        }
    }
}

/// What `vbo observe` recorded.
#[derive(Debug, Clone, PartialEq)]
pub struct Recorded {
    /// The row's iteration.
    pub iteration: usize,
    /// The phase written: the slot's (`random`, `ei`, `retry`, …) when the
    /// policy is its suggestion, else [`MANUAL`].
    pub phase: String,
    /// The policy written: the exact suggestion when `--at` was it (as
    /// displayed), else `--at` as given.
    pub theta: Vec<f64>,
    /// The slot's suggestion.
    pub suggested: Suggestion,
}

impl Recorded {
    /// Whether the trial's policy was not the slot's suggestion.
    pub fn manual(&self) -> bool {
        self.phase == MANUAL
    }
}

/// Records one trial run by hand (`vbo observe`): validated (box,
/// constraints, finite cost) against the scenario and the trials before it,
/// then appended and fsync'd; a failed trial is recorded per the scenario's
/// failure policy. The phase is the one `suggest` with the same `seed`
/// reports for the slot when `at` is that suggestion ([`AtValue::matches`];
/// the exact suggested values are then recorded), else [`MANUAL`].
///
/// The journal's folder lock is held from the read to the append, so
/// concurrent observes are serialized (each waits up to
/// [`journal::OBSERVE_WAIT`]) and a journal a run is writing is
/// refused. A last row without its newline is completed, or refused when it
/// is not a row.
pub fn record_hand_trial(
    scenario: &Scenario,
    data: &Path,
    seed: u64,
    at: &[AtValue],
    outcome: &Outcome,
) -> Result<Recorded, ExperimentError> {
    let objective = scenario.objective();
    let layout = journal_layout(scenario);
    if !layout.extras.is_empty() {
        return Err(ExperimentError::NotByHand {
            objective: objective.name(),
            columns: layout.extras.join(", "),
        });
    }
    let _lock = lock_by_hand(data, &layout)?;
    let mut state = hand_state(scenario, data, seed)?;
    let given: Vec<f64> = at.iter().map(|a| a.value).collect();
    // A policy of the wrong length or outside the box is refused by
    // `observe`/`fail` below, before a fit is spent on the suggestion.
    scenario.space().check_policy(&given).map_err(|source| {
        crate::optimizer::BoError::OutsideSpace {
            iteration: state.optimizer.trials() + 1,
            source,
        }
    })?;
    let widths: Vec<f64> = scenario
        .space()
        .bounds()
        .into_iter()
        .map(|(lo, hi)| hi - lo)
        .collect();
    let is = |theta: &[f64]| {
        at.len() == theta.len()
            && at
                .iter()
                .zip(theta)
                .zip(&widths)
                .all(|((a, s), w)| a.matches(*s, *w))
    };
    // A pending trial first (the first that matches, in the order handed
    // out); else the slot's suggestion, believing the pending ones.
    let closed = state.pending.iter().position(|p| is(&p.theta));
    let suggested = match closed {
        Some(i) => Suggestion {
            theta: state.pending[i].theta.clone(),
            phase: phase_name(&state.pending[i].phase),
            kappa: None,
            random: false,
        },
        None => {
            batch_of(&mut state, 1)?
                .pop()
                .ok_or(ExperimentError::Count(0))?
                .suggestion
        }
    };
    let (theta, phase) = if is(&suggested.theta) {
        (suggested.theta.clone(), suggested.phase.to_owned())
    } else {
        (given, MANUAL.to_owned())
    };
    let mut optimizer = state.optimizer;
    let (cost, failure) = outcome.record(&mut optimizer, &theta)?;
    append_by_hand(
        data,
        layout.clone(),
        &Row {
            iteration: optimizer.trials(),
            phase: phase.clone(),
            theta: theta.clone(),
            cost,
            failure,
            extras: Vec::new(),
        },
    )?;
    if let Some(i) = closed {
        state.pending.remove(i);
        pending::write(data, &layout.parameters, &state.pending)?;
    }
    Ok(Recorded {
        iteration: optimizer.trials(),
        phase,
        theta,
        suggested,
    })
}

/// The `&'static` phase name of a pending file's (checked against
/// [`journal::PHASES`] when read).
fn phase_name(phase: &str) -> &'static str {
    journal::PHASES
        .iter()
        .find(|p| **p == phase)
        .copied()
        .unwrap_or(MANUAL)
}

/// What a trial run by hand gave (`vbo observe --cost C` or `--failed WHY`).
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    Cost(f64),
    /// The trial produced no cost, for the reason given; recorded per the
    /// scenario's failure policy.
    Failed(String),
}

impl Outcome {
    /// Tells `optimizer` of the trial; returns the journal's `cost` and
    /// `failure` fields for it (a failed trial's cost is the penalty, if
    /// the failure policy gives one).
    pub(crate) fn record(
        &self,
        optimizer: &mut Optimizer,
        theta: &[f64],
    ) -> Result<(Option<f64>, Option<String>), ExperimentError> {
        Ok(match self {
            Outcome::Cost(cost) => {
                optimizer.observe(theta, *cost)?;
                (Some(*cost), None)
            }
            Outcome::Failed(reason) => (optimizer.fail(theta)?, Some(reason.clone())),
        })
    }
}

/// What every writer of a hand-kept journal does first: take the folder's
/// lock (waiting up to [`journal::OBSERVE_WAIT`] behind other observes,
/// refused while a run holds it) and complete a last row left without its
/// newline.
pub(crate) fn lock_by_hand(data: &Path, layout: &Layout) -> Result<RunLock, ExperimentError> {
    lock_with(data, layout, Holder::Observe)
}

fn lock_with(data: &Path, layout: &Layout, holder: Holder) -> Result<RunLock, ExperimentError> {
    let lock = RunLock::wait(&journal::lock_folder(data), holder, journal::OBSERVE_WAIT)?;
    if data.exists() {
        journal::complete_last_line(data, layout)?;
    }
    Ok(lock)
}

/// Appends one row to a hand-kept journal (created with its header if it
/// does not exist yet), fsync'd; the caller holds [`lock_by_hand`].
pub(crate) fn append_by_hand(
    data: &Path,
    layout: Layout,
    row: &Row,
) -> Result<(), ExperimentError> {
    let mut journal = if data.exists() {
        Journal::resume(data, layout)?.0
    } else {
        Journal::create(data, layout)?
    };
    journal.append(row)?;
    Ok(())
}

/// `vbo select --scenario S --data CSV`: the scenario's surrogate fitted to
/// every trial of the journal (with the scenario's box and constraints, no
/// plan limit), then for each κ the CB policy of eq. 19 — through the same
/// two calls and random streams as the end of `vbo run` (`fit` with trial
/// N's suggestion stream, `select` with its trial stream), so on the journal
/// of a finished run with that run's seed it gives that run's
/// `model.json` and `selections.csv`. Also returns the torn last line
/// ignored, if any. With `failed_column`, the model gets a failure part
/// from that column's flags ([`Optimizer::fit_with_failures`]) and selects
/// on its failure mixture.
pub fn select_from_journal(
    scenario: &Scenario,
    data: &Path,
    seed: u64,
    rule: SelectionRule,
    kappas: &[f64],
    failed_column: Option<&str>,
) -> Result<(Model, Vec<RiskSelection>, Option<String>), ExperimentError> {
    if !data.exists() {
        return Err(ExperimentError::Io {
            path: data.display().to_string(),
            source: std::io::Error::from(std::io::ErrorKind::NotFound),
        });
    }
    let (optimizer, torn) = hand_trials(scenario, data, seed)?;
    let model = match failed_column {
        None => optimizer.fit()?,
        Some(column) => {
            let trials = dataset::read_flagged_trials(data, &scenario.space().names(), column)?;
            if trials.x != optimizer.x() {
                return Err(ExperimentError::Model(ModelError::Inconsistent(format!(
                    "{}: the rows read with the flags of column {column:?} are not the journal's trials",
                    data.display()
                ))));
            }
            optimizer.fit_with_failures(trials.failed.as_deref().unwrap_or_default())?
        }
    };
    let selections = optimizer.select_by(&model, rule, kappas)?;
    Ok((model, selections, torn))
}
