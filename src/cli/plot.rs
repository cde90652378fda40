//! `vbo plot`: the figures, from the files other commands wrote.

use std::io::Write;
use std::path::PathBuf;

use clap::Subcommand;

#[derive(Subcommand, Debug)]
pub(crate) enum PlotCommand {
    /// Fig. 1: 1-D cost samples, truth, BO/VBO predictions, CB selections.
    #[command(
        after_help = "Example:\n  vbo plot fig1 --scenario scenarios/fig1-synthetic-vbo.toml --run BO=results/fig1-bo --run VBO=results/fig1-vbo --out results/fig1"
    )]
    Fig1 {
        /// The scenario (its objective's true mean and std are drawn).
        #[arg(long)]
        scenario: PathBuf,
        /// A run folder as LABEL=DIR (evaluations.csv, model.json,
        /// selections.csv); one panel each, in order.
        #[arg(long = "run", required = true, value_parser = parse_labelled)]
        runs: Vec<(String, PathBuf)>,
        /// Output path without extension (.csv, .png, .svg are added).
        #[arg(long)]
        out: PathBuf,
    },
    /// Fig. 2: heat maps of a `vbo grid` CSV's mean and std.
    #[command(
        after_help = "Example:\n  vbo plot fig2 --grid results/fig2/grid.csv --out results/fig2"
    )]
    Fig2 {
        /// The grid CSV.
        #[arg(long)]
        grid: PathBuf,
        /// Output path without extension (.png, .svg are added).
        #[arg(long)]
        out: PathBuf,
    },
    /// Slices through a 3-parameter grid: one column per value of the last
    /// parameter (at most 8), rows of mean, std and fall (or reach) rate.
    #[command(
        after_help = "Example:\n  vbo grid scenarios/fig6-ubot.toml --resolution 8 --repeat 20 --seed 1 --out results/fig6/grid.csv\n  vbo plot landscape --grid results/fig6/grid.csv --out results/fig6/landscape"
    )]
    Landscape {
        /// The grid CSV of a 3-parameter scenario (`vbo grid`).
        #[arg(long)]
        grid: PathBuf,
        /// Output path without extension (.png, .svg are added).
        #[arg(long)]
        out: PathBuf,
    },
    /// Fig. 3: heat maps of a run's predicted mean and std, trials marked.
    #[command(
        after_help = "Example:\n  vbo plot fig3 --run results/pendulum --resolution 60 --out results/fig3"
    )]
    Fig3 {
        /// The run folder.
        #[arg(long)]
        run: PathBuf,
        /// Predicted cells per parameter.
        #[arg(long, default_value_t = 60)]
        resolution: usize,
        /// Output path without extension (.csv, .png, .svg are added).
        #[arg(long)]
        out: PathBuf,
    },
    /// Fig. 4: pendulum angle over time for each selected policy.
    #[command(
        after_help = "Example:\n  vbo plot fig4 --scenario scenarios/fig3-pendulum-vbo.toml --selections results/pendulum/selections.csv --torque 3.4,4.0,4.6 --out results/fig4"
    )]
    Fig4 {
        /// The pendulum scenario.
        #[arg(long)]
        scenario: PathBuf,
        /// The selections.csv whose policies are run.
        #[arg(long)]
        selections: PathBuf,
        /// Maximum torques to use (N m), `--torque 3.4,4.6` or repeated;
        /// default: --draws draws of the scenario's distribution.
        #[arg(long = "torque", value_delimiter = ',', allow_hyphen_values = true)]
        torques: Vec<f64>,
        /// How many torques to draw when none is given (1 to 1000: one
        /// curve each).
        #[arg(long, default_value_t = 5, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=1000))]
        draws: usize,
        /// The seed of the torque draws.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Output path without extension (-episodes.csv, -traces.csv, .png,
        /// .svg are added).
        #[arg(long)]
        out: PathBuf,
    },
    /// Fig. 6: per-κ trial costs (kappa,trial,cost,failed), failures shaded,
    /// beside each κ the model's predicted mean ± 2 std (with --selections).
    #[command(
        after_help = "Example:\n  vbo plot fig6 --trials results/fig6/run/selection_trials.csv --selections results/fig6/run/selections.csv --baseline results/fig6/baseline.csv --out results/fig6/fig6"
    )]
    Fig6 {
        /// The trials CSV: kappa,trial,cost,failed (a run's selection_trials.csv).
        #[arg(long)]
        trials: PathBuf,
        /// The run's selections.csv: each κ's predicted mean and std, drawn
        /// as mean ± 2 std beside its trials.
        #[arg(long)]
        selections: Option<PathBuf>,
        /// The fixed-arm baseline CSV: trial,cost,failed.
        #[arg(long)]
        baseline: Option<PathBuf>,
        /// Output path without extension (.csv, .png, .svg are added).
        #[arg(long)]
        out: PathBuf,
    },
    /// Per κ, the predicted mean and std of each selection against its
    /// confirmation trials (the run's calibration.csv; needs report.trials).
    #[command(
        after_help = "Example:\n  vbo plot calibration --run results/fig6/run --out fig6-calibration"
    )]
    Calibration {
        /// The run folder.
        #[arg(long)]
        run: PathBuf,
        /// Output path without extension (.csv, .png, .svg are added).
        #[arg(long)]
        out: PathBuf,
    },
    /// Any saved model, any number of parameters: 1-D mean and ±2 std
    /// band, 2-D mean and std maps, ≥ 3-D slices through the best policy;
    /// the trials of --data marked (failed ones as red crosses).
    #[command(
        after_help = "Example:\n  vbo plot model --model model.json --data trials.csv --out robot-model"
    )]
    Model {
        /// A model.json (`vbo fit`, `vbo run`, `vbo select --model-out`).
        #[arg(long)]
        model: PathBuf,
        /// A journal of the model's trials to mark.
        #[arg(long)]
        data: Option<PathBuf>,
        /// Output path without extension (.csv, .png, .svg are added).
        #[arg(long)]
        out: PathBuf,
    },
    /// Best observed and best predicted cost against trial, for any run.
    #[command(
        after_help = "Example:\n  vbo plot convergence --run results/fig1-vbo --out results/convergence"
    )]
    Convergence {
        /// The run folder.
        #[arg(long)]
        run: PathBuf,
        /// Output path without extension (.csv, .png, .svg are added).
        #[arg(long)]
        out: PathBuf,
    },
}

