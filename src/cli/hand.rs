//! Trials run by hand: `vbo suggest` prints the next policy, `vbo observe` records its cost.

use std::io::Write;
use std::path::PathBuf;

use clap::{Args, ValueEnum};
use vbo::experiment::{self, table, AtValue};
use vbo::scenario::Scenario;

use super::ScenarioArg;

/// How `vbo suggest` prints the policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub(crate) enum Format {
    /// CSV: the header `iteration,phase,<parameters>`, then one row per
    /// policy.
    Csv,
    /// The values alone, `v1,v2,…`, one line per policy: ready for `vbo
    /// observe --at`.
    Args,
    /// One JSON object per line and policy: `iteration`, `phase`, `random`, `params` (name →
    /// value), and the model's predicted `mean` and `std` at the
    /// suggestion (null when no model chose it: a random phase, the ε
    /// coin, a retry).
    Json,
}

#[derive(Args, Debug)]
#[command(after_help = "Example:\n  \
    vbo suggest --scenario scenarios/robot-external.toml --data trials.csv --format args\n  \
    vbo suggest scenarios/robot-external.toml --data trials.csv --format json --digits 4\n  \
    vbo suggest scenarios/robot-external.toml --data trials.csv --count 4 --format args")]
pub(crate) struct SuggestArgs {
    #[command(flatten)]
    scenario: ScenarioArg,
    /// The trials so far (an evaluations.csv; may not exist yet).
    #[arg(long)]
    data: PathBuf,
    /// The seed (the same file and seed give the same suggestion; give
    /// `vbo observe` the same one).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// `csv`, `args` (for `observe --at`) or `json`.
    #[arg(long, value_enum, default_value_t = Format::Csv)]
    format: Format,
    /// Round the printed values to N decimals (display only: `observe
    /// --at` with the values as printed records the exact suggestion).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(0..=17))]
    digits: Option<u32>,
    /// Hand out Q policies to run at once, recorded as pending in
    /// `<data>.pending` until `vbo observe` records each (in any order).
    /// Without it, the next policy is printed and nothing is recorded.
    #[arg(long, value_name = "Q", value_parser = clap::value_parser!(u64).range(1..=1000))]
    count: Option<u64>,
}

/// `value` as printed with `digits` decimals, or in full (Rust's shortest
/// representation that parses back to the same double).
fn shown(value: f64, digits: Option<u32>) -> String {
    match digits {
        Some(k) => format!("{value:.*}", k as usize),
        None => value.to_string(),
    }
}

/// A JSON number (null when not finite).
fn json_number(value: Option<f64>, digits: Option<u32>) -> String {
    match value.filter(|v| v.is_finite()) {
        Some(v) => shown(v, digits),
        None => "null".to_owned(),
    }
}

pub(crate) fn suggest(args: SuggestArgs) -> anyhow::Result<()> {
    let path = args.scenario.path()?;
    let scenario = Scenario::load(path)?;
    let (next, torn) = match args.count {
        Some(q) => experiment::suggest_pending(&scenario, &args.data, args.seed, q as usize)?,
        None => {
            let (one, torn) = experiment::suggest_next(&scenario, &args.data, args.seed)?;
            (vec![one], torn)
        }
    };
    if let Some(torn) = torn {
        eprintln!(
            "warning: {}: ignoring an incomplete last line {torn:?}",
            args.data.display()
        );
    }
    let names = scenario.space().names();
    let mut text = String::new();
    if args.format == Format::Csv {
        let mut header = vec!["iteration".to_owned(), "phase".to_owned()];
        header.extend(names.iter().cloned());
        text.push_str(&table::line(&header));
    }
    for next in &next {
        let values: Vec<String> = next
            .suggestion
            .theta
            .iter()
            .map(|v| shown(*v, args.digits))
            .collect();
        match args.format {
            Format::Csv => {
                let mut row = vec![next.iteration.to_string(), next.suggestion.phase.to_owned()];
                row.extend(values);
                text.push_str(&table::line(&row));
            }
            Format::Args => text.push_str(&(values.join(",") + "\n")),
            Format::Json => {
                let params: Vec<String> = names
                    .iter()
                    .zip(&values)
                    .map(|(n, v)| serde_json::to_string(n).map(|key| format!("{key}: {v}")))
                    .collect::<Result<_, serde_json::Error>>()?;
                text.push_str(&format!(
                    "{{\"iteration\": {}, \"phase\": {}, \"random\": {}, \"params\": {{{}}}, \"mean\": {}, \"std\": {}}}\n",
                    next.iteration,
                    serde_json::to_string(next.suggestion.phase)?,
                    next.suggestion.random,
                    params.join(", "),
                    json_number(next.prediction.map(|p| p.mean), args.digits),
                    json_number(next.prediction.map(|p| p.std), args.digits),
                ));
            }
        }
    }
    say!("{}", text.trim_end());
    Ok(())
}

#[derive(Args, Debug)]
#[command(after_help = "Example:\n  \
    vbo observe --scenario scenarios/robot-external.toml --data trials.csv --at 0.2,0.7,1.5 --cost 3.7\n  \
    vbo observe scenarios/robot-external.toml --data trials.csv --at 0.2,0.7,1.5 --failed \"fell over\"")]
pub(crate) struct ObserveArgs {
    #[command(flatten)]
    scenario: ScenarioArg,
    /// The evaluations.csv to append to (created with its header if absent).
    #[arg(long)]
    data: PathBuf,
    /// The policy that was run: one value per parameter, comma-separated.
    /// When it is a pending trial of `suggest --count` or the slot's
    /// suggestion (as `vbo suggest` printed it, with any `--digits`), the
    /// exact suggestion and its phase are recorded (and the pending trial
    /// closed); otherwise these values, with phase `manual`.
    #[arg(
        long,
        value_delimiter = ',',
        required = true,
        allow_hyphen_values = true
    )]
    at: Vec<AtValue>,
    /// Its observed cost.
    #[arg(
        long,
        allow_negative_numbers = true,
        required_unless_present = "failed"
    )]
    cost: Option<f64>,
    /// The trial produced no cost (the robot fell, the rig faulted): why, in
    /// a few words. Recorded per the scenario's [failures] policy.
    #[arg(long, value_name = "WHY", conflicts_with = "cost")]
    failed: Option<String>,
    /// The seed `vbo suggest` was given (the slot's suggestion is
    /// recomputed from the journal with it).
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

pub(crate) fn observe(args: ObserveArgs) -> anyhow::Result<()> {
    let scenario = Scenario::load(args.scenario.path()?)?;
    let outcome = match (args.cost, args.failed) {
        (Some(cost), _) => experiment::Outcome::Cost(cost),
        (None, Some(why)) => experiment::Outcome::Failed(why),
        (None, None) => anyhow::bail!("give the trial's --cost, or --failed WHY"),
    };
    let recorded =
        experiment::record_hand_trial(&scenario, &args.data, args.seed, &args.at, &outcome)?;
    if recorded.manual() {
        let suggested: Vec<String> = table::numbers(&recorded.suggested.theta);
        eprintln!(
            "note: --at is not the suggestion for trial {} ({} phase: {}); recorded as manual",
            recorded.iteration,
            recorded.suggested.phase,
            suggested.join(",")
        );
    }
    eprintln!(
        "recorded trial {} ({}) in {}",
        recorded.iteration,
        recorded.phase,
        args.data.display()
    );
    Ok(())
}
