//! Models without a run: `vbo fit` (data to model.json), `vbo predict`, `vbo select` (eq. 19 on a saved model).

use std::io::IsTerminal;
use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use vbo::experiment::{self};
use vbo::optimizer;
use vbo::scenario::Scenario;
use vbo::surrogate::fit::{FitSettings, FlatFit};
use vbo::surrogate::model::{self, Model, SurrogateKind};
use vbo::surrogate::prior::Priors;

use super::output;

#[derive(Args, Debug)]
#[command(
    after_help = "Prints a summary on stderr: the length scales (parameter units), the \
signal std (cost units), the bound, the predicted noise std range over the data, and the \
leave-one-out RMSE and 95% coverage (fitted hyperparameters held fixed, closed form; see \
vbo::surrogate::diagnostics).\n\nExample:\n  \
    vbo fit --data results/fig1-vbo/evaluations.csv --params x --bounds 0:1 --out refit.json"
)]
pub(crate) struct FitArgs {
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
    #[arg(long, allow_hyphen_values = true)]
    bounds: Option<String>,
    /// Random restarts of the evidence maximization (1 to 10000).
    #[arg(long, default_value_t = 10, value_parser = restarts_range())]
    restarts: usize,
    /// Fit to the latest M rows only (as a scenario's `max_points`);
    /// needed above 500 rows, since each fit step costs O(N³).
    #[arg(long, value_name = "M")]
    max_points: Option<usize>,
    /// When the best VHGP optimum is flat (its mean explains under 1% of
    /// the costs' variance) and one with structure is within 1 nat: `keep`
    /// the flat one (the paper's fit, with a warning) or `prefer-structure`.
    #[arg(long, value_enum, default_value_t = FlatFitArg::Keep)]
    flat_fit: FlatFitArg,
    /// Model falls as falls: the column flagging failed trials (`true` or
    /// `1`; the uBot's `failed`, or the journal's `failure` for trials
    /// recorded with a penalty). The cost model is fitted to the trials
    /// that did not fail, a GP classifier to all of them, and `predict` and
    /// `select` use the mixture of the two.
    #[arg(long, value_name = "COLUMN")]
    failed_column: Option<String>,
    /// Cap each restart's screening run at N bound evaluations (1 to 1500;
    /// default: run each to its tolerance, as the shipped scenarios do). The
    /// best screened start is then polished in full: faster, at the risk of
    /// missing a basin that a restart needed longer to show (a scenario's
    /// `[surrogate] screening_evals`).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=i64::from(vbo::surrogate::fit::MAX_EVALS)))]
    screening_evals: Option<u32>,
    /// Let SLSQP see each log λ_i of the VHGP divided by C (0.001 to 1000;
    /// default 1, the shipped fit): the same bound, another path to its
    /// optimum, often faster below 1 but able to stop in a worse basin, so
    /// compare the bound with a default fit once (a scenario's
    /// `[surrogate] lambda_scale`).
    #[arg(long, value_name = "C", default_value_t = 1.0, value_parser = lambda_scale)]
    lambda_scale: f64,
}

/// `--lambda-scale`: a number within [`vbo::surrogate::fit::LAMBDA_SCALE`].
fn lambda_scale(text: &str) -> Result<f64, String> {
    let (lo, hi) = vbo::surrogate::fit::LAMBDA_SCALE;
    match text.parse::<f64>() {
        Ok(c) if (lo..=hi).contains(&c) => Ok(c),
        _ => Err(format!("expected a number from {lo} to {hi}, got {text:?}")),
    }
}

/// `--flat-fit`'s values ([`FlatFit`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum FlatFitArg {
    Keep,
    PreferStructure,
}

