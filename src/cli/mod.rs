//! The `vbo` command line, one file per group of commands: each parses
//! its arguments with clap, calls the library and prints. No logic of its
//! own lives here.

/// `println!` that ends quietly on a closed stdout (`vbo run … | head`):
/// the files are written, only the printed summary is lost.
macro_rules! say {
    ($($arg:tt)*) => {
        match writeln!(std::io::stdout(), $($arg)*) {
            Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => {}
            other => other?,
        }
    };
}

mod hand;
mod model;
mod plot;
mod run;
mod simulate;
mod study;

#[cfg(test)]
mod doc_commands;

use std::path::PathBuf;

use anyhow::Context;
use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};

use hand::{ObserveArgs, SuggestArgs};
use model::{FitArgs, PredictArgs, SelectArgs};
use plot::PlotCommand;
use run::RunArgs;
use simulate::{EvalArgs, GridArgs, RenderArgs};
use study::{BatchArgs, StudyArgs};

/// Risk-sensitive Bayesian policy search (Variational Bayesian Optimization).
#[derive(Parser, Debug)]
#[command(
    name = "vbo",
    version,
    after_help = "Each command's --help has its own examples.\n\nExamples:\n  \
    vbo run scenarios/fig1-synthetic-vbo.toml --seed 1 --out results/fig1-vbo\n  \
    vbo select --model results/fig1-vbo/model.json --kappa 2,-2\n  \
    vbo suggest scenarios/robot-external.toml --data trials.csv --format args"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Fit a surrogate to trials in a CSV and write model.json.
    Fit(FitArgs),
    /// Predict the cost distribution at the points of a CSV.
    Predict(PredictArgs),
    /// Run a whole experiment: every phase of a scenario, then model.json
    /// and the risk-sensitive selections.csv.
    Run(RunArgs),
    /// For each κ, the policy maximizing CB (eq. 19) of a saved model: the
    /// runtime risk adjustment, with no new trials.
    Select(SelectArgs),
    /// Print the next policy to try by hand, from a scenario and the trials
    /// recorded so far.
    Suggest(SuggestArgs),
    /// Record the cost of a trial run by hand (appended to the CSV, fsync'd).
    Observe(ObserveArgs),
    /// Run one policy of a scenario's objective several times.
    Eval(EvalArgs),
    /// Draw one episode of a simulated robot as an SVG strip of frames
    /// (side view, as in Fig. 7).
    Render(RenderArgs),
    /// The true cost distribution on a K^D grid of policies (Fig. 2);
    /// continues an interrupted grid in the same --out file.
    Grid(GridArgs),
    /// Draw a figure (PNG + SVG, and the CSV behind it) from the files
    /// other commands wrote.
    #[command(
        subcommand,
        after_help = "Each figure's --help has its own example.\n\nExamples:\n  \
    vbo plot convergence --run results/fig1-vbo --out results/convergence\n  \
    vbo plot model --model results/fig1-vbo/model.json --data results/fig1-vbo/evaluations.csv --out results/fig1-model"
    )]
    Plot(PlotCommand),
    /// Compare VBO, standard BO and random search over seeds (or, with
    /// --merge, combine the shards of `vbo batch`).
    Study(StudyArgs),
    /// Run shard k of n of a study (one job of a job array).
    Batch(BatchArgs),
}

/// A command's scenario file, given either positionally (`vbo run S`) or as
/// `--scenario S`, so every command takes both forms.
#[derive(clap::Args, Debug)]
pub(crate) struct ScenarioArg {
    /// The scenario file (TOML); `--scenario FILE` works as well.
    #[arg(
        value_name = "SCENARIO",
        id = "scenario_file",
        conflicts_with = "scenario",
        required_unless_present = "scenario"
    )]
    positional: Option<PathBuf>,
    /// The scenario file (TOML), as a flag.
    #[arg(long = "scenario", id = "scenario", value_name = "SCENARIO")]
    flag: Option<PathBuf>,
}

impl ScenarioArg {
    /// The scenario's path, whichever form gave it (clap requires one).
    pub(crate) fn path(&self) -> anyhow::Result<&PathBuf> {
        self.positional
            .as_ref()
            .or(self.flag.as_ref())
            .context("give the scenario file, as SCENARIO or --scenario SCENARIO")
    }
}

/// Where a command's CSV goes: a file, or stdout.
pub(crate) fn output(path: Option<&PathBuf>) -> anyhow::Result<Box<dyn std::io::Write>> {
    Ok(match path {
        Some(p) => {
            Box::new(std::fs::File::create(p).with_context(|| format!("creating {}", p.display()))?)
        }
        None => Box::new(QuietStdout {
            out: std::io::stdout().lock(),
            closed: false,
        }),
    })
}

/// Stdout that, once its reader has gone (`vbo select … | head -1`),
/// drops the rest of the table instead of failing the command: what was
/// computed and saved stays, only the unread text is lost, as with [`say!`].
struct QuietStdout {
    out: std::io::StdoutLock<'static>,
    closed: bool,
}

impl std::io::Write for QuietStdout {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if self.closed {
            return Ok(buf.len());
        }
        match self.out.write(buf) {
            Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => {
                self.closed = true;
                Ok(buf.len())
            }
            other => other,
        }
    }

    fn flush(&mut self) -> std::io::Result<()> {
        if self.closed {
            return Ok(());
        }
        match self.out.flush() {
            Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => {
                self.closed = true;
                Ok(())
            }
            other => other,
        }
    }
}

/// Parses the command line and runs the command.
pub fn main() -> anyhow::Result<()> {
    let long = vbo::build_info::long_version();
    let matches = Cli::command().long_version(long).get_matches();
    let cli = Cli::from_arg_matches(&matches)?;
    match cli.command {
        Command::Fit(args) => model::fit(args),
        Command::Predict(args) => model::predict(args),
        Command::Run(args) => run::run(args),
        Command::Select(args) => model::select(args),
        Command::Suggest(args) => hand::suggest(args),
        Command::Observe(args) => hand::observe(args),
        Command::Eval(args) => simulate::eval(args),
        Command::Grid(args) => simulate::grid(args),
        Command::Render(args) => simulate::render(args),
        Command::Plot(command) => plot::plot(command),
        Command::Study(args) if args.merge => {
            let outcome = vbo::study::merge(&args.plan.out)?;
            eprintln!(
                "merged {} runs into {}",
                outcome.tables.runs.len(),
                outcome.dir.display()
            );
            Ok(())
        }
        Command::Study(args) => study::study(args.plan, None),
        Command::Batch(args) => study::study(args.plan, Some(args.shard)),
    }
}
