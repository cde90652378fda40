//! The comparison study (`vbo study`, `vbo batch`): VBO vs standard BO vs
//! random search over many seeds, scored against the objectives' truth.
//!
//! Every (scenario, method, seed) is one run of
//! [`crate::experiment::run_batched`] (at the settings' `workers`, 1 by default)
//! in its own folder `DIR/runs/<scenario>/<method>/seed<k>/` (its journal,
//! model and selections), plus the run's scored rows. A run's `run.csv` is
//! written last, so its presence marks the run finished: a rerun skips it,
//! and resumes an unfinished one from its journal. Runs execute in parallel
//! on rayon's threads (each trial builds its own ODE world, see
//! [`crate::sim`]); every run is seeded, so the result does not depend on the
//! thread count, the order or on interruptions.
//!
//! The methods, on the same scenario and the same trial budget N:
//! - `vbo`: the scenario's phases with the VHGP;
//! - `vbo-plus`: VBO with what goes beyond the paper (issue #17), see
//!   [`Method::VboPlus`];
//! - `vbo-mixture`: VBO with falls modelled as falls (issue #17), see
//!   [`Method::VboMixture`];
//! - `vbo-plus-mixture`: both, see [`Method::VboPlusMixture`];
//! - `bo`: the same phases with the homoscedastic GP (standard BO, GP-EI);
//! - `random`: N uniformly random policies, then a VHGP fitted to them at
//!   the end and the same CB selection (eq. 19) as VBO. So `random` differs
//!   from `vbo` only in how the trials were chosen, and isolates what the
//!   acquisition buys.
//!
//! At the end each method selects one policy per κ ∈ [`KAPPAS`] by CB on its
//! final model, and by every further [`SelectionRule`] of the settings on
//! the same model and random stream (the rules compete on identical runs,
//! so their per-seed differences are paired). Metrics (see [`report`]): the true risk mean + κ·std of that
//! policy, its regret against the true best for that κ ([`truth`]), the
//! model's errors in mean and std there, and the simple regret after every
//! trial.
//!
//! Sharding: `vbo batch --shard k/n` runs every n-th run starting at the
//! k-th (in the canonical order) and writes its tables to
//! `DIR/shard-k-of-n/`; `vbo study --merge --out DIR` checks that all n
//! shards are there, concatenates and sorts their rows, and writes the same
//! `DIR/summary.csv` an unsharded study writes.

mod method;
mod plan;
pub mod report;
pub mod truth;

pub use method::Method;
pub use plan::{parse_seeds, plan, Job, Shard, MAX_SEEDS};

use std::path::{Path, PathBuf};
use std::time::Instant;

use rayon::prelude::*;

use crate::acquisition::SelectionRule;
use crate::experiment::journal;
use crate::experiment::{self, ExperimentError, RunOptions};
use crate::optimizer::{self, RiskSelection};
use crate::scenario::Scenario;
use crate::surrogate::model::Model;
use report::{ConvergenceRecord, RunRecord, SelectionRecord, Tables};
use truth::{Oracle, TruthError, TruthSettings};

/// The risk attitudes every run is scored at: neutral, two risk-averse, two
/// risk-seeking (issue #20 scores the selection rules at ±1.5 and ±2).
pub const KAPPAS: [f64; 5] = [0.0, 1.5, 2.0, -1.5, -2.0];

/// Why a study could not run or merge.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    #[error(
        "unknown method {0:?} (known: vbo, vbo-plus, vbo-mixture, vbo-plus-mixture, bo, random)"
    )]
    UnknownMethod(String),
    #[error("--seeds {text:?}: {reason}")]
    Seeds { text: String, reason: String },
    #[error("--shard {text:?}: {reason}")]
    Shard { text: String, reason: String },
    #[error("nothing to run: {0}")]
    Empty(String),
    #[error("two scenarios are named {0:?}; a study keys its runs by scenario name")]
    DuplicateScenario(String),
    #[error("the truth of {scenario}: {source}")]
    Truth {
        scenario: String,
        #[source]
        source: Box<TruthError>,
    },
    #[error("run {run}: {source}")]
    Run {
        run: String,
        #[source]
        source: Box<ExperimentError>,
    },
    #[error("run {run}: {reason}")]
    Score { run: String, reason: String },
    #[error("{path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("{path}: {message}")]
    Csv { path: String, message: String },
    #[error("merging {dir}: {message}")]
    Merge { dir: String, message: String },
}

/// What to run.
#[derive(Debug, Clone)]
pub struct Settings {
    pub seeds: Vec<u64>,
    pub methods: Vec<Method>,
    pub truth: TruthSettings,
    /// The selection rules every run is scored with (eq. 19 always; `vbo
    /// study --ignorance λ` adds the risk bound at λ).
    pub rules: Vec<SelectionRule>,
    /// Trials every run evaluates at once ([`experiment::run_batched`],
    /// `vbo study --workers W`); 1 is the one-at-a-time run.
    pub workers: usize,
}