pub(crate) fn fit(args: FitArgs) -> anyhow::Result<()> {
    let trials = match &args.failed_column {
        Some(column) => {
            vbo::experiment::dataset::read_flagged_trials(&args.data, &args.params, column)?
        }
        None => vbo::experiment::dataset::read_trials(&args.data, &args.params)?,
    }
    .window(&args.data, args.max_points)?;
    eprintln!(
        "fitting a {} to {} trials of {} ({} restarts)",
        format!("{:?}", args.surrogate).to_lowercase(),
        trials.y.len(),
        args.data.display(),
        args.restarts
    );
    let bounds = match &args.bounds {
        Some(text) => model::parse_bounds(text)?,
        None => model::bounds_from_data(&trials.x),
    };
    let settings = FitSettings {
        restarts: args.restarts,
        priors: args.priors,
        flat_fit: match args.flat_fit {
            FlatFitArg::Keep => FlatFit::Keep,
            FlatFitArg::PreferStructure => FlatFit::PreferStructure,
        },
        screening_max_evals: args
            .screening_evals
            .unwrap_or(vbo::surrogate::fit::MAX_EVALS),
        lambda_scale: args.lambda_scale,
        ..FitSettings::default()
    };
    let mut rng = ChaCha8Rng::seed_from_u64(args.seed);
    // A fit of hundreds of trials runs for minutes: on a terminal, show
    // that it is alive and for how long.
    let spinner = std::io::stderr().is_terminal().then(|| {
        let spinner = indicatif::ProgressBar::new_spinner();
        spinner.set_style(
            indicatif::ProgressStyle::with_template("{spinner} {msg} [{elapsed}]")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_spinner()),
        );
        spinner.set_message("maximizing the bound");
        spinner.enable_steady_tick(std::time::Duration::from_millis(250));
        spinner
    });
    let model = match &trials.failed {
        Some(failed) => Model::fit_with_failures(
            None,
            args.surrogate,
            args.params,
            &bounds,
            Vec::new(),
            &trials.x,
            &trials.y,
            failed,
            &settings,
            &mut rng,
        ),
        None => Model::fit(
            args.surrogate,
            args.params,
            &bounds,
            Vec::new(),
            &trials.x,
            &trials.y,
            &settings,
            &mut rng,
        ),
    }
    .with_context(|| format!("fitting {}", args.data.display()));
    if let Some(spinner) = spinner {
        spinner.finish_and_clear();
    }
    let model = model?;
    model.save(&args.out)?;
    summarize(&model);
    Ok(())
}

