//! Acquisition: how good a policy would be to try next (expected
//! improvement, eq. 5 and 12-14; expected risk improvement; the risk EI,
//! aimed at the target the risk rule selects by) or to run (the
//! confidence bound of eq. 19), scored on a [`Surrogate`] in model space.
//!
//! A [`Criterion`] is a closed set of settings; [`Acquisition`] binds one to
//! a fitted surrogate (finding `μ_best`, building the quadrature rule) and
//! scores policies with analytic gradients in `z`; [`maximize`],
//! [`select_cb`] and [`select_by`] search the box with SLSQP from random
//! restarts.
//!
//! Risk and ignorance. The predictive variance of eq. 19 is the sum of two
//! spreads: the cost's own noise `exp(μ* + σ*²/2)` (what the VHGP's `g`
//! learns: *risk*) and the latent variance `c*²` of eq. 8-10 (the model's
//! uncertainty about the mean: *ignorance*). Eq. 19 with `κ < 0` rewards
//! both, so far from the data it picks the box corner the model knows
//! nothing about (issue #20: predicted std 16× the realized one on the
//! pendulum). [`SelectionRule::Risk`] keeps the two apart: κ acts on the
//! noise std alone and the latent std is always a penalty.
//!
//! Scale: `ξ` and `ξ₀` are in units of the cost kernel's signal std σ_f
//! ([`Surrogate::cost_signal_std`]), so the same setting means the same on
//! any cost scale. The `κ (s_best − s*)` part of ERI is already in cost
//! units and is not scaled.

mod improvement;
mod maximize;
pub mod mixture;
pub mod penalty;
mod quadrature;
mod spread;

pub use improvement::{
    log_expected_improvement, log_gaussian_improvement, psi, GaussianImprovement, LogImprovement,
    Psi,
};
pub use maximize::{
    maximize, maximize_excluding, select_by, select_cb, Choice, Selection, BEST_STARTS,
};
pub use penalty::{exclusions, Exclusion};
pub use quadrature::HermiteRule;
use spread::std_with_gradient;
pub use spread::Spread;

use crate::optim::OptimError;
use crate::surrogate::{Prediction, PredictionGradient, Surrogate};

/// The default Gauss-Hermite node count for the VHGP EI and ERI: the
/// smallest count in `tests/acquisition_ei.rs`'s sweep (8 to 200) that
/// matches a brute-force integral of eq. 12 to 1e-6 relative over its whole
/// grid (749 points, EI from 1.4e-8 to 10, σ*² up to 4): 2.8e-7 measured.
/// 64 nodes reach 1.4e-6, 32 nodes 6.7e-4; the worst case is always the
/// bimodal integrand at m = −3, c*² = 0.3, μ* = −8, σ*² = 4.
pub const DEFAULT_NODES: usize = 80;

/// What to maximize, with its settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Criterion {
    /// Closed-form EI of the homoscedastic GP (eq. 5), with
    /// `s² = c*² + e^{μ*}` (the GP's `μ* = ln σ_n²`, `σ*² = 0`; on a VHGP
    /// this is the plug-in EI that ignores `σ*²`).
    GpEi { xi: f64 },
    /// EI of the VHGP's non-Gaussian predictive (eq. 12), by `nodes`-point
    /// Gauss-Hermite quadrature (eq. 13).
    VhgpEi { xi: f64, nodes: usize },
    /// The confidence bound `−E[Ĵ*] − κ s*` (eq. 19), `s*² = V[Ĵ*]`:
    /// `κ > 0` risk-averse, `κ < 0` risk-seeking.
    Cb { kappa: f64 },
    /// The risk bound `−E[Ĵ*] − κ n* − λ c*` with the noise std
    /// `n* = √exp(μ* + σ*²/2)` and the latent std `c* = √c*²`: eq. 19 with
    /// κ on the cost's own noise only, and the model's ignorance a penalty
    /// (`λ ≥ 0`) for either sign of κ (see [`SelectionRule::Risk`]).
    Risk { kappa: f64, ignorance: f64 },
    /// Expected risk improvement: the VHGP EI (eq. 12) with
    /// `ξ = κ (s_best − s*) + ξ₀`, `μ_best` and `s_best` at the evaluated
    /// policy minimizing `μ + κ s`. At `κ = 0` it is [`Criterion::VhgpEi`].
    Eri { kappa: f64, xi0: f64, nodes: usize },
    /// Risk EI: expected improvement of the risk target `J_κ = f + κ n*`
    /// that [`SelectionRule::Risk`] selects on, over the latent spread
    /// alone: `c* ψ(m / c*)` with `m = J_best − a* − κ n* + ξ σ_f` and
    /// `J_best` the least `a + κ n` among the evaluated policies. Where
    /// eq. 12 counts the cost's noise as a chance of improvement, this
    /// counts it as the risk it is (κ > 0 shuns it, κ < 0 seeks it), and
    /// only the model's ignorance of the mean is explored.
    RiskEi { kappa: f64, xi: f64 },
}