/// A rule's label in `metrics.csv` and `summary.csv`: `cb`, or `risk:λ`.
pub fn rule_label(rule: &SelectionRule) -> String {
    match rule {
        SelectionRule::Cb => "cb".to_owned(),
        SelectionRule::Risk { ignorance } => format!("risk:{ignorance}"),
    }
}

/// What a study reports as it goes.
#[derive(Debug, Clone, PartialEq)]
pub enum Progress {
    /// The truth of a scenario is being computed.
    Truth { scenario: String },
    /// `total` runs planned, `finished` of them done by an earlier call.
    Planned { total: usize, finished: usize },
    /// A run finished (`skipped`: by an earlier call).
    Run { label: String, skipped: bool },
}

/// What a study (or a shard, or a merge) wrote.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// The folder of the tables.
    pub dir: PathBuf,
    pub tables: Tables,
    /// Runs done by this call (not skipped).
    pub ran: usize,
}

/// Runs a whole study (`shard = None`: tables and `summary.csv` in `out`)
/// or one shard of it (tables in `out/shard-k-of-n`).
pub fn run(
    scenarios: &[Scenario],
    settings: &Settings,
    out: &Path,
    shard: Option<Shard>,
    progress: &(dyn Fn(&Progress) + Sync),
) -> Result<Outcome, StudyError> {
    let jobs = plan(scenarios, settings, shard)?;
    let dir = match shard {
        Some(s) => out.join(s.folder()),
        None => out.to_path_buf(),
    };
    if settings.workers == 0 {
        return Err(StudyError::Empty(
            "workers = 0 (every run needs at least one)".to_owned(),
        ));
    }
    check_truth_settings(out, settings)?;
    let mut oracles: Vec<(&str, Oracle)> = Vec::new();
    for job in &jobs {
        if oracles.iter().all(|(name, _)| *name != job.scenario.name()) {
            progress(&Progress::Truth {
                scenario: job.scenario.name().to_owned(),
            });
            let oracle = Oracle::new(job.scenario, &KAPPAS, &settings.truth, &dir.join("truth"))?;
            oracles.push((job.scenario.name(), oracle));
        }
    }
    let finished = jobs
        .iter()
        .filter(|j| run_dir(out, j).join("run.csv").exists())
        .count();
    progress(&Progress::Planned {
        total: jobs.len(),
        finished,
    });
    let results: Vec<(Tables, bool)> = jobs
        .par_iter()
        .map(|job| {
            let oracle = oracles
                .iter()
                .find(|(name, _)| *name == job.scenario.name())
                .map(|(_, o)| o)
                .ok_or_else(|| StudyError::Score {
                    run: job.label(),
                    reason: "no truth was built for its scenario".to_owned(),
                })?;
            let result = run_job(job, oracle, settings, &run_dir(out, job))?;
            progress(&Progress::Run {
                label: job.label(),
                skipped: result.1,
            });
            Ok(result)
        })
        .collect::<Result<_, StudyError>>()?;
    let ran = results.iter().filter(|(_, skipped)| !skipped).count();
    let mut tables = Tables::default();
    for (t, _) in results {
        tables.extend(t);
    }
    write_tables(&dir, tables, shard.is_none()).map(|tables| Outcome { dir, tables, ran })
}

/// Combines the shards `out/shard-k-of-n` (all n of them) into `out`'s
/// tables and summary.
pub fn merge(out: &Path) -> Result<Outcome, StudyError> {
    let bad = |message: String| StudyError::Merge {
        dir: out.display().to_string(),
        message,
    };
    let entries = std::fs::read_dir(out).map_err(|source| StudyError::Io {
        path: out.display().to_string(),
        source,
    })?;
    let mut shards: Vec<(Shard, PathBuf)> = Vec::new();
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        let Some(rest) = name.strip_prefix("shard-") else {
            continue;
        };
        let shard: Shard = rest.replacen("-of-", "/", 1).parse()?;
        shards.push((shard, entry.path()));
    }
    let Some(count) = shards.first().map(|(s, _)| s.count) else {
        return Err(bad(
            "no shard-k-of-n folders (run `vbo batch --shard k/n` first)".to_owned(),
        ));
    };
    if let Some((s, _)) = shards.iter().find(|(s, _)| s.count != count) {
        return Err(bad(format!(
            "shards of different splits: {} and shard-?-of-{count}",
            s.folder()
        )));
    }
    let missing: Vec<String> = (1..=count)
        .filter(|k| shards.iter().all(|(s, _)| s.index != *k))
        .map(|k| format!("{k}/{count}"))
        .collect();
    if !missing.is_empty() {
        return Err(bad(format!("missing shards {}", missing.join(", "))));
    }
    let mut tables = Tables::default();
    for (_, path) in &shards {
        tables.extend(Tables::read(path)?);
    }
    let mut keys: Vec<_> = tables
        .runs
        .iter()
        .map(|r| (&r.scenario, r.method, r.seed))
        .collect();
    keys.sort();
    if let Some(w) = keys.windows(2).find(|w| w[0] == w[1]) {
        return Err(bad(format!(
            "run {}/{}/seed{} appears in two shards",
            w[0].0,
            w[0].1.name(),
            w[0].2
        )));
    }
    write_tables(out, tables, true).map(|tables| Outcome {
        dir: out.to_path_buf(),
        tables,
        ran: 0,
    })
}

