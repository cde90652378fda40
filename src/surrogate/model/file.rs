//! `model.json`: a fitted model as a file, field for field
//! ([`crate::reference::files`]), written and read back exactly (serde_json's
//! `float_roundtrip`), so that anyone can recompute every prediction.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::{
    check_space, fit, to_unit, Fitted, Gp, InputTransform, LinearConstraint, Model, ModelError,
    OutputTransform, Priors, SquaredExponential, SurrogateKind, Vhgp,
};

/// A kernel as saved: natural values in model space.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct KernelFile {
    variance: f64,
    lengthscales: Vec<f64>,
}

impl From<&SquaredExponential> for KernelFile {
    fn from(k: &SquaredExponential) -> Self {
        Self {
            variance: k.variance(),
            lengthscales: k.lengthscales().to_vec(),
        }
    }
}

/// `model.json`, field for field ([`crate::reference::files`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ModelFile {
    surrogate: SurrogateKind,
    parameters: Vec<String>,
    bounds: Vec<(f64, f64)>,
    constraints: Vec<LinearConstraint>,
    x: Vec<Vec<f64>>,
    y: Vec<f64>,
    input_transform: InputTransform,
    output_transform: OutputTransform,
    kf: KernelFile,
    kg: Option<KernelFile>,
    mu0: Option<f64>,
    noise_variance: Option<f64>,
    lambda: Option<Vec<f64>>,
    jitter: f64,
    priors: Priors,
    /// F of eq. 7 (the GP: its log marginal likelihood), no priors.
    bound: f64,
    /// F̂ of eq. 18.
    bound_with_priors: f64,
    /// The failure part ([`super::Failures`]); absent for a model fitted
    /// without failure flags, so such files are as before.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    failures: Option<FailuresFile>,
    version: String,
}

/// `model.json`'s `failures`: the failed trials in original units and the
/// classifier's kernel (natural values in model space).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FailuresFile {
    x: Vec<Vec<f64>>,
    y: Vec<f64>,
    kernel: KernelFile,
    /// The classifier's Laplace evidence plus its hyperpriors, as fitted.
    evidence_with_priors: f64,
}

impl Model {
    /// `model.json` as text (pretty, newline-terminated).
    pub fn to_json(&self) -> Result<String, ModelError> {
        let (kf, kg, mu0, noise_variance, lambda, jitter, priors, bound, bound_with_priors) =
            match &self.fitted {
                Fitted::Vhgp(v) => (
                    KernelFile::from(v.kf()),
                    Some(KernelFile::from(v.kg())),
                    Some(v.mu0()),
                    None,
                    Some(v.lambda().to_vec()),
                    v.jitter(),
                    *v.priors(),
                    v.bound(),
                    v.bound_with_priors(),
                ),
                Fitted::Gp(g) => (
                    KernelFile::from(g.kernel()),
                    None,
                    None,
                    Some(g.noise_variance()),
                    None,
                    g.jitter(),
                    *g.priors(),
                    g.evidence(),
                    g.evidence_with_priors(),
                ),
            };
        let file = ModelFile {
            surrogate: self.kind(),
            parameters: self.parameters.clone(),
            bounds: self.bounds.clone(),
            constraints: self.constraints.clone(),
            x: self.x.clone(),
            y: self.y.clone(),
            input_transform: self.input.clone(),
            output_transform: self.output,
            kf,
            kg,
            mu0,
            noise_variance,
            lambda,
            jitter,
            priors,
            bound,
            bound_with_priors,
            failures: self.failures.as_ref().map(|f| FailuresFile {
                x: f.x().to_vec(),
                y: f.y().to_vec(),
                kernel: KernelFile::from(f.classifier().kernel()),
                evidence_with_priors: f.classifier().evidence_with_priors(),
            }),
            version: crate::build_info::VBO.to_owned(),
        };
        let mut text = serde_json::to_string_pretty(&file).map_err(ModelError::Serialize)?;
        text.push('\n');
        Ok(text)
    }

    /// Rebuilds a model from `model.json` text; the surrogate is
    /// reconstructed from the saved hyperparameters, Λ and jitter (no fit).
    pub fn from_json(text: &str) -> Result<Model, ModelError> {
        let file: ModelFile = serde_json::from_str(text).map_err(|source| ModelError::Json {
            path: PathBuf::from("<text>"),
            source,
        })?;
        Self::from_file(file)
    }

    /// Writes `model.json` whole or not at all: an existing file is
    /// replaced only once the new one is on disk.
    pub fn save(&self, path: &Path) -> Result<(), ModelError> {
        crate::durable::replace(path, self.to_json()?.as_bytes()).map_err(|f| ModelError::Io {
            path: f.path,
            source: f.source,
        })
    }