impl Criterion {
    /// VHGP EI with [`DEFAULT_NODES`]. Hidden from the docs: public only
    /// for benches/acquisition.rs, a separate crate (the library builds
    /// [`Criterion::VhgpEi`] from a phase's settings).
    #[doc(hidden)]
    pub fn vhgp_ei(xi: f64) -> Self {
        Self::VhgpEi {
            xi,
            nodes: DEFAULT_NODES,
        }
    }

    /// ERI with [`DEFAULT_NODES`].
    pub fn eri(kappa: f64, xi0: f64) -> Self {
        Self::Eri {
            kappa,
            xi0,
            nodes: DEFAULT_NODES,
        }
    }

    /// The criterion's name, for messages.
    pub fn name(&self) -> &'static str {
        match self {
            Self::GpEi { .. } => "GP EI",
            Self::VhgpEi { .. } => "VHGP EI",
            Self::Cb { .. } => "CB",
            Self::Risk { .. } => "risk bound",
            Self::Eri { .. } => "ERI",
            Self::RiskEi { .. } => "risk EI",
        }
    }

    fn check(&self) -> Result<(), AcquisitionError> {
        let finite = |setting: &'static str, value: f64| {
            if value.is_finite() {
                Ok(())
            } else {
                Err(AcquisitionError::InvalidSetting {
                    criterion: self.name(),
                    setting,
                    value,
                })
            }
        };
        let kappa_range = |kappa: f64| {
            finite("kappa", kappa)?;
            if kappa.abs() > MAX_KAPPA {
                return Err(AcquisitionError::KappaRange {
                    criterion: self.name(),
                    kappa,
                });
            }
            Ok(())
        };
        match *self {
            Self::GpEi { xi } | Self::VhgpEi { xi, .. } => finite("xi", xi),
            Self::Cb { kappa } => kappa_range(kappa),
            Self::Risk { kappa, ignorance } => {
                kappa_range(kappa)?;
                check_ignorance(ignorance)
            }
            Self::Eri { kappa, xi0, .. } => kappa_range(kappa).and(finite("xi0", xi0)),
            Self::RiskEi { kappa, xi } => kappa_range(kappa).and(finite("xi", xi)),
        }
    }
}

/// How the runtime selection (section III.B) scores a policy at one κ.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum SelectionRule {
    /// The paper's confidence bound, eq. 19 as written: `−E[Ĵ*] − κ s*`
    /// with `s*² = c*² + exp(μ* + σ*²/2)`. The default, and what the
    /// paper's figures use.
    #[default]
    Cb,
    /// `−E[Ĵ*] − κ n* − λ c*` ([`Criterion::Risk`]): κ weighs the cost's
    /// noise std `n*`, and the latent std `c*` costs `λ` per unit for every
    /// κ, so a risk-seeking selection looks for policies whose *cost* is
    /// spread, not for the model's blind spots. λ = 0 is eq. 19's mean and
    /// noise with the model's uncertainty ignored.
    Risk { ignorance: f64 },
}