/// `vbo fit`'s summary of the model on stderr.
fn summarize(model: &Model) {
    let d = vbo::surrogate::diagnostics::diagnose(model);
    let named = |values: &[f64]| -> String {
        model
            .parameters()
            .iter()
            .zip(values)
            .map(|(n, v)| format!("{n} {v:.4}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    eprintln!(
        "length scales (parameter units): {}",
        named(&d.lengthscales)
    );
    eprintln!("signal std (cost units): {:.6}", d.signal_std);
    if let (Some(ls), Some(sg)) = (&d.noise_lengthscales, d.noise_signal_std) {
        eprintln!(
            "log-noise kernel: length scales {}, signal std {sg:.4}",
            named(ls)
        );
    }
    eprintln!(
        "bound F {:.6}, with hyperpriors {:.6}",
        d.bound, d.bound_with_priors
    );
    eprintln!(
        "predicted noise std over the data: {:.6} to {:.6}",
        d.noise_std_range.0, d.noise_std_range.1
    );
    eprintln!(
        "leave-one-out: RMSE {:.6}, {:.0}% of held-out costs inside the 95% interval",
        d.loo_rmse,
        100.0 * d.loo_coverage
    );
    if let Some(flat) = model.flat_alternative() {
        eprintln!("warning: {flat}");
    }
    if let Some(f) = model.failures() {
        let kernel = f.classifier().kernel();
        let scales: Vec<f64> = kernel
            .lengthscales()
            .iter()
            .zip(&model.input_transform().scale)
            .map(|(l, s)| l * s)
            .collect();
        let slopes: Vec<f64> = f.cost().weights()[1..]
            .iter()
            .zip(&model.input_transform().scale)
            .map(|(w, s)| w / s)
            .collect();
        eprintln!(
            "failures: {} of {} trials failed, costing {:.6} on average (residual std {:.6}, per unit of each parameter {}); the classifier's latent std {:.4}, length scales {}",
            f.x().len(),
            f.x().len() + model.x().len(),
            f.cost().weights()[0],
            f.cost().residual_var().sqrt(),
            named(&slopes),
            kernel.variance().sqrt(),
            named(&scales)
        );
    }
}

#[derive(Args, Debug)]
#[command(
    after_help = "Columns (original cost units), after one per parameter:\n  \
    mean            E[J*], the predicted cost mean (= latent_mean)\n  \
    var             V[J*] = c*^2 + exp(mu* + s*^2/2): model uncertainty plus noise\n  \
    std             sqrt(var)\n  \
    latent_mean     a*, the latent cost mean\n  \
    latent_var      c*^2, the latent cost variance (the model's uncertainty)\n  \
    noise_log_mean  mu*, the mean of the log noise variance\n  \
    noise_log_var   s*^2, the variance of the log noise variance (0 for a GP)\n  \
    noise_std       exp(mu*/2 + s*^2/4) = sqrt(E[noise variance]); var = latent_var + noise_std^2\n\n\
Example:\n  \
    printf 'x\\n0.3\\n0.75\\n' > points.csv\n  \
    vbo predict --model results/fig1-vbo/model.json --at points.csv"
)]
pub(crate) struct PredictArgs {
    /// A model.json written by `vbo fit`, `vbo run` or `vbo select --model-out`.
    #[arg(long)]
    model: PathBuf,
    /// The points: a CSV with a header naming the model's parameters.
    #[arg(long)]
    at: PathBuf,
    /// Write the predictions here instead of stdout.
    #[arg(long)]
    out: Option<PathBuf>,
}

pub(crate) fn predict(args: PredictArgs) -> anyhow::Result<()> {
    let model = Model::load(&args.model)?;
    let points = vbo::experiment::dataset::read_points(&args.at, model.parameters())?;
    let predictions: Vec<_> = points.iter().map(|p| model.predict(p)).collect();
    let mixtures: Option<Vec<_>> = model.failures().map(|_| {
        points
            .iter()
            .filter_map(|p| model.predict_mixture(p))
            .collect()
    });
    match &args.out {
        Some(path) => {
            let file = std::fs::File::create(path)
                .with_context(|| format!("creating {}", path.display()))?;
            vbo::experiment::dataset::write_predictions(
                file,
                model.parameters(),
                &points,
                &predictions,
                mixtures.as_deref(),
            )?;
        }
        None => vbo::experiment::dataset::write_predictions(
            output(None)?,
            model.parameters(),
            &points,
            &predictions,
            mixtures.as_deref(),
        )?,
    }
    Ok(())
}