/// Finished runs keep the scores of the truth and the rules they were
/// scored with, and the batch size they ran with, so a study folder holds
/// one truth setting, one list of rules and one `workers`: the first call
/// records them in `DIR/truth-settings.txt`, later calls (and shards) must
/// match.
fn check_truth_settings(out: &Path, settings: &Settings) -> Result<(), StudyError> {
    let (truth, rules) = (&settings.truth, &settings.rules);
    let path = out.join("truth-settings.txt");
    let mut text = format!(
        "resolution = {}\ngrid_repeat = {}\nrepeat = {}\n",
        truth.resolution, truth.grid_repeat, truth.repeat
    );
    // Eq. 19 alone (every study before the rules) keeps the old record.
    if rules.iter().any(|r| *r != SelectionRule::Cb) {
        let labels: Vec<String> = rules.iter().map(rule_label).collect();
        text.push_str(&format!("rules = {}\n", labels.join(",")));
    }
    // So does a one-at-a-time study: its finished runs are skipped on a
    // rerun, and must not be mixed with runs of another batch size.
    if settings.workers != 1 {
        text.push_str(&format!("workers = {}\n", settings.workers));
    }
    let io = |source| StudyError::Io {
        path: path.display().to_string(),
        source,
    };
    match std::fs::read_to_string(&path) {
        Ok(existing) if existing == text => Ok(()),
        Ok(existing) => Err(StudyError::Truth {
            scenario: out.display().to_string(),
            source: Box::new(TruthError::OtherSettings {
                existing: existing.trim().replace('\n', ", "),
                wanted: text.trim().replace('\n', ", "),
            }),
        }),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            std::fs::create_dir_all(out).map_err(io)?;
            experiment::write_atomically(&path, text.as_bytes()).map_err(|e| StudyError::Csv {
                path: path.display().to_string(),
                message: e.to_string(),
            })
        }
        Err(e) => Err(io(e)),
    }
}

fn write_tables(dir: &Path, mut tables: Tables, summary: bool) -> Result<Tables, StudyError> {
    std::fs::create_dir_all(dir).map_err(|source| StudyError::Io {
        path: dir.display().to_string(),
        source,
    })?;
    tables.sort();
    tables.write(dir)?;
    if summary {
        let rows = report::summarize(&tables);
        report::write_csv(&dir.join("summary.csv"), &rows)?;
        let md = dir.join("summary.md");
        experiment::write_atomically(&md, report::markdown(&rows, &tables).as_bytes()).map_err(
            |e| StudyError::Csv {
                path: md.display().to_string(),
                message: e.to_string(),
            },
        )?;
    }
    Ok(tables)
}

fn run_dir(out: &Path, job: &Job) -> PathBuf {
    out.join("runs")
        .join(job.scenario.name())
        .join(job.method.name())
        .join(format!("seed{}", job.seed))
}

/// Refuses a finished run whose regrets were scored against another true
/// best than `oracle`'s (a study folder from before the truth changed, as
/// when the sampled truth began to respect the constraints): its stored
/// regrets and convergence would be mixed with fresh ones.
fn check_scored_against(
    metrics: &[SelectionRecord],
    oracle: &Oracle,
    label: &str,
) -> Result<(), StudyError> {
    for row in metrics {
        let best = oracle.best().iter().find(|b| b.kappa == row.kappa);
        if best.is_none_or(|b| b.risk != row.best_risk) {
            return Err(StudyError::Score {
                run: label.to_owned(),
                reason: format!(
                    "it was scored against a true best of {} at κ = {}, and the truth now gives {}; \
                     score the study again in a fresh --out",
                    row.best_risk,
                    row.kappa,
                    best.map_or_else(|| "none".to_owned(), |b| b.risk.to_string()),
                ),
            });
        }
    }
    Ok(())
}