/// The ignorance weight λ of [`SelectionRule::Risk`] when a scenario or
/// `vbo select` names none. Chosen on the study's seeds 1-20 (STUDY.md,
/// "Risk, not ignorance"): one latent std costs as much as one noise std
/// buys at κ = −1.
pub const DEFAULT_IGNORANCE: f64 = 1.0;

/// The largest λ [`SelectionRule::Risk`] takes; like [`MAX_KAPPA`], beyond
/// it the mean weighs nothing and the optimizer's tolerances fail.
pub const MAX_IGNORANCE: f64 = 100.0;

/// Checks an ignorance weight: finite and in `[0, MAX_IGNORANCE]` (a
/// negative λ would reward ignorance, which the rule exists to prevent).
pub fn check_ignorance(ignorance: f64) -> Result<(), AcquisitionError> {
    if ignorance.is_finite() && (0.0..=MAX_IGNORANCE).contains(&ignorance) {
        Ok(())
    } else {
        Err(AcquisitionError::Ignorance(ignorance))
    }
}

impl SelectionRule {
    /// The criterion this rule maximizes at `kappa`.
    pub fn criterion(&self, kappa: f64) -> Criterion {
        match *self {
            Self::Cb => Criterion::Cb { kappa },
            Self::Risk { ignorance } => Criterion::Risk { kappa, ignorance },
        }
    }
}

/// The largest |κ| a confidence bound takes. At |κ| = 100 the mean already
/// weighs a hundredth of the std, so larger values select nothing new; they
/// only scale the criterion toward overflow and the optimizer's tolerances
/// toward failure (`vbo select --kappa 1e10` exhausted SLSQP's iterations).
pub const MAX_KAPPA: f64 = 100.0;

/// Why a criterion cannot be scored or maximized.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum AcquisitionError {
    #[error("{criterion}: {setting} must be finite, got {value:?}")]
    InvalidSetting {
        criterion: &'static str,
        setting: &'static str,
        value: f64,
    },
    #[error("{criterion}: κ = {kappa:?} is outside [-{max:?}, {max:?}]", max = MAX_KAPPA)]
    KappaRange { criterion: &'static str, kappa: f64 },
    #[error("the ignorance weight λ must be finite and in [0, {max:?}], got {0:?}", max = MAX_IGNORANCE)]
    Ignorance(f64),
    #[error("a Gauss-Hermite rule needs 2 to {max} nodes, got {nodes}")]
    NodeCount { nodes: usize, max: usize },
    #[error("{criterion} needs μ_best, but the surrogate has no evaluated policies")]
    NoEvaluations { criterion: &'static str },
    #[error("the cost signal std σ_f must be finite and positive, got {0}")]
    SignalStd(f64),
    #[error("{what} has {got} coordinates, the surrogate has {expected}")]
    Dimension {
        what: &'static str,
        expected: usize,
        got: usize,
    },
    #[error("the surrogate predicted a non-finite {quantity} at z = {at:?}")]
    NonFinitePrediction {
        quantity: &'static str,
        at: Vec<f64>,
    },
    #[error("SLSQP: {0}")]
    Optim(#[from] OptimError),
}

/// The evaluated policy that sets the bar: `μ_best` (and `s_best` for ERI).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Incumbent {
    /// Its row in [`Surrogate::training_inputs`].
    pub index: usize,
    /// `μ_best`: its predicted mean `a`.
    pub mean: f64,
    /// `s_best`: its predicted std `√V[Ĵ]` (for the risk EI, its noise
    /// std `n`, the spread its target weighs).
    pub std: f64,
}

/// What a criterion needs beyond the surrogate, computed once.
#[derive(Debug, Clone)]
enum Prepared {
    /// EI and ERI: margin `m = μ_best − a* + κ (s_best − s*) + ξ σ_f`
    /// (κ = 0 for EI), integrated with `rule`.
    Improvement {
        rule: HermiteRule,
        incumbent: Incumbent,
        kappa: f64,
        xi: f64,
        /// False for the GP EI, which integrates at `σ*² = 0`.
        noise_var: bool,
    },
    /// Risk EI: margin `m = J_best − a* − κ n* + ξ σ_f` over `c*`, with
    /// `J_best = incumbent.mean + κ incumbent.std`.
    RiskImprovement {
        incumbent: Incumbent,
        kappa: f64,
        xi: f64,
    },
    /// CB: `−a* − κ s*`.
    Bound { kappa: f64 },
    /// The risk bound: `−a* − κ n* − λ c*`.
    Risk { kappa: f64, ignorance: f64 },
}

/// A criterion bound to a surrogate: scores policies in model space.
pub struct Acquisition<'s> {
    surrogate: &'s dyn Surrogate,
    criterion: Criterion,
    prepared: Prepared,
    /// The pending policies' balls ([`penalty`]); empty outside a batch.
    exclusions: Vec<Exclusion>,
}

