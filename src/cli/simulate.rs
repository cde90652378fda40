//! Commands that run a scenario's objective directly: `vbo eval` (one policy, several trials), `vbo render` (one uBot episode as an SVG strip), `vbo grid` (the true cost on a grid, Fig. 2).

use std::io::{IsTerminal, Write};
use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use vbo::experiment::table::{self, Table};
use vbo::experiment::{self};
use vbo::objective::Objective;
use vbo::optimizer;
use vbo::scenario::Scenario;

use super::{output, ScenarioArg};

#[derive(Args, Debug)]
#[command(after_help = "Example:\n  \
    vbo eval scenarios/fig1-synthetic-vbo.toml --at 0.3 --repeat 5\n  \
    vbo eval --scenario scenarios/fig6-ubot.toml --fixed-arms --repeat 3")]
pub(crate) struct EvalArgs {
    /// The scenario (its objective is run).
    #[command(flatten)]
    scenario: ScenarioArg,
    /// The policy: one value per parameter, comma-separated.
    #[arg(
        long,
        value_delimiter = ',',
        required_unless_present = "fixed_arms",
        allow_hyphen_values = true
    )]
    at: Vec<f64>,
    /// uBot only: run the baseline with the arms held fixed (the wheel LQR
    /// alone) instead of a policy; columns `trial,cost,failed,…`.
    #[arg(long, conflicts_with = "at")]
    fixed_arms: bool,
    /// How many trials.
    #[arg(long, default_value_t = 1)]
    repeat: usize,
    /// The seed of the trials' noise.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Write the trials here instead of stdout.
    #[arg(long)]
    out: Option<PathBuf>,
}

pub(crate) fn eval(args: EvalArgs) -> anyhow::Result<()> {
    let scenario = Scenario::load(args.scenario.path()?)?;
    if args.fixed_arms {
        let vbo::objective::ObjectiveSpec::Ubot(settings) = scenario.objective_spec() else {
            anyhow::bail!("--fixed-arms needs a ubot scenario");
        };
        let ubot = vbo::objective::Ubot::new(settings.as_ref().clone())?;
        let mut header = vec!["trial".to_owned(), "cost".to_owned()];
        header.extend(ubot.extra_columns());
        let mut table = Table::new(output(args.out.as_ref())?, &header)?;
        for r in 0..args.repeat {
            let mut rng = optimizer::stream(args.seed, r, optimizer::Stream::Trial);
            let trial = ubot.fixed_arms(&mut rng)?;
            let mut row = vec![(r + 1).to_string(), trial.cost.to_string()];
            row.extend(trial.extras);
            table.row(&row)?;
        }
        table.finish()?;
        return Ok(());
    }
    scenario
        .space()
        .check_policy(&args.at)
        .map_err(|e| anyhow::anyhow!("--at: {e}"))?;
    let objective = scenario.objective();
    let mut header = vec!["trial".to_owned()];
    header.extend(scenario.space().names());
    header.push("cost".to_owned());
    header.extend(objective.extra_columns());
    let mut table = Table::new(output(args.out.as_ref())?, &header)?;
    for r in 0..args.repeat {
        let trial = experiment::run_trial(objective, args.seed, r, &args.at)?;
        let mut row = vec![(r + 1).to_string()];
        row.extend(table::numbers(&args.at));
        row.push(trial.cost.to_string());
        row.extend(trial.extras);
        table.row(&row)?;
    }
    table.finish()?;
    Ok(())
}

/// The robots `vbo render` can draw.
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub(crate) enum Robot {
    /// The uBot-5 balance-recovery model.
    Ubot,
}

#[derive(Args, Debug)]
#[command(after_help = "Example:\n  \
    vbo render ubot --at 5,5,8 --scenario scenarios/fig6-ubot.toml --out results/render")]
