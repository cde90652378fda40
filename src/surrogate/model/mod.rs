//! The fitted model in the user's units, and its file `model.json`.
//!
//! The surrogates work in model space: inputs scaled to the unit box by the
//! parameter bounds (`z = (θ − offset) / scale`, offset = lower bound, scale
//! = upper − lower) and costs standardized (`y_model = (y − mean) / std`, the
//! sample mean and standard deviation; a constant cost uses std = 1). That
//! makes the default hyperpriors (eq. 18) and the clamped boxes meaningful
//! for any problem. This type converts both ways, so the user only ever sees
//! original units, while the acquisition scores in model space through
//! [`Model::surrogate`].
//!
//! `model.json` holds everything needed to recompute every prediction (see
//! [its contract](crate::reference::files#modeljson)): the data in original
//! units, both transforms, the model-space hyperparameters, Λ, the jitter,
//! the priors, F and F̂, and the version.

mod failures;
mod file;
mod warm;

pub use failures::Failures;
pub use warm::WarmStart;

use std::path::PathBuf;

use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::surrogate::believer::{Believer, Latent};
use crate::surrogate::classifier::ClassifierError;
use crate::surrogate::fit::{self, DataError, FitSettings, MAX_JITTER};
use crate::surrogate::gp::{Gp, GpError};
use crate::surrogate::kernel::SquaredExponential;
use crate::surrogate::prior::Priors;
use crate::surrogate::vhgp::{Layout, Vhgp, VhgpError};
use crate::surrogate::Surrogate;

/// Which surrogate a model uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SurrogateKind {
    /// The variational heteroscedastic GP (VBO).
    Vhgp,
    /// The homoscedastic GP (standard BO).
    Gp,
}

impl std::str::FromStr for SurrogateKind {
    type Err = ModelError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "vhgp" => Ok(Self::Vhgp),
            "gp" => Ok(Self::Gp),
            other => Err(ModelError::UnknownSurrogate(other.to_owned())),
        }
    }
}

/// A linear inequality on the policy parameters in original units,
/// `a·θ ≤ b` (e.g. the ordering `θ_left − θ_right ≤ 0`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinearConstraint {
    pub a: Vec<f64>,
    pub b: f64,
}

impl LinearConstraint {
    /// The same constraint on z: `a·(offset + scale∘z) ≤ b` is
    /// `(a∘scale)·z ≤ b − a·offset`.
    pub fn to_model_space(&self, t: &InputTransform) -> LinearConstraint {
        LinearConstraint {
            a: self.a.iter().zip(&t.scale).map(|(a, s)| a * s).collect(),
            b: self.b
                - self
                    .a
                    .iter()
                    .zip(&t.offset)
                    .map(|(a, o)| a * o)
                    .sum::<f64>(),
        }
    }
}

/// `z = (θ − offset) / scale`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InputTransform {
    pub offset: Vec<f64>,
    pub scale: Vec<f64>,
}

/// `y_model = (y − mean) / std`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputTransform {
    pub mean: f64,
    pub std: f64,
}

/// A prediction in original cost units (the columns of `vbo predict`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OriginalPrediction {
    /// E\[Ĵ*\].
    pub mean: f64,
    /// V\[Ĵ*\] = c*² + exp(μ* + σ*²/2): model uncertainty plus the noise.
    pub var: f64,
    /// √V\[Ĵ*\].
    pub std: f64,
    /// a*.
    pub latent_mean: f64,
    /// c*².
    pub latent_var: f64,
    /// μ*: the mean of the log noise variance, in original cost units
    /// (μ*_model + 2 log std_y).
    pub noise_log_mean: f64,
    /// σ*²: the variance of the log noise variance (unit-free).
    pub noise_log_var: f64,
}

impl OriginalPrediction {
    /// The noise std the model predicts at θ: √E\[r*\] with log r* ~
    /// N(μ*, σ*²), so E\[r*\] = exp(μ* + σ*²/2) (the log-normal mean, the
    /// noise term of V\[Ĵ*\] in eq. 8) and √E\[r*\] = exp(μ*/2 + σ*²/4).
    /// It is the std the noise adds to the cost, consistent with the other
    /// columns: `var = latent_var + noise_std²`. (It is not E\[√r*\] =
    /// exp(μ*/2 + σ*²/8), the mean of the noise std, which is smaller.)
    pub fn noise_std(&self) -> f64 {
        (0.5 * self.noise_log_mean + 0.25 * self.noise_log_var).exp()
    }
}