impl<'s> Acquisition<'s> {
    /// Checks the settings, finds the incumbent among the evaluated
    /// policies and builds the quadrature rule.
    pub fn new(
        surrogate: &'s dyn Surrogate,
        criterion: &Criterion,
    ) -> Result<Self, AcquisitionError> {
        criterion.check()?;
        let signal_std = || {
            let sigma_f = surrogate.cost_signal_std();
            if sigma_f.is_finite() && sigma_f > 0.0 {
                Ok(sigma_f)
            } else {
                Err(AcquisitionError::SignalStd(sigma_f))
            }
        };
        let improvement = |rule: HermiteRule, kappa: f64, xi: f64, noise_var: bool| {
            Ok::<_, AcquisitionError>(Prepared::Improvement {
                rule,
                incumbent: incumbent(surrogate, kappa, Spread::total, criterion.name())?,
                kappa,
                xi: xi * signal_std()?,
                noise_var,
            })
        };
        let prepared = match *criterion {
            Criterion::GpEi { xi } => improvement(HermiteRule::point(), 0.0, xi, false)?,
            Criterion::VhgpEi { xi, nodes } => {
                improvement(HermiteRule::new(nodes)?, 0.0, xi, true)?
            }
            Criterion::Eri { kappa, xi0, nodes } => {
                improvement(HermiteRule::new(nodes)?, kappa, xi0, true)?
            }
            Criterion::RiskEi { kappa, xi } => Prepared::RiskImprovement {
                incumbent: incumbent(surrogate, kappa, Spread::noise, criterion.name())?,
                kappa,
                xi: xi * signal_std()?,
            },
            Criterion::Cb { kappa } => Prepared::Bound { kappa },
            Criterion::Risk { kappa, ignorance } => Prepared::Risk { kappa, ignorance },
        };
        Ok(Self {
            surrogate,
            criterion: *criterion,
            prepared,
            exclusions: Vec::new(),
        })
    }

    /// The same acquisition with EI, ERI and the risk EI multiplied by the
    /// local penalties of `exclusions`, and CB and the risk bound through a
    /// softplus times the same penalties (see [`penalty`]).
    pub fn excluding(mut self, exclusions: Vec<Exclusion>) -> Self {
        self.exclusions = exclusions;
        self
    }

    /// The criterion being scored.
    pub fn criterion(&self) -> &Criterion {
        &self.criterion
    }

