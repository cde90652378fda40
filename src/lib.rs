//! `vbo`: risk-sensitive Bayesian policy search by Variational Bayesian
//! Optimization (Kuindersma, Grupen, Barto, RSS 2012).
//!
//! A variational heteroscedastic Gaussian process (VHGP) learns the expected
//! cost and the cost variance of a policy from a few dozen noisy trials;
//! expected improvement is computed by Gauss-Hermite quadrature; confidence
//! bounds (eq. 19) then pick a risk-averse (κ > 0), neutral (κ = 0) or
//! risk-seeking (κ < 0) policy at runtime with no new trials.
//!
//! # Ask and tell
//!
//! The [`Optimizer`] is Algorithm 1 one trial at a time: [`Optimizer::suggest`]
//! fits the surrogate and returns the next policy, [`Optimizer::observe`]
//! records its cost. It is configured by [`OptimizerSettings`], built in code
//! (below) or read from a scenario file ([`Scenario`]); it knows nothing of
//! files, objectives or robots. [`Optimizer::suggest_batch`] hands out
//! several policies for trials run at once, believing the ones still
//! pending (the kriging believer, plus a local penalty on EI: see
//! [`surrogate::believer`] and [`acquisition::penalty`] for why both).
//!
//! ```
//! use vbo::{Optimizer, OptimizerSettings, Selection};
//!
//! // Fig. 1's problem: two minima of equal mean, the right one loud.
//! let cost = |x: f64, noise: f64| {
//!     let bump = |c: f64, w: f64| (-(x - c).powi(2) / (2.0 * w * w)).exp();
//!     let std = 0.05 + 0.5 / (1.0 + (-(x - 0.55) / 0.04).exp());
//!     1.5 - bump(0.3, 0.15).max(bump(0.75, 0.1)) + std * noise
//! };
//! let settings = OptimizerSettings::builder()
//!     .parameter("x", 0.0, 1.0)
//!     .phase(Selection::Random, 10)
//!     .phase(Selection::Ei { xi: 1.0, epsilon: 0.25 }, 5)
//!     .build()?;
//! let mut optimizer = Optimizer::new(settings, 1);
//! for i in 0..15 {
//!     let suggestion = optimizer.suggest()?;
//!     // A deterministic stand-in for the trial's noise.
//!     let noise = ((i * 7919) % 13) as f64 / 6.0 - 1.0;
//!     optimizer.observe(&suggestion.theta, cost(suggestion.theta[0], noise))?;
//! }
//! let model = optimizer.fit()?;
//! for choice in optimizer.select(&model, &[2.0, -2.0])? {
//!     assert!((0.0..=1.0).contains(&choice.theta[0]));
//!     println!("κ = {}: x = {:.3}, mean {:.3}, std {:.3}",
//!         choice.kappa, choice.theta[0], choice.mean, choice.std);
//! }
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! # The map
//!
//! Dependencies point down: the core never looks up at the shell, and
//! `default-features = false` builds the core and the run machinery with
//! NLopt alone (no command line, figures or ODE).
//!
//! | folder | owns |
//! | --- | --- |
//! | [`space`] | the policy space Θ: parameters, boxes, linear constraints, feasibility, the SLSQP setup |
//! | [`optim`] | the safe NLopt wrapper: SLSQP with bounds, linear constraints, gradients, restarts |
//! | [`design`] | space-filling designs (a Latin hypercube) for the random phases |
//! | [`durable`] | durable file replacement, whole or not at all (`model.json`, summaries) |
//! | [`acquisition`] | EI (closed form and Gauss-Hermite, eq. 12-14), CB (eq. 19), the risk bound (noise vs ignorance), ERI, their maximization, CB on the failure mixture |
//! | [`surrogate`] | the models: kernel, hyperpriors (eq. 18), GP, VHGP (eq. 1-10), fit, `model.json`, fit diagnostics (closed-form leave-one-out), the GP classifier of failures, the failure cost regressed on the policy, and the failure mixture |
//! | [`optimizer`] | [`OptimizerSettings`] and the ask/tell [`Optimizer`] (Algorithm 1) |
//! | — core above, shell below — | |
//! | [`objective`] | what a trial runs: the [`Objective`] trait, one file per kind |
//! | `sim` (feature `sim`) | ODE's RAII wrappers, the pendulum and the uBot |
//! | [`scenario`] | scenario files: TOML to a validated [`Scenario`] |
//! | [`experiment`] | the executor (`vbo run`), the hand-run path ([`experiment::hand`]: `suggest`, `observe`, `select --scenario`), ask/tell sessions over a journal ([`experiment::session`], the Python API's), the journal, grids, data tables |
//! | [`study`] | the comparison study over many runs, shardable |
//! | `plot` (feature `plot`) | the figures |
//! | `src/main.rs`, `src/cli/` (feature `cli`) | the command line: parse, call, print |
//! | `src/python/` (feature `python`) | the Python module (maturin, `pyproject.toml`): convert, call `experiment::session` |
//!
//! How a trial flows, in one direction: [`Scenario::load`] validates a file
//! into [`OptimizerSettings`] and an [`Objective`]; [`experiment::run`] asks
//! the optimizer for θ, runs the objective with the trial's own random
//! stream, appends the row to `evaluations.csv` through
//! [`experiment::journal`] (fsync'd before the next trial), and tells the
//! optimizer the cost. At the end it fits the final model (`model.json`),
//! writes the κ selections (`selections.csv`) and, with `report.trials`,
//! their fresh trials and the calibration report (`calibration.csv`).
//!
//! Reference: the scenario keys, the file contracts and the error catalogue
//! are in [`reference`](mod@reference).

pub mod acquisition;
pub mod design;
pub mod durable;
pub mod experiment;
pub mod objective;
pub mod optim;
pub mod optimizer;
#[cfg(feature = "plot")]
pub mod plot;
#[cfg(feature = "python")]
mod python;
pub mod reference;
pub mod scenario;
#[cfg(feature = "sim")]
pub mod sim;
pub mod space;
pub mod study;
pub mod surrogate;

pub use objective::{Objective, ObjectiveError, Trial};
pub use optimizer::{
    BoError, FailurePolicy, Optimizer, OptimizerSettings, RiskSelection, Selection, SettingsError,
    Suggestion,
};
pub use scenario::{Scenario, ScenarioError};
pub use space::{Parameter, Space};
pub use surrogate::model::{Model, ModelError, SurrogateKind};

/// Versions of the native libraries, for `vbo --version`.
pub mod build_info {
    /// The vbo version (from Cargo.toml).
    pub const VBO: &str = env!("CARGO_PKG_VERSION");
    /// The NLopt version pkg-config reported at build time.
    pub const NLOPT_BUILD: &str = env!("VBO_NLOPT_BUILD_VERSION");
    /// The ODE version pkg-config reported at build time.
    pub const ODE_BUILD: &str = env!("VBO_ODE_BUILD_VERSION");
    /// ODE's floating-point type from ode.pc (`dDOUBLE`).
    pub const ODE_PRECISION: &str = env!("VBO_ODE_PRECISION");

    /// The multi-line text `vbo --version` prints.
    #[cfg(feature = "sim")]
    pub fn long_version() -> String {
        format!(
            "{VBO}\nNLopt {NLOPT_BUILD} (built against), {} (running)\nODE {ODE_BUILD} (built against, {ODE_PRECISION}); configuration: {}",
            crate::optim::nlopt_runtime_version(),
            crate::sim::ode::configuration(),
        )
    }
}