/// Why a model could not be fitted, loaded or saved.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error("unknown surrogate {0:?}: expected \"vhgp\" or \"gp\"")]
    UnknownSurrogate(String),
    #[error("bad training data: {0}")]
    Data(#[from] DataError),
    #[error("{names} parameter names for {dim} parameter columns")]
    NameCount { names: usize, dim: usize },
    #[error("parameter name {0:?} is empty, repeated, or holds a comma, quote or line break")]
    BadName(String),
    #[error("{bounds} bounds for {dim} parameters")]
    BoundCount { bounds: usize, dim: usize },
    #[error("bounds of parameter {name:?}: [{lower:?}, {upper:?}] must be finite with lower < upper and a finite width")]
    Bounds {
        name: String,
        lower: f64,
        upper: f64,
    },
    #[error("constraint {index}: needs {dim} finite coefficients and a finite bound")]
    Constraint { index: usize, dim: usize },
    #[error("VHGP: {0}")]
    Vhgp(#[from] VhgpError),
    #[error("GP: {0}")]
    Gp(#[from] GpError),
    #[error("the classifier of failures: {0}")]
    Classifier(#[from] ClassifierError),
    #[error("{flags} failure flags for {trials} trials")]
    FlagCount { flags: usize, trials: usize },
    #[error("{ok} trials did not fail and {failed} did: the cost model needs at least 2 that did not fail")]
    TooFewSuccesses { ok: usize, failed: usize },
    #[error("cannot read or write {path}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path} is not a valid model file")]
    Json {
        path: PathBuf,
        source: serde_json::Error,
    },
    #[error("cannot write the model as JSON: {0}")]
    Serialize(serde_json::Error),
    #[error("inconsistent model file: {0}")]
    Inconsistent(String),
    #[error("bounds {0:?}: expected lo:hi,lo:hi,… with two numbers per parameter")]
    BoundsSyntax(String),
    #[error("cannot believe {pending} pending trials: a prediction there is not finite, or the covariance with them is not positive definite even with jitter {jitter:e}", jitter = MAX_JITTER)]
    Believer { pending: usize },
}

/// The fitted surrogate.
#[derive(Debug, Clone)]
pub(crate) enum Fitted {
    Vhgp(Vhgp),
    Gp(Gp),
}

/// A fitted model: the data, the transforms and the surrogate.
#[derive(Debug, Clone)]
pub struct Model {
    parameters: Vec<String>,
    bounds: Vec<(f64, f64)>,
    constraints: Vec<LinearConstraint>,
    x: Vec<Vec<f64>>,
    y: Vec<f64>,
    input: InputTransform,
    output: OutputTransform,
    fitted: Fitted,
    /// The failed trials and the classifier of failures, for a model fitted
    /// with failure flags ([`Model::fit_with_failures`]).
    failures: Option<Failures>,
}

impl Model {
    /// Fits a surrogate of `kind` to the trials `x` (N×D, original units)
    /// with costs `y`, for parameters named `parameters` inside `bounds`
    /// (which define the unit box of model space).
    #[allow(clippy::too_many_arguments)]
    pub fn fit<R: Rng + ?Sized>(
        kind: SurrogateKind,
        parameters: Vec<String>,
        bounds: &[(f64, f64)],
        constraints: Vec<LinearConstraint>,
        x: &[Vec<f64>],
        y: &[f64],
        settings: &FitSettings,
        rng: &mut R,
    ) -> Result<Model, ModelError> {
        Self::fit_from(
            None,
            kind,
            parameters,
            bounds,
            constraints,
            x,
            y,
            settings,
            rng,
        )
    }

    /// [`Model::fit`] with one more start: `warm`, an earlier fit's optimum
    /// ([`WarmStart`]; ignored when it is of another surrogate or
    /// dimension). A VHGP takes it in place of the start from a
    /// homoscedastic GP fit, a GP beside its random restarts.
    #[allow(clippy::too_many_arguments)]
    pub fn fit_from<R: Rng + ?Sized>(
        warm: Option<&WarmStart>,
        kind: SurrogateKind,
        parameters: Vec<String>,
        bounds: &[(f64, f64)],
        constraints: Vec<LinearConstraint>,
        x: &[Vec<f64>],
        y: &[f64],
        settings: &FitSettings,
        rng: &mut R,
    ) -> Result<Model, ModelError> {
        let dim = fit::validate(x, y)?;
        check_space(&parameters, bounds, &constraints, dim)?;
        let input = InputTransform {
            offset: bounds.iter().map(|b| b.0).collect(),
            scale: bounds.iter().map(|b| b.1 - b.0).collect(),
        };
        let output = standardization(y);
        let z: Vec<Vec<f64>> = x.iter().map(|t| to_unit(&input, t)).collect();
        let y_model: Vec<f64> = y.iter().map(|v| (v - output.mean) / output.std).collect();
        let start = warm.and_then(|w| w.start(kind, &z, output.std));
        let start = start.as_deref();
        let fitted = match kind {
            SurrogateKind::Vhgp => {
                Fitted::Vhgp(Vhgp::fit_from(&z, &y_model, settings, start, rng)?)
            }
            SurrogateKind::Gp => Fitted::Gp(Gp::fit_from(&z, &y_model, settings, start, rng)?),
        };
        Ok(Model {
            parameters,
            bounds: bounds.to_vec(),
            constraints,
            x: x.to_vec(),
            y: y.to_vec(),
            input,
            output,
            fitted,
            failures: None,
        })
    }

    /// This fit's optimum as a start for a later fit ([`Model::fit_from`]),
    /// recorded as made when the optimizer held `trials` trials with a cost.
    pub fn warm_start(&self, trials: usize) -> WarmStart {
        let z = self.x.iter().map(|t| to_unit(&self.input, t)).collect();
        let (log_lambda, hyper) = match &self.fitted {
            Fitted::Vhgp(v) => {
                let n = v.lambda().len();
                let layout = Layout {
                    n,
                    d: self.parameters.len(),
                };
                let mut p = layout.pack(v.lambda(), v.kf(), v.kg(), v.mu0());
                let hyper = p.split_off(n);
                (p, hyper)
            }
            Fitted::Gp(g) => {
                let kernel = g.kernel();
                let mut hyper = vec![kernel.variance().ln()];
                hyper.extend(kernel.lengthscales().iter().map(|l| l.ln()));
                hyper.push(g.noise_variance().ln());
                (Vec::new(), hyper)
            }
        };
        WarmStart {
            trials,
            surrogate: self.kind(),
            z,
            log_lambda,
            hyper,
            cost_std: self.output.std,
        }
    }

    pub fn kind(&self) -> SurrogateKind {
        match self.fitted {
            Fitted::Vhgp(_) => SurrogateKind::Vhgp,
            Fitted::Gp(_) => SurrogateKind::Gp,
        }
    }

    /// The model-space surrogate, for the acquisition.
    pub fn surrogate(&self) -> &dyn Surrogate {
        match &self.fitted {
            Fitted::Vhgp(v) => v,
            Fitted::Gp(g) => g,
        }
    }

    /// The model-space surrogate believing trials of the policies
    /// `pending` (original units) at their predicted mean: what the
    /// acquisition scores while those trials run (see
    /// [`crate::surrogate::believer`]). No refit: the hyperparameters and
    /// the noise process are this model's.
    pub fn believer(&self, pending: &[Vec<f64>]) -> Result<Believer<'_>, ModelError> {
        let latent = match &self.fitted {
            Fitted::Vhgp(v) => Latent {
                kernel: v.kf(),
                noise: v.noise_diagonal().to_vec(),
                targets: v.targets(),
                jitter: v.jitter(),
            },
            Fitted::Gp(g) => Latent {
                kernel: g.kernel(),
                noise: vec![g.noise_variance(); g.targets().len()],
                targets: g.targets(),
                jitter: g.jitter(),
            },
        };
        let z: Vec<Vec<f64>> = pending.iter().map(|t| self.to_model_space(t)).collect();
        Believer::new(self.surrogate(), latent, &z).ok_or(ModelError::Believer {
            pending: pending.len(),
        })
    }

    /// The surrogate by kind, for the crate's own diagnostics.
    pub(crate) fn fitted(&self) -> &Fitted {
        &self.fitted
    }

    /// The VHGP, if that is the surrogate.
    pub fn vhgp(&self) -> Option<&Vhgp> {
        match &self.fitted {
            Fitted::Vhgp(v) => Some(v),
            Fitted::Gp(_) => None,
        }
    }

    /// Set when the VHGP fit's best optimum was flat while a structured one
    /// was nearly as good ([`crate::surrogate::fit::FlatFit`]).
    pub fn flat_alternative(&self) -> Option<crate::surrogate::fit::FlatAlternative> {
        self.vhgp().and_then(Vhgp::flat_alternative)
    }

    /// The GP, if that is the surrogate.
    pub fn gp(&self) -> Option<&Gp> {
        match &self.fitted {
            Fitted::Vhgp(_) => None,
            Fitted::Gp(g) => Some(g),
        }
    }

    pub fn parameters(&self) -> &[String] {
        &self.parameters
    }

    pub fn bounds(&self) -> &[(f64, f64)] {
        &self.bounds
    }

    /// The constraints in original units.
    pub fn constraints(&self) -> &[LinearConstraint] {
        &self.constraints
    }

    /// The constraints on z.
    pub fn constraints_in_model_space(&self) -> Vec<LinearConstraint> {
        self.constraints
            .iter()
            .map(|c| c.to_model_space(&self.input))
            .collect()
    }

    /// The trials in original units.
    pub fn x(&self) -> &[Vec<f64>] {
        &self.x
    }

    /// The costs in original units.
    pub fn y(&self) -> &[f64] {
        &self.y
    }

    pub fn input_transform(&self) -> &InputTransform {
        &self.input
    }

    pub fn output_transform(&self) -> OutputTransform {
        self.output
    }

    /// θ → z.
    pub fn to_model_space(&self, theta: &[f64]) -> Vec<f64> {
        to_unit(&self.input, theta)
    }

    /// z → θ.
    pub fn from_model_space(&self, z: &[f64]) -> Vec<f64> {
        z.iter()
            .zip(self.input.offset.iter().zip(&self.input.scale))
            .map(|(z, (o, s))| o + s * z)
            .collect()
    }

    /// A model-space cost back in original units.
    pub fn cost_from_model_space(&self, y_model: f64) -> f64 {
        self.output.mean + self.output.std * y_model
    }

    /// The predictive cost distribution at θ (original units).
    pub fn predict(&self, theta: &[f64]) -> OriginalPrediction {
        let p = self.surrogate().predict(&self.to_model_space(theta));
        let s2 = self.output.std * self.output.std;
        let var = s2 * p.variance();
        OriginalPrediction {
            mean: self.cost_from_model_space(p.latent_mean),
            var,
            std: var.sqrt(),
            latent_mean: self.cost_from_model_space(p.latent_mean),
            latent_var: s2 * p.latent_var,
            noise_log_mean: p.noise_log_mean + 2.0 * self.output.std.ln(),
            noise_log_var: p.noise_log_var,
        }
    }
}

/// The per-column range of `x` as bounds, for data without stated bounds;
/// a column with a single value gets `[v − ½, v + ½]`.
pub fn bounds_from_data(x: &[Vec<f64>]) -> Vec<(f64, f64)> {
    let dim = x.first().map_or(0, Vec::len);
    (0..dim)
        .map(|d| {
            let (lo, hi) = x
                .iter()
                .filter_map(|row| row.get(d))
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
                    (lo.min(v), hi.max(v))
                });
            if hi > lo {
                (lo, hi)
            } else {
                (lo - 0.5, lo + 0.5)
            }
        })
        .collect()
}