pub(crate) struct RenderArgs {
    /// Which robot.
    robot: Robot,
    /// The policy θ = θ_left_pitch,θ_right_pitch,θ_lateral (each in [1, 15]).
    #[arg(
        long,
        value_delimiter = ',',
        required = true,
        allow_hyphen_values = true
    )]
    at: Vec<f64>,
    /// The seed of the episode's randomness (impact, arm start, friction).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// The output folder (ubot-strip.svg is written there).
    #[arg(long)]
    out: PathBuf,
    /// A scenario whose [objective] settings to use (default: the built-in
    /// model).
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// How many frames the strip shows.
    #[arg(long, default_value_t = 8)]
    frames: usize,
}

pub(crate) fn render(args: RenderArgs) -> anyhow::Result<()> {
    let Robot::Ubot = args.robot;
    let settings = match &args.scenario {
        Some(path) => match Scenario::load(path)?.objective_spec() {
            vbo::objective::ObjectiveSpec::Ubot(settings) => settings.as_ref().clone(),
            _ => anyhow::bail!("{} is not a ubot scenario", path.display()),
        },
        None => vbo::sim::ubot::UbotSettings::default(),
    };
    let theta: [f64; 3] = args
        .at
        .as_slice()
        .try_into()
        .map_err(|_| anyhow::anyhow!("--at needs 3 values, got {}", args.at.len()))?;
    let policy = vbo::sim::ubot::ArmPolicy::from_theta(&theta)?;
    let mut rng = ChaCha8Rng::seed_from_u64(args.seed);
    let (episode, trace) = vbo::sim::ubot::run_traced(&settings, &policy, &mut rng, 0.02)?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let title = format!(
        "uBot-5, θ = [{:.2}, {:.2}, {:.2}], seed {}: cost {:.3}, {}",
        theta[0],
        theta[1],
        theta[2],
        args.seed,
        episode.cost,
        if episode.failed { "fell" } else { "recovered" }
    );
    let path = args.out.join("ubot-strip.svg");
    std::fs::write(&path, vbo::plot::strip::strip(&trace, args.frames, &title))
        .with_context(|| format!("writing {}", path.display()))?;
    say!("{title}\n{}", path.display());
    Ok(())
}

#[derive(Args, Debug)]
#[command(after_help = "Example:\n  \
    vbo grid scenarios/fig2-pendulum-grid.toml --resolution 20 --repeat 100 --out grid.csv")]
pub(crate) struct GridArgs {
    /// The scenario (its objective and parameter box).
    #[command(flatten)]
    scenario: ScenarioArg,
    /// Grid points per parameter (K).
    #[arg(long, default_value_t = 20)]
    resolution: usize,
    /// Trials per grid point (R, at least 2).
    #[arg(long, default_value_t = 100)]
    repeat: usize,
    /// The seed of the trials' noise.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// The output CSV.
    #[arg(long)]
    out: PathBuf,
}

pub(crate) fn grid(args: GridArgs) -> anyhow::Result<()> {
    let scenario = Scenario::load(args.scenario.path()?)?;
    let bar = std::io::stderr().is_terminal().then(|| {
        let bar = ProgressBar::new(0);
        bar.set_style(
            ProgressStyle::with_template("{bar:30} cell {pos}/{len} [{elapsed}, eta {eta}]")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        bar
    });
    let mut first = true;
    let mut report = |done: usize, total: usize| {
        if first && done > 0 {
            eprintln!(
                "resuming after {done} finished cells of {}",
                args.out.display()
            );
        }
        first = false;
        match &bar {
            Some(bar) => {
                bar.set_length(total as u64);
                bar.set_position(done as u64);
            }
            None if done.is_multiple_of(20) || done == total => eprintln!("cell {done}/{total}"),
            None => {}
        }
    };
    let cells = vbo::experiment::grid::run(
        &scenario,
        args.resolution,
        args.repeat,
        args.seed,
        &args.out,
        &mut report,
    )?;
    if let Some(bar) = &bar {
        bar.finish_and_clear();
    }
    eprintln!(
        "{cells} cells x {} trials written to {}",
        args.repeat,
        args.out.display()
    );
    Ok(())
}