    /// The surrogate being scored on.
    pub fn surrogate(&self) -> &'s dyn Surrogate {
        self.surrogate
    }

    /// `μ_best` (and `s_best`) for EI, ERI and the risk EI; `None` for CB
    /// and the risk bound.
    pub fn incumbent(&self) -> Option<Incumbent> {
        match &self.prepared {
            Prepared::Improvement { incumbent, .. }
            | Prepared::RiskImprovement { incumbent, .. } => Some(*incumbent),
            Prepared::Bound { .. } | Prepared::Risk { .. } => None,
        }
    }

    /// The criterion's value at `z`: EI (in model cost units, possibly
    /// underflowed to 0 far from the data) or CB; beside pending policies
    /// the penalized value (`softplus(CB) Π φ_j` for the bounds).
    pub fn score(&self, z: &[f64]) -> Result<f64, AcquisitionError> {
        self.score_with_gradient(z).map(|(value, _)| value)
    }

    /// The criterion's value at `z` and its gradient in `z`. Hidden from
    /// the docs: public only for benches/acquisition.rs, a separate crate
    /// ([`maximize`] uses [`Acquisition::objective`]).
    #[doc(hidden)]
    pub fn score_with_gradient(&self, z: &[f64]) -> Result<(f64, Vec<f64>), AcquisitionError> {
        let mut gradient = vec![0.0; z.len()];
        let objective = self.objective(z, &mut gradient)?;
        if self.is_log() {
            let value = objective.exp();
            gradient.iter_mut().for_each(|g| *g *= value);
            Ok((value, gradient))
        } else {
            Ok((objective, gradient))
        }
    }

    /// What [`maximize`] maximizes, with its gradient written to
    /// `gradient`: `ln EI` for EI, ERI and the risk EI (same maximizer, but it stays
    /// finite and sloped where EI underflows), CB and the risk bound
    /// themselves; beside pending policies each with the log penalties
    /// added, the bounds through `ln softplus` ([`penalty`]).
    pub fn objective(&self, z: &[f64], gradient: &mut [f64]) -> Result<f64, AcquisitionError> {
        let dim = self.surrogate.dim();
        for (what, got) in [
            ("the point", z.len()),
            ("the gradient buffer", gradient.len()),
        ] {
            if got != dim {
                return Err(AcquisitionError::Dimension {
                    what,
                    expected: dim,
                    got,
                });
            }
        }
        let (p, dp) = self.surrogate.predict_with_gradient(z);
        check_prediction(&p, Some(&dp), z, dim)?;
        match &self.prepared {
            Prepared::Bound { kappa } => {
                let (s, ds) = std_with_gradient(&p, &dp);
                for (g, (da, ds)) in gradient.iter_mut().zip(dp.latent_mean.iter().zip(&ds)) {
                    *g = -da - kappa * ds;
                }
                Ok(self.bounded(-p.latent_mean - kappa * s, z, gradient))
            }
            Prepared::Risk { kappa, ignorance } => {
                let spread = Spread::with_gradient(&p, &dp);
                for (d, g) in gradient.iter_mut().enumerate() {
                    *g = -dp.latent_mean[d]
                        - kappa * spread.d_noise_std[d]
                        - ignorance * spread.d_latent_std[d];
                }
                let value =
                    -p.latent_mean - kappa * spread.noise_std - ignorance * spread.latent_std;
                Ok(self.bounded(value, z, gradient))
            }
            Prepared::Improvement {
                rule,
                incumbent,
                kappa,
                xi,
                noise_var,
            } => {
                let (s, ds) = std_with_gradient(&p, &dp);
                let margin = incumbent.mean - p.latent_mean + kappa * (incumbent.std - s) + xi;
                let noise_log_var = if *noise_var { p.noise_log_var } else { 0.0 };
                let ln = log_expected_improvement(
                    margin,
                    p.latent_var,
                    p.noise_log_mean,
                    noise_log_var,
                    rule,
                );
                let d_noise_log_var = if *noise_var { ln.d_noise_log_var } else { 0.0 };
                for (d, g) in gradient.iter_mut().enumerate() {
                    let d_margin = -dp.latent_mean[d] - kappa * ds[d];
                    *g = ln.d_margin * d_margin
                        + ln.d_latent_var * dp.latent_var[d]
                        + ln.d_noise_log_mean * dp.noise_log_mean[d]
                        + d_noise_log_var * dp.noise_log_var[d];
                }
                Ok(self.penalized(ln.ln, z, gradient))
            }
            Prepared::RiskImprovement {
                incumbent,
                kappa,
                xi,
            } => {
                let spread = Spread::with_gradient(&p, &dp);
                let target_best = incumbent.mean + kappa * incumbent.std;
                let margin = target_best - p.latent_mean - kappa * spread.noise_std + xi;
                let ln = log_gaussian_improvement(margin, spread.latent_std);
                for (d, g) in gradient.iter_mut().enumerate() {
                    let d_margin = -dp.latent_mean[d] - kappa * spread.d_noise_std[d];
                    *g = ln.d_margin * d_margin + ln.d_std * spread.d_latent_std[d];
                }
                Ok(self.penalized(ln.ln, z, gradient))
            }
        }
    }

    /// `ln EI` with the pending policies' log penalties added (and their
    /// gradient added to `gradient`); `ln EI` itself outside a batch.
    fn penalized(&self, ln_ei: f64, z: &[f64], gradient: &mut [f64]) -> f64 {
        if self.exclusions.is_empty() {
            ln_ei
        } else {
            ln_ei + penalty::log_penalty(&self.exclusions, z, gradient)
        }
    }

    /// A bound (CB, the risk bound) as it is outside a batch; beside
    /// pending policies `ln softplus(bound)` plus their log penalties
    /// ([`penalty::penalized_bound`]; model costs are in units of the
    /// training costs' std already), `gradient` transformed to match.
    fn bounded(&self, bound: f64, z: &[f64], gradient: &mut [f64]) -> f64 {
        if self.exclusions.is_empty() {
            bound
        } else {
            penalty::penalized_bound(&self.exclusions, bound, 1.0, z, gradient)
        }
    }

    /// Whether [`Acquisition::objective`] is a log (of EI, or of a
    /// batch member's penalized bound) rather than the score itself.
    fn is_log(&self) -> bool {
        match self.prepared {
            Prepared::Improvement { .. } | Prepared::RiskImprovement { .. } => true,
            Prepared::Bound { .. } | Prepared::Risk { .. } => !self.exclusions.is_empty(),
        }
    }
}

