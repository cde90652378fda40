//! `vbo study` and `vbo batch`: the comparison study, whole or one shard.

use std::io::IsTerminal;
use std::path::PathBuf;

use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use vbo::acquisition::{check_ignorance, SelectionRule};
use vbo::scenario::Scenario;

#[derive(Args, Debug)]
pub(crate) struct PlanArgs {
    /// The scenario files (or give each with --scenario).
    pub(crate) scenarios: Vec<PathBuf>,
    /// A scenario file, as a flag (repeatable; added after the positional
    /// ones).
    #[arg(long = "scenario", value_name = "SCENARIO")]
    pub(crate) scenario_flags: Vec<PathBuf>,
    /// Seeds: `a..b` (inclusive), `a`, or a comma-separated list.
    #[arg(long, default_value = "1..20")]
    pub(crate) seeds: String,
    /// Methods, comma-separated: vbo, vbo-plus, vbo-mixture,
    /// vbo-plus-mixture, bo, random (vbo-plus: VBO with the flat-fit guard
    /// and the risk EI at κ = 1.5; vbo-mixture: VBO with falls modelled as
    /// falls; vbo-plus-mixture: both).
    #[arg(long, default_value = "vbo,bo,random")]
    pub(crate) methods: String,
    /// The study folder.
    #[arg(long)]
    pub(crate) out: PathBuf,
    /// Pendulum truth: reference grid points per parameter.
    #[arg(long, default_value_t = 20)]
    pub(crate) truth_resolution: usize,
    /// Pendulum truth: episodes per reference grid cell.
    #[arg(long, default_value_t = 100)]
    pub(crate) truth_grid_repeat: usize,
    /// Pendulum truth: episodes per evaluated policy.
    #[arg(long, default_value_t = 100)]
    pub(crate) truth_repeat: usize,
    /// Also score every run's selections by the risk bound
    /// −mean − κ·noise std − λ·latent std at this λ (repeatable), paired
    /// with eq. 19 on the same models.
    #[arg(long = "ignorance")]
    pub(crate) ignorance: Vec<f64>,
    /// Every run evaluates W trials at once, as `vbo run --workers W`
    /// (its files depend only on the seed and W; 1 is the one-at-a-time
    /// run). A study folder holds one W.
    #[arg(long, value_name = "W", default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=1024))]
    pub(crate) workers: u64,
}

#[derive(Args, Debug)]
#[command(after_help = "Example:\n  \
    vbo study scenarios/fig1-synthetic-vbo.toml scenarios/branin-vbo.toml --seeds 1..5 --out results/study\n  \
    vbo study --merge --out results/study")]
pub(crate) struct StudyArgs {
    #[command(flatten)]
    pub(crate) plan: PlanArgs,
    /// Combine the shard-k-of-n folders in --out instead of running.
    #[arg(long)]
    pub(crate) merge: bool,
}

#[derive(Args, Debug)]
#[command(after_help = "Example:\n  \
    vbo batch --scenario scenarios/branin-vbo.toml --seeds 1..20 --shard 1/4 --out results/study")]
pub(crate) struct BatchArgs {
    #[command(flatten)]
    pub(crate) plan: PlanArgs,
    /// Which slice: k/n (1 ≤ k ≤ n), e.g. `$SLURM_ARRAY_TASK_ID/3`.
    #[arg(long)]
    pub(crate) shard: vbo::study::Shard,
}

pub(crate) fn study(plan: PlanArgs, shard: Option<vbo::study::Shard>) -> anyhow::Result<()> {
    use vbo::study::{self, Progress};
    let scenarios = plan
        .scenarios
        .iter()
        .chain(&plan.scenario_flags)
        .map(|p| Scenario::load(p))
        .collect::<Result<Vec<_>, _>>()?;
    let settings = study::Settings {
        seeds: study::parse_seeds(&plan.seeds)?,
        methods: plan
            .methods
            .split(',')
            .map(str::parse)
            .collect::<Result<_, _>>()?,
        truth: study::truth::TruthSettings {
            resolution: plan.truth_resolution,
            grid_repeat: plan.truth_grid_repeat,
            repeat: plan.truth_repeat,
        },
        rules: std::iter::once(Ok(SelectionRule::Cb))
            .chain(plan.ignorance.iter().map(|&ignorance| {
                check_ignorance(ignorance).map(|()| SelectionRule::Risk { ignorance })
            }))
            .collect::<Result<_, _>>()?,
        workers: plan.workers as usize,
    };
    let bar = ProgressBar::new(0);
    bar.set_style(
        ProgressStyle::with_template("{bar:30} run {pos}/{len} {msg} [{elapsed}, eta {eta}]")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    if !std::io::stderr().is_terminal() {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    let report = |event: &Progress| match event {
        Progress::Truth { scenario } if bar.is_hidden() => {
            eprintln!("computing the truth of {scenario}")
        }
        Progress::Truth { scenario } => bar.println(format!("computing the truth of {scenario}")),
        Progress::Planned { total, finished } => {
            bar.set_length(*total as u64);
            bar.set_position(*finished as u64);
            eprintln!("{total} runs, {finished} finished before: skipping those");
        }
        Progress::Run { label, skipped } if !skipped => {
            bar.inc(1);
            bar.set_message(label.clone());
            if bar.is_hidden() {
                eprintln!("finished {label}");
            }
        }
        Progress::Run { .. } => {}
    };
    let outcome = study::run(&scenarios, &settings, &plan.out, shard, &report)?;
    bar.finish_and_clear();
    eprintln!(
        "{} runs ({} run now), tables in {}",
        outcome.tables.runs.len(),
        outcome.ran,
        outcome.dir.display()
    );
    Ok(())
}