/// Parses bounds written `lo:hi,lo:hi,…`.
pub fn parse_bounds(text: &str) -> Result<Vec<(f64, f64)>, ModelError> {
    text.split(',')
        .map(|pair| {
            let bad = || ModelError::BoundsSyntax(pair.to_owned());
            let (lo, hi) = pair.split_once(':').ok_or_else(bad)?;
            let lo: f64 = lo.trim().parse().map_err(|_| bad())?;
            let hi: f64 = hi.trim().parse().map_err(|_| bad())?;
            Ok((lo, hi))
        })
        .collect()
}

fn to_unit(t: &InputTransform, theta: &[f64]) -> Vec<f64> {
    theta
        .iter()
        .zip(t.offset.iter().zip(&t.scale))
        .map(|(v, (o, s))| (v - o) / s)
        .collect()
}

/// The sample mean and standard deviation of the costs (std = 1 when they
/// are all equal, so a constant cost still fits).
fn standardization(y: &[f64]) -> OutputTransform {
    let n = y.len() as f64;
    let mean = y.iter().sum::<f64>() / n;
    let var = y.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1.0).max(1.0);
    let std = var.sqrt();
    OutputTransform {
        mean,
        std: if std.is_finite() && std > 0.0 {
            std
        } else {
            1.0
        },
    }
}

