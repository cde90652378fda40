//! The `vbo` command line: parse, call the library, print.

use std::path::PathBuf;

use anyhow::Context;
use clap::{Args, CommandFactory, FromArgMatches, Parser, Subcommand};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use vbo::fit::FitSettings;
use vbo::model::{self, Model, SurrogateKind};
use vbo::prior::Priors;

/// Risk-sensitive Bayesian policy search (Variational Bayesian Optimization).
#[derive(Parser, Debug)]
#[command(name = "vbo", version)]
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
}

#[derive(Args, Debug)]
struct FitArgs {
    /// The trials: a CSV with a header naming the parameters and `cost`.
    #[arg(long)]
    data: PathBuf,
    /// The parameter columns, comma-separated.
    #[arg(long, value_delimiter = ',', required = true)]
    params: Vec<String>,
    /// `vhgp` (VBO) or `gp` (standard BO).
    #[arg(long, default_value = "vhgp")]
    surrogate: SurrogateKind,
    /// The seed of the random restarts.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Where to write model.json.
    #[arg(long)]
    out: PathBuf,
    /// `default` (log-normal hyperpriors, eq. 18) or `none` (maximize F alone).
    #[arg(long, default_value = "default")]
    priors: Priors,
    /// Parameter bounds `lo:hi,lo:hi,…` (the unit box of model space);
    /// default: the range of the data.
    #[arg(long)]
    bounds: Option<String>,
    /// Random restarts of the evidence maximization.
    #[arg(long, default_value_t = 10)]
    restarts: usize,
}

#[derive(Args, Debug)]
struct PredictArgs {
    /// A model.json written by `vbo fit` or `vbo run`.
    #[arg(long)]
    model: PathBuf,
    /// The points: a CSV with a header naming the model's parameters.
    #[arg(long)]
    at: PathBuf,
    /// Write the predictions here instead of stdout.
    #[arg(long)]
    out: Option<PathBuf>,
}

fn fit(args: FitArgs) -> anyhow::Result<()> {
    let trials = vbo::dataset::read_trials(&args.data, &args.params)?;
    let bounds = match &args.bounds {
        Some(text) => model::parse_bounds(text)?,
        None => model::bounds_from_data(&trials.x),
    };
    let settings = FitSettings {
        restarts: args.restarts,
        priors: args.priors,
        ..FitSettings::default()
    };
    let mut rng = ChaCha8Rng::seed_from_u64(args.seed);
    let model = Model::fit(
        args.surrogate,
        args.params,
        &bounds,
        Vec::new(),
        &trials.x,
        &trials.y,
        &settings,
        &mut rng,
    )
    .with_context(|| format!("fitting {}", args.data.display()))?;
    model.save(&args.out)?;
    Ok(())
}

fn predict(args: PredictArgs) -> anyhow::Result<()> {
    let model = Model::load(&args.model)?;
    let points = vbo::dataset::read_points(&args.at, model.parameters())?;
    let predictions: Vec<_> = points.iter().map(|p| model.predict(p)).collect();
    match &args.out {
        Some(path) => {
            let file = std::fs::File::create(path)
                .with_context(|| format!("creating {}", path.display()))?;
            vbo::dataset::write_predictions(file, model.parameters(), &points, &predictions)?;
        }
        None => vbo::dataset::write_predictions(
            std::io::stdout().lock(),
            model.parameters(),
            &points,
            &predictions,
        )?,
    }
    Ok(())
}

fn main() -> anyhow::Result<()> {
    let long = vbo::build_info::long_version();
    let matches = Cli::command().long_version(long).get_matches();
    let cli = Cli::from_arg_matches(&matches)?;
    match cli.command {
        Command::Fit(args) => fit(args),
        Command::Predict(args) => predict(args),
    }
}