/// `LABEL=DIR` of `vbo plot fig1 --run`.
pub(crate) fn parse_labelled(text: &str) -> Result<(String, PathBuf), String> {
    match text.split_once('=') {
        Some((label, dir)) if !label.is_empty() && !dir.is_empty() => {
            Ok((label.to_owned(), PathBuf::from(dir)))
        }
        _ => Err(format!("{text:?} is not LABEL=DIR")),
    }
}

pub(crate) fn plot(command: PlotCommand) -> anyhow::Result<()> {
    use vbo::plot;
    let files = match command {
        PlotCommand::Fig1 {
            scenario,
            runs,
            out,
        } => plot::fig1::run(&scenario, &runs, &out)?,
        PlotCommand::Fig2 { grid, out } => plot::heatmap::run_grid(&grid, &out)?,
        PlotCommand::Landscape { grid, out } => plot::landscape::run(&grid, &out)?,
        PlotCommand::Fig3 {
            run,
            resolution,
            out,
        } => plot::heatmap::run_model(&run, resolution, &out)?,
        PlotCommand::Fig4 {
            scenario,
            selections,
            torques,
            draws,
            seed,
            out,
        } => {
            let torques = if torques.is_empty() {
                plot::fig4::Torques::Drawn { count: draws, seed }
            } else {
                plot::fig4::Torques::Given(torques)
            };
            plot::fig4::run(&scenario, &selections, &torques, &out)?
        }
        PlotCommand::Fig6 {
            trials,
            selections,
            baseline,
            out,
        } => plot::fig6::run(&trials, selections.as_deref(), baseline.as_deref(), &out)?,
        PlotCommand::Convergence { run, out } => plot::convergence::run(&run, &out)?,
        PlotCommand::Calibration { run, out } => plot::calibration::run(&run, &out)?,
        PlotCommand::Model { model, data, out } => plot::model::run(&model, data.as_deref(), &out)?,
    };
    for f in files {
        say!("{}", f.display());
    }
    Ok(())
}