#[derive(Args, Debug)]
#[command(
    after_help = "With --scenario and --data, fits the scenario's surrogate to the trials \
(the scenario's box and constraints, no plan limit) exactly as the end of `vbo run` does: on \
a finished run's evaluations.csv with its --seed, it writes that run's selections.csv.\n\n\
Examples:\n  \
    vbo select --scenario scenarios/robot-external.toml --data trials.csv --kappa 2,0,-2 --model-out model.json\n  \
    vbo select --model results/fig1-vbo/model.json --kappa 1.5 --kappa -1.5"
)]
pub(crate) struct SelectArgs {
    /// A model.json written by `vbo fit`, `vbo run` or `--model-out`.
    #[arg(long, conflicts_with_all = ["scenario", "data"], required_unless_present = "scenario")]
    model: Option<PathBuf>,
    /// The scenario the trials of --data belong to (its surrogate, box,
    /// constraints and acquisition restarts).
    #[arg(long, requires = "data")]
    scenario: Option<PathBuf>,
    /// The trials: an evaluations.csv written by `vbo run` or `vbo observe`.
    #[arg(long, requires = "scenario")]
    data: Option<PathBuf>,
    /// The risk attitudes: κ > 0 risk-averse, 0 neutral, κ < 0 risk-seeking;
    /// `--kappa 2,-2` or repeated. Default with --scenario: its
    /// `report.kappas`.
    #[arg(
        long = "kappa",
        value_delimiter = ',',
        required_unless_present = "scenario",
        allow_hyphen_values = true
    )]
    kappas: Vec<f64>,
    /// The seed: with --model, of the random restarts (default 0); with
    /// --scenario, the run's seed, as `vbo run --seed` (default 1).
    #[arg(long)]
    seed: Option<u64>,
    /// --model only: random restarts of the CB maximization (with
    /// --scenario, the scenario's acquisition.restarts).
    #[arg(long, default_value_t = 25, conflicts_with = "scenario", value_parser = restarts_range())]
    restarts: usize,
    /// --scenario only: also write the fitted model here.
    #[arg(long, requires = "scenario")]
    model_out: Option<PathBuf>,
    /// Select by the risk bound −mean − κ·noise std − λ·latent std with
    /// this λ ≥ 0 (ignorance never pays) instead of eq. 19 (with
    /// --scenario, instead of its `report.selection`).
    #[arg(long)]
    ignorance: Option<f64>,
    /// --scenario only: model falls as falls, with this journal column
    /// flagging the failed trials (as `vbo fit --failed-column`), and
    /// select by eq. 19 on the failure mixture.
    #[arg(long, value_name = "COLUMN", requires = "scenario")]
    failed_column: Option<String>,
    /// Write the selections here instead of stdout.
    #[arg(long)]
    out: Option<PathBuf>,
}

pub(crate) fn select(args: SelectArgs) -> anyhow::Result<()> {
    let rule = match args.ignorance {
        Some(ignorance) => {
            vbo::acquisition::check_ignorance(ignorance)?;
            Some(vbo::acquisition::SelectionRule::Risk { ignorance })
        }
        None => None,
    };
    let (model, selections) = match (&args.model, &args.scenario, &args.data) {
        (Some(path), _, _) => {
            let model = Model::load(path)?;
            let mut rng = ChaCha8Rng::seed_from_u64(args.seed.unwrap_or(0));
            let rule = rule.unwrap_or(vbo::acquisition::SelectionRule::Cb);
            let selections =
                optimizer::select_by(&model, rule, &args.kappas, args.restarts, &mut rng)?;
            (model, selections)
        }
        (None, Some(scenario), Some(data)) => {
            let scenario = Scenario::load(scenario)?;
            let kappas = if args.kappas.is_empty() {
                scenario.report().kappas.clone()
            } else {
                args.kappas.clone()
            };
            let (model, selections, torn) = experiment::select_from_journal(
                &scenario,
                data,
                args.seed.unwrap_or(1),
                rule.unwrap_or(scenario.report().selection),
                &kappas,
                args.failed_column.as_deref(),
            )?;
            if let Some(torn) = torn {
                eprintln!(
                    "warning: {}: ignoring an incomplete last line {torn:?}",
                    data.display()
                );
            }
            if let Some(path) = &args.model_out {
                model.save(path)?;
            }
            (model, selections)
        }
        _ => anyhow::bail!("give --model M, or --scenario S with --data CSV"),
    };
    let mut out = output(args.out.as_ref())?;
    experiment::write_selections(&mut out, model.parameters(), &selections)?;
    Ok(())
}

/// `--restarts`, checked before anything is allocated for the starts.
fn restarts_range() -> clap::builder::RangedU64ValueParser<usize> {
    clap::builder::RangedU64ValueParser::new().range(1..=vbo::optim::MAX_STARTS as u64)
}
