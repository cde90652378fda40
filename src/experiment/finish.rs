//! The end of a run: the final model (`model.json`), the risk-sensitive
//! selections (`selections.csv`) and, when the scenario asks for them, each
//! selection's fresh confirmation trials (`selection_trials.csv`) and its
//! prediction against them (`calibration.csv`).

use std::io::Write;
use std::path::PathBuf;

use super::table::{self, Table};
use super::{attempt, calibration, io, journal, write_atomically};
use super::{Event, ExperimentError, RunOptions, Summary};
use crate::optimizer::{Optimizer, RiskSelection};
use crate::scenario::Scenario;

/// Fits the final model to every trial, selects the scenario's κ policies
/// from it, confirms them when the scenario asks for fresh trials, and
/// writes each output whole ([`write_atomically`]).
pub(super) fn finish(
    scenario: &Scenario,
    options: &RunOptions,
    optimizer: &Optimizer,
    best: f64,
    evaluations: PathBuf,
    progress: &mut dyn FnMut(&Event),
) -> Result<Summary, ExperimentError> {
    progress(&Event::Finishing);
    let model = optimizer.fit()?;
    if let Some(flat) = model.flat_alternative() {
        progress(&Event::Warning(format!("final model: {flat}")));
    }
    let model_path = options.out.join("model.json");
    write_atomically(&model_path, model.to_json()?.as_bytes())?;
    let report = scenario.report();
    let selections = optimizer.select_by(&model, report.selection, &report.kappas)?;
    let selections_csv = options.out.join("selections.csv");
    let mut text = Vec::new();
    write_selections(&mut text, &scenario.space().names(), &selections)
        .map_err(io(&selections_csv))?;
    write_atomically(&selections_csv, &text)?;
    let selection_trials = options.out.join("selection_trials.csv");
    let mut calibration = Vec::new();
    if scenario.report().trials > 0 {
        progress(&Event::Confirming);
        let (text, costs) = confirm_selections(scenario, options.seed, &selections)?;
        write_atomically(&selection_trials, text.as_bytes())?;
        calibration = selections
            .iter()
            .zip(&costs)
            .map(|(s, c)| calibration::Calibration::of(s, c))
            .collect();
        let path = options.out.join("calibration.csv");
        let mut text = Vec::new();
        calibration::write_calibration(&mut text, &scenario.space().names(), &calibration)
            .map_err(io(&path))?;
        write_atomically(&path, &text)?;
    }
    Ok(Summary {
        trials: optimizer.trials(),
        best_cost: best,
        selections,
        evaluations,
        model: model_path,
        selections_csv,
        selection_trials: (scenario.report().trials > 0).then_some(selection_trials),
        calibration,
    })
}

/// One selection's confirmation costs, in trial order (`None`: failed).
type TrialCosts = Vec<Option<f64>>;

/// `selection_trials.csv`: each κ selection run `scenario.report().trials`
/// times with fresh random streams (after the run's own), one row per trial:
/// `kappa`, `trial`, the parameters, `cost`, `failure`, the objective's
/// extra columns. These trials measure the selections rather than search,
/// so a failed one is recorded (no cost, its reason in `failure`) whatever
/// the failure policy: rerunning the same streams would fail the same way.
/// Also returns each selection's costs (`None`: failed), for the
/// calibration report.
fn confirm_selections(
    scenario: &Scenario,
    seed: u64,
    selections: &[RiskSelection],
) -> Result<(String, Vec<TrialCosts>), ExperimentError> {
    let objective = scenario.objective();
    let mut header = vec!["kappa".to_owned(), "trial".to_owned()];
    header.extend(scenario.space().names());
    header.push("cost".to_owned());
    header.push(crate::experiment::journal::FAILURE.to_owned());
    header.extend(objective.extra_columns());
    let mut text = table::line(&header);
    let repeat = scenario.report().trials;
    let extras = objective.extra_columns().len();
    let mut costs = vec![Vec::with_capacity(repeat); selections.len()];
    for (k, s) in selections.iter().enumerate() {
        for r in 0..repeat {
            let index = scenario.trials() + k * repeat + r;
            let mut row = vec![s.kappa.to_string(), (r + 1).to_string()];
            row.extend(s.theta.iter().map(|v| v.to_string()));
            match attempt(objective, seed, index, &s.theta) {
                Ok(trial) => {
                    costs[k].push(Some(trial.cost));
                    row.push(trial.cost.to_string());
                    row.push(String::new());
                    row.extend(trial.extras);
                }
                Err(e) => {
                    costs[k].push(None);
                    row.push(String::new());
                    row.push(journal::reason(&e.to_string()));
                    row.extend(vec![String::new(); extras]);
                }
            }
            text.push_str(&table::line(&row));
        }
    }
    Ok((text, costs))
}

/// `selections.csv`: `kappa`, the parameters, `mean`, `std`, then the
/// std's two parts `noise_std` (the cost's noise: risk) and `latent_std`
/// (the model's uncertainty about the mean: ignorance), whatever the rule
/// that chose them. Readers find columns by name, and the new ones come
/// after `std`, so readers of the first four keep working.
pub fn write_selections<W: Write>(
    out: &mut W,
    parameters: &[String],
    selections: &[RiskSelection],
) -> std::io::Result<()> {
    let mut header = vec!["kappa".to_owned()];
    header.extend_from_slice(parameters);
    header.extend(["mean", "std", "noise_std", "latent_std"].map(String::from));
    let mixture = selections.iter().any(|s| s.fail_probability.is_some());
    if mixture {
        header.push("fail_probability".to_owned());
    }
    let mut table = Table::new(out, &header)?;
    for s in selections {
        let mut row = vec![s.kappa];
        row.extend(&s.theta);
        row.extend([s.mean, s.std, s.noise_std, s.latent_std]);
        if mixture {
            row.push(s.fail_probability.unwrap_or(f64::NAN));
        }
        table.row(&table::numbers(&row))?;
    }
    table.finish().map(|_| ())
}