/// Every log-normal needs a finite mean and a positive finite std (eq. 18
/// divides by it).
fn check_space(
    parameters: &[String],
    bounds: &[(f64, f64)],
    constraints: &[LinearConstraint],
    dim: usize,
) -> Result<(), ModelError> {
    if parameters.len() != dim {
        return Err(ModelError::NameCount {
            names: parameters.len(),
            dim,
        });
    }
    for (i, name) in parameters.iter().enumerate() {
        // The names head CSV columns (`vbo predict`, `selections.csv`),
        // written unquoted.
        let unwritable = name.contains([',', '"', '\n', '\r']);
        if name.trim().is_empty() || unwritable || parameters[..i].contains(name) {
            return Err(ModelError::BadName(name.clone()));
        }
    }
    if bounds.len() != dim {
        return Err(ModelError::BoundCount {
            bounds: bounds.len(),
            dim,
        });
    }
    for (name, &(lower, upper)) in parameters.iter().zip(bounds) {
        if !(lower.is_finite() && upper.is_finite() && lower < upper && (upper - lower).is_finite())
        {
            return Err(ModelError::Bounds {
                name: name.clone(),
                lower,
                upper,
            });
        }
    }
    for (index, c) in constraints.iter().enumerate() {
        if c.a.len() != dim || c.a.iter().any(|v| !v.is_finite()) || !c.b.is_finite() {
            return Err(ModelError::Constraint { index, dim });
        }
    }
    Ok(())
}