/// The evaluated policy minimizing `a + κ spread(p)` (ties to the first),
/// `spread` being `s` for EI and ERI, `n` for the risk EI.
fn incumbent(
    surrogate: &dyn Surrogate,
    kappa: f64,
    spread: fn(&Prediction) -> f64,
    criterion: &'static str,
) -> Result<Incumbent, AcquisitionError> {
    let dim = surrogate.dim();
    let mut best: Option<(f64, Incumbent)> = None;
    for (index, z) in surrogate.training_inputs().iter().enumerate() {
        if z.len() != dim {
            return Err(AcquisitionError::Dimension {
                what: "an evaluated policy",
                expected: dim,
                got: z.len(),
            });
        }
        let p = surrogate.predict(z);
        check_prediction(&p, None, z, dim)?;
        let std = spread(&p);
        let rank = p.latent_mean + kappa * std;
        if best.as_ref().is_none_or(|(r, _)| rank < *r) {
            best = Some((
                rank,
                Incumbent {
                    index,
                    mean: p.latent_mean,
                    std,
                },
            ));
        }
    }
    best.map(|(_, i)| i)
        .ok_or(AcquisitionError::NoEvaluations { criterion })
}

fn check_prediction(
    p: &Prediction,
    dp: Option<&PredictionGradient>,
    z: &[f64],
    dim: usize,
) -> Result<(), AcquisitionError> {
    let fail = |quantity| {
        Err(AcquisitionError::NonFinitePrediction {
            quantity,
            at: z.to_vec(),
        })
    };
    for (quantity, value) in [
        ("latent mean", p.latent_mean),
        ("latent variance", p.latent_var),
        ("noise log mean", p.noise_log_mean),
        ("noise log variance", p.noise_log_var),
    ] {
        if !value.is_finite() {
            return fail(quantity);
        }
    }
    if let Some(dp) = dp {
        for (quantity, g) in [
            ("latent mean gradient", &dp.latent_mean),
            ("latent variance gradient", &dp.latent_var),
            ("noise log mean gradient", &dp.noise_log_mean),
            ("noise log variance gradient", &dp.noise_log_var),
        ] {
            if g.len() != dim {
                return Err(AcquisitionError::Dimension {
                    what: "a prediction gradient",
                    expected: dim,
                    got: g.len(),
                });
            }
            if g.iter().any(|v| !v.is_finite()) {
                return fail(quantity);
            }
        }
    }
    Ok(())
}