/// Runs (or resumes, or reads back) one run and scores it; `true` when it
/// had finished before.
fn run_job(
    job: &Job,
    oracle: &Oracle,
    settings: &Settings,
    dir: &Path,
) -> Result<(Tables, bool), StudyError> {
    let done = dir.join("run.csv");
    let label = job.label();
    if done.exists() {
        let metrics: Vec<SelectionRecord> = report::read_csv(&dir.join("metrics.csv"))?;
        check_scored_against(&metrics, oracle, &label)?;
        return Ok((
            Tables {
                runs: report::read_csv(&done)?,
                metrics,
                convergence: report::read_csv(&dir.join("convergence.csv"))?,
            },
            true,
        ));
    }
    let failed = |source: ExperimentError| StudyError::Run {
        run: label.clone(),
        source: Box::new(source),
    };
    let scored = |reason: String| StudyError::Score {
        run: label.clone(),
        reason,
    };
    let start = Instant::now();
    let scenario = job.method.variant(job.scenario);
    let options = RunOptions {
        seed: job.seed,
        out: dir.to_path_buf(),
        resume: true,
        force: false,
        stop: None,
    };
    let summary = experiment::run_batched(&scenario, &options, settings.workers, &mut |_| {})
        .map_err(failed)?;
    let rows = journal::read(&summary.evaluations, &experiment::journal_layout(&scenario))
        .map_err(|e| scored(e.to_string()))?
        .rows;
    let scenario_name = job.scenario.name().to_owned();
    // The run selected by eq. 19; every other rule selects on the same
    // final model with the same stream (`Optimizer::select_by`'s).
    let mut chosen: Vec<(String, RiskSelection)> = Vec::new();
    for rule in &settings.rules {
        let picks = if *rule == SelectionRule::Cb {
            summary.selections.clone()
        } else {
            let model = Model::load(&summary.model).map_err(|e| scored(e.to_string()))?;
            let mut rng = optimizer::stream(job.seed, summary.trials, optimizer::Stream::Trial);
            optimizer::select_by(
                &model,
                *rule,
                &KAPPAS,
                scenario.settings().acquisition().restarts,
                &mut rng,
            )
            .map_err(|e| scored(e.to_string()))?
        };
        chosen.extend(picks.into_iter().map(|s| (rule_label(rule), s)));
    }
    let metrics = chosen
        .iter()
        .map(|(rule, s)| {
            let best = oracle
                .best()
                .iter()
                .find(|b| b.kappa == s.kappa)
                .ok_or_else(|| scored(format!("no true best for κ = {}", s.kappa)))?;
            let t = oracle.truth(&s.theta).map_err(|source| StudyError::Truth {
                scenario: scenario_name.clone(),
                source: Box::new(source),
            })?;
            let true_risk = t.mean + s.kappa * t.std;
            Ok(SelectionRecord {
                scenario: scenario_name.clone(),
                method: job.method,
                seed: job.seed,
                kappa: s.kappa,
                rule: rule.clone(),
                theta: s
                    .theta
                    .iter()
                    .map(|v| v.to_string())
                    .collect::<Vec<_>>()
                    .join(";"),
                true_mean: t.mean,
                true_std: t.std,
                true_risk,
                best_risk: best.risk,
                regret: true_risk - best.risk,
                pred_mean: s.mean,
                pred_std: s.std,
                mean_error: s.mean - t.mean,
                std_error: s.std - t.std,
                pred_noise_std: s.noise_std,
                pred_latent_std: s.latent_std,
            })
        })
        .collect::<Result<Vec<_>, StudyError>>()?;
    let tried = rows
        .iter()
        .map(|r| oracle.truth(&r.theta))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|source| StudyError::Truth {
            scenario: scenario_name.clone(),
            source: Box::new(source),
        })?;
    let mut convergence = Vec::new();
    for best in oracle.best() {
        let mut least = f64::INFINITY;
        for (i, t) in tried.iter().enumerate() {
            least = least.min(t.mean + best.kappa * t.std);
            convergence.push(ConvergenceRecord {
                scenario: scenario_name.clone(),
                method: job.method,
                seed: job.seed,
                kappa: best.kappa,
                trial: i + 1,
                simple_regret: least - best.risk,
            });
        }
    }
    let runs = vec![RunRecord {
        scenario: scenario_name,
        method: job.method,
        seed: job.seed,
        trials: summary.trials,
        wall_seconds: start.elapsed().as_secs_f64(),
    }];
    report::write_csv(&dir.join("metrics.csv"), &metrics)?;
    report::write_csv(&dir.join("convergence.csv"), &convergence)?;
    report::write_csv(&done, &runs)?;
    Ok((
        Tables {
            runs,
            metrics,
            convergence,
        },
        false,
    ))
}
