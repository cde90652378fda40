//! `vbo.Optimizer`: an [`experiment::session::Session`] for Python.

use std::collections::BTreeMap;
use std::path::PathBuf;

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};

use super::model::PyModel;
use super::raised;
use crate::experiment::session::{self, Session, SessionError};
use crate::experiment::Outcome;
use crate::optimizer::{OptimizerSettings, SurrogateSettings};
use crate::scenario::Scenario;

/// Variational Bayesian Optimization, one trial at a time: ``ask()`` for a
/// policy, run it, ``tell()`` its cost (or ``fail()``), and at any point
/// ``select()`` the risk-sensitive choices.
///
/// With a ``journal`` path the trials are kept in the crash-safe
/// ``evaluations.csv`` of the command line: an existing journal is
/// continued, each trial is appended and fsync'd before ``tell`` returns,
/// and trials that ``vbo observe`` adds meanwhile are picked up.
#[pyclass(module = "vbo", name = "Optimizer")]
pub struct PyOptimizer {
    session: Session,
}

#[pymethods]
impl PyOptimizer {
    #[new]
    // One argument per Python keyword of the constructor.
    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (parameters, *, phases, constraints = Vec::new(), surrogate = "vhgp", preset = "none", seed = 0, journal = None))]
    fn new(
        py: Python<'_>,
        parameters: &Bound<'_, PyDict>,
        phases: Vec<Bound<'_, PyTuple>>,
        constraints: Vec<(BTreeMap<String, f64>, f64)>,
        surrogate: &str,
        preset: &str,
        seed: u64,
        journal: Option<PathBuf>,
    ) -> PyResult<Self> {
        let kind = raised(surrogate.parse())?;
        let preset = raised(session::preset(preset))?;
        let mut builder = OptimizerSettings::builder().surrogate(SurrogateSettings {
            kind,
            ..SurrogateSettings::default()
        });
        for (name, bounds) in parameters.iter() {
            let (low, high): (f64, f64) = bounds.extract()?;
            builder = builder.parameter(name.extract::<String>()?, low, high);
        }
        for (a, b) in constraints {
            builder = builder.constraint(a, b);
        }
        for (index, p) in phases.iter().enumerate() {
            let (kind, count, options): (String, usize, BTreeMap<String, f64>) = match p.len() {
                2 => (p.get_item(0)?.extract()?, p.get_item(1)?.extract()?, BTreeMap::new()),
                3 => p.extract()?,
                n => {
                    return Err(PyValueError::new_err(format!(
                        "`phases[{index}]`: a phase is (kind, count) or (kind, count, options), got {n} items"
                    )))
                }
            };
            let options: Vec<(String, f64)> = options.into_iter().collect();
            let phase = raised(session::phase(index, &kind, count, &options))?;
            builder = builder.phase(phase.selection, phase.count);
        }
        let settings = raised(builder.build().map_err(SessionError::from))?.with_preset(preset);
        let session = py.detach(|| Session::new(settings, seed, journal.as_deref()));
        Ok(Self {
            session: raised(session)?,
        })
    }

    /// An optimizer with a scenario file's settings (its objective is not
    /// run: the caller runs the trials).
    #[staticmethod]
    #[pyo3(signature = (path, journal = None, seed = 0))]
    fn from_scenario(
        py: Python<'_>,
        path: PathBuf,
        journal: Option<PathBuf>,
        seed: u64,
    ) -> PyResult<Self> {
        let scenario = raised(Scenario::load(&path))?;
        let session = py.detach(|| Session::from_scenario(&scenario, seed, journal.as_deref()));
        Ok(Self {
            session: raised(session)?,
        })
    }

    /// The next policy to try, by parameter name; with ``n``, a list of
    /// ``n`` policies to run at once. Those stay pending until ``tell`` (or
    /// ``fail``) records each, in any order; while trials are pending, the
    /// next ``ask`` believes them (each counts as a trial that returned the
    /// model's predicted mean, and EI avoids it), so the policies spread
    /// instead of piling up. On a scenario with ``failures = "mixture"`` the
    /// members search the failure mixture, its cost model believing the
    /// pending trials.
    #[pyo3(signature = (n = None))]
    fn ask<'py>(&mut self, py: Python<'py>, n: Option<usize>) -> PyResult<Bound<'py, PyAny>> {
        let session = &mut self.session;
        let Some(n) = n else {
            let suggestion = raised(py.detach(|| session.suggest()))?;
            return Ok(named(py, self.session.parameters(), &suggestion.theta)?.into_any());
        };
        let batch = raised(py.detach(|| session.suggest_batch(n)))?;
        let list = PyList::empty(py);
        for s in &batch {
            list.append(named(py, self.session.parameters(), &s.theta)?)?;
        }
        Ok(list.into_any())
    }

    /// The policies ``ask(n)`` handed out and not yet told, by parameter
    /// name.
    #[getter]
    fn pending<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let list = PyList::empty(py);
        for s in self.session.pending() {
            list.append(named(py, self.session.parameters(), &s.theta)?)?;
        }
        Ok(list)
    }

    /// Records the cost of a trial of ``params``.
    fn tell(&mut self, py: Python<'_>, params: BTreeMap<String, f64>, cost: f64) -> PyResult<()> {
        self.record(py, params, Outcome::Cost(cost))
    }

    /// Records a trial of ``params`` that produced no cost, and why.
    fn fail(
        &mut self,
        py: Python<'_>,
        params: BTreeMap<String, f64>,
        reason: String,
    ) -> PyResult<()> {
        self.record(py, params, Outcome::Failed(reason))
    }

    /// For each κ, the policy minimizing mean + κ·std on the model (fitted
    /// to every trial so far unless ``model`` is given); with ``out``, also
    /// written there as ``selections.csv``.
    #[pyo3(signature = (kappas, model = None, out = None))]
    fn select<'py>(
        &self,
        py: Python<'py>,
        kappas: Vec<f64>,
        model: Option<PyRef<'_, PyModel>>,
        out: Option<PathBuf>,
    ) -> PyResult<Bound<'py, PyList>> {
        let session = &self.session;
        let given = model.as_ref().map(|m| &m.model);
        let selections = py.detach(|| {
            let fitted;
            let model = match given {
                Some(model) => model,
                None => {
                    fitted = session.fit()?;
                    &fitted
                }
            };
            let selections = session.select(model, &kappas)?;
            if let Some(out) = &out {
                session.write_selections(out, &selections)?;
            }
            Ok::<_, crate::experiment::ExperimentError>(selections)
        });
        let list = PyList::empty(py);
        for s in raised(selections)? {
            let d = PyDict::new(py);
            d.set_item("kappa", s.kappa)?;
            d.set_item("params", named(py, session.parameters(), &s.theta)?)?;
            d.set_item("mean", s.mean)?;
            d.set_item("std", s.std)?;
            list.append(d)?;
        }
        Ok(list)
    }

    /// The surrogate fitted to every trial so far.
    fn model(&self, py: Python<'_>) -> PyResult<PyModel> {
        let session = &self.session;
        let model = raised(py.detach(|| session.fit()))?;
        Ok(PyModel { model })
    }

    /// The phase of the latest ``ask()`` (``random``, ``ei``, ``retry``, …);
    /// after ``ask(n)``, its last policy's.
    #[getter]
    fn last_phase(&self) -> Option<&'static str> {
        self.session.last_suggestion().map(|s| s.phase)
    }

    /// The trials recorded so far, failed ones included.
    #[getter]
    fn trials(&self) -> usize {
        self.session.optimizer().trials()
    }

    /// The parameter names, in the box's order.
    #[getter]
    fn parameters(&self) -> Vec<String> {
        self.session.parameters().to_vec()
    }

    /// The seed the suggestions' random streams derive from (default 0; the
    /// command line's ``--seed`` defaults to 1). The journal does not
    /// record it: continue a journal with the seed that started it, or the
    /// suggestions differ without a warning.
    #[getter]
    fn seed(&self) -> u64 {
        self.session.optimizer().seed()
    }

    /// The journal's path (the ``evaluations.csv`` the trials are appended
    /// to), or None when the trials are kept in memory only.
    #[getter]
    fn journal(&self) -> Option<PathBuf> {
        self.session.journal().map(PathBuf::from)
    }

    fn __repr__(&self) -> String {
        format!(
            "vbo.Optimizer(parameters={:?}, trials={}, seed={})",
            self.session.parameters(),
            self.trials(),
            self.seed()
        )
    }
}

impl PyOptimizer {
    fn record(
        &mut self,
        py: Python<'_>,
        params: BTreeMap<String, f64>,
        outcome: Outcome,
    ) -> PyResult<()> {
        let named: Vec<(String, f64)> = params.into_iter().collect();
        let theta = raised(session::policy(self.session.parameters(), &named))?;
        let session = &mut self.session;
        raised(py.detach(|| session.observe(&theta, &outcome)))?;
        Ok(())
    }
}

/// A policy as a dict by parameter name.
fn named<'py>(py: Python<'py>, names: &[String], theta: &[f64]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (name, value) in names.iter().zip(theta) {
        d.set_item(name, value)?;
    }
    Ok(d)
}