    /// Reads `model.json`.
    pub fn load(path: &Path) -> Result<Model, ModelError> {
        let text = std::fs::read_to_string(path).map_err(|source| ModelError::Io {
            path: path.to_owned(),
            source,
        })?;
        let file: ModelFile = serde_json::from_str(&text).map_err(|source| ModelError::Json {
            path: path.to_owned(),
            source,
        })?;
        Self::from_file(file)
    }

    fn from_file(file: ModelFile) -> Result<Model, ModelError> {
        let dim = fit::validate(&file.x, &file.y)?;
        check_space(&file.parameters, &file.bounds, &file.constraints, dim)?;
        let t = &file.input_transform;
        if t.offset.len() != dim
            || t.scale.len() != dim
            || t.offset.iter().any(|o| !o.is_finite())
            || t.scale.iter().any(|s| !(s.is_finite() && *s > 0.0))
        {
            return Err(ModelError::Inconsistent(format!(
                "input_transform needs {dim} finite offsets and positive scales"
            )));
        }
        let o = file.output_transform;
        if !(o.mean.is_finite() && o.std.is_finite() && o.std > 0.0) {
            return Err(ModelError::Inconsistent(format!(
                "output_transform mean {} and std {} must be finite, std positive",
                o.mean, o.std
            )));
        }
        let kernel = |k: &KernelFile, name: &str| {
            SquaredExponential::new(k.variance, k.lengthscales.clone()).ok_or_else(|| {
                ModelError::Inconsistent(format!(
                    "{name} needs a positive variance and positive length scales"
                ))
            })
        };
        let kf = kernel(&file.kf, "kf")?;
        check_priors(&file.priors)?;
        let z: Vec<Vec<f64>> = file.x.iter().map(|theta| to_unit(t, theta)).collect();
        let y_model: Vec<f64> = file.y.iter().map(|v| (v - o.mean) / o.std).collect();
        let fitted = match file.surrogate {
            SurrogateKind::Vhgp => {
                let missing = |f: &str| ModelError::Inconsistent(format!("a vhgp model needs {f}"));
                let kg = kernel(file.kg.as_ref().ok_or_else(|| missing("kg"))?, "kg")?;
                let mu0 = file.mu0.ok_or_else(|| missing("mu0"))?;
                let lambda = file.lambda.clone().ok_or_else(|| missing("lambda"))?;
                Fitted::Vhgp(Vhgp::from_parts(
                    &z,
                    &y_model,
                    kf,
                    kg,
                    mu0,
                    lambda,
                    file.jitter,
                    file.priors,
                )?)
            }
            SurrogateKind::Gp => {
                let noise = file.noise_variance.ok_or_else(|| {
                    ModelError::Inconsistent("a gp model needs noise_variance".to_owned())
                })?;
                Fitted::Gp(Gp::from_parts(
                    &z,
                    &y_model,
                    kf,
                    noise,
                    file.jitter,
                    file.priors,
                )?)
            }
        };
        let (bound, with_priors) = match &fitted {
            Fitted::Vhgp(v) => (v.bound(), v.bound_with_priors()),
            Fitted::Gp(g) => (g.evidence(), g.evidence_with_priors()),
        };
        if !(bound.is_finite() && with_priors.is_finite()) {
            return Err(ModelError::Inconsistent(format!(
                "these hyperparameters give a non-finite bound ({bound}, {with_priors} with the priors)"
            )));
        }
        let model = Model {
            parameters: file.parameters,
            bounds: file.bounds,
            constraints: file.constraints,
            x: file.x,
            y: file.y,
            input: file.input_transform,
            output: o,
            fitted,
            failures: None,
        };
        match file.failures {
            None => Ok(model),
            Some(f) => {
                let k = kernel(&f.kernel, "failures.kernel")?;
                let mut log = vec![k.variance().ln()];
                log.extend(k.lengthscales().iter().map(|l| l.ln()));
                model.with_failures(f.x, f.y, &log)
            }
        }
    }
}

fn check_priors(priors: &Priors) -> Result<(), ModelError> {
    let Some(h) = priors.hyper() else {
        return Ok(());
    };
    let named = [
        ("kf_variance", h.kf_variance),
        ("kf_lengthscale", h.kf_lengthscale),
        ("kg_variance", h.kg_variance),
        ("kg_lengthscale", h.kg_lengthscale),
        ("noise_level", h.noise_level),
    ];
    for (name, p) in named {
        if !(p.mean.is_finite() && p.std.is_finite() && p.std > 0.0) {
            return Err(ModelError::Inconsistent(format!(
                "priors.{name}: mean {} and std {} must be finite, std positive",
                p.mean, p.std
            )));
        }
    }
    Ok(())
}
