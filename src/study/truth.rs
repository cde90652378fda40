//! The ground truth a study scores selections against: the true mean and
//! std of the cost at any policy, and the true best risk-adjusted cost
//! `mean + κ·std` for each κ.
//!
//! Two kinds of truth:
//! - *analytic* (the synthetic objectives, [`Objective::truth`]): the best
//!   policy per κ is found by a dense search (about 10⁶ points on a regular
//!   grid over the scenario's box) refined by a compass search, independent
//!   of every model and acquisition in the crate;
//! - *sampled* (the pendulum, which has no closed form): the best per κ is
//!   the best feasible cell of a `vbo grid` file (K^D cells × R episodes,
//!   resumable, cached in the study folder), and the truth at a policy is
//!   the sample mean and std of `repeat` fresh episodes. Every such
//!   evaluation uses the same episode streams (common random numbers), so
//!   two methods' policies are compared on the same draws of τ_max. A
//!   selection off the grid can beat the best cell, so a sampled regret can
//!   be slightly negative.

use std::path::Path;
use std::sync::Arc;

use crate::experiment::grid::{self, GridError};
use crate::objective::{Objective, Truth};
use crate::scenario::Scenario;
use crate::space::Space;

use super::StudyError;

/// Why a scenario's truth could not be found or evaluated (reported as
/// [`StudyError::Truth`], which names the scenario).
#[derive(Debug, thiserror::Error)]
pub enum TruthError {
    #[error("no policy of the dense grid is feasible")]
    NoFeasiblePolicy,
    #[error(
        "the {objective} objective has no truth to score against (its trials are run by hand)"
    )]
    ByHand { objective: String },
    #[error("--truth-repeat must be at least 2, got {repeat}")]
    Repeat { repeat: usize },
    #[error("{0}")]
    Grid(#[source] GridError),
    #[error("{path}: {source}")]
    GridCsv {
        path: String,
        #[source]
        source: csv::Error,
    },
    #[error("{path}: {reason}")]
    GridFormat { path: String, reason: String },
    #[error("{path} has no cells")]
    NoCells { path: String },
    #[error("no truth at {theta:?}")]
    NoTruthAt { theta: Vec<f64> },
    #[error("this study folder was scored with other truth settings ({existing}), not ({wanted}); use another --out or the same --truth-*, --ignorance and --workers options")]
    OtherSettings { existing: String, wanted: String },
}

/// The seed of every sampled truth (grid cells and fresh episodes); far from
/// the small seeds studies use for their runs.
pub(crate) const TRUTH_SEED: u64 = 0x7275_7468;

/// How a sampled truth is estimated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TruthSettings {
    /// Grid points per parameter of the reference grid (K).
    pub resolution: usize,
    /// Episodes per reference grid cell (R).
    pub grid_repeat: usize,
    /// Episodes per evaluated policy.
    pub repeat: usize,
}

impl Default for TruthSettings {
    /// The paper's Fig. 2 grid (20 × 20 × 100) and 100 episodes per policy.
    fn default() -> Self {
        Self {
            resolution: 20,
            grid_repeat: 100,
            repeat: 100,
        }
    }
}

/// The true best risk-adjusted cost for one κ.
#[derive(Debug, Clone, PartialEq)]
pub struct Best {
    pub kappa: f64,
    pub theta: Vec<f64>,
    /// min over the box and constraints of mean + κ·std.
    pub risk: f64,
}

enum Source {
    Analytic,
    Sampled { repeat: usize },
}

/// The truth of one scenario's objective.
pub struct Oracle {
    objective: Arc<dyn Objective>,
    source: Source,
    best: Vec<Best>,
}

/// Points per axis of the dense search: about 10⁶ points in all.
const DENSE_BUDGET: f64 = 1e6;

impl Oracle {
    /// Builds the truth for `scenario` and finds the best policy for each of
    /// `kappas`; a sampled truth caches its reference grid in `dir`.
    pub fn new(
        scenario: &Scenario,
        kappas: &[f64],
        settings: &TruthSettings,
        dir: &Path,
    ) -> Result<Self, StudyError> {
        let failed = |source: TruthError| StudyError::Truth {
            scenario: scenario.name().to_owned(),
            source: Box::new(source),
        };
        let objective = scenario.shared_objective();
        let centre: Vec<f64> = scenario
            .space()
            .bounds()
            .iter()
            .map(|(lo, hi)| 0.5 * (lo + hi))
            .collect();
        if objective.truth(&centre).is_some() {
            let best = kappas
                .iter()
                .map(|&k| dense_best(scenario, objective.as_ref(), k))
                .collect::<Result<_, _>>()
                .map_err(failed)?;
            return Ok(Self {
                objective,
                source: Source::Analytic,
                best,
            });
        }
        if objective.domain().is_empty() {
            return Err(failed(TruthError::ByHand {
                objective: objective.name().to_owned(),
            }));
        }
        if settings.repeat < 2 {
            return Err(failed(TruthError::Repeat {
                repeat: settings.repeat,
            }));
        }
        std::fs::create_dir_all(dir).map_err(|source| StudyError::Io {
            path: dir.display().to_string(),
            source,
        })?;
        let file = dir.join(format!(
            "{}-grid-{}x{}.csv",
            scenario.name(),
            settings.resolution,
            settings.grid_repeat
        ));
        grid::run(
            scenario,
            settings.resolution,
            settings.grid_repeat,
            TRUTH_SEED,
            &file,
            &mut |_, _| {},
        )
        .map_err(|e| failed(TruthError::Grid(e)))?;
        let cells = read_grid(&file, scenario.space().dim()).map_err(failed)?;
        if cells.is_empty() {
            return Err(failed(TruthError::NoCells {
                path: file.display().to_string(),
            }));
        }
        let best = sampled_best(scenario.space(), &cells, kappas).map_err(failed)?;
        Ok(Self {
            objective,
            source: Source::Sampled {
                repeat: settings.repeat,
            },
            best,
        })
    }

    /// The true mean and std of the cost at `theta`.
    pub fn truth(&self, theta: &[f64]) -> Result<Truth, TruthError> {
        match self.source {
            Source::Analytic => self
                .objective
                .truth(theta)
                .ok_or_else(|| TruthError::NoTruthAt {
                    theta: theta.to_vec(),
                }),
            Source::Sampled { repeat } => {
                let c = grid::cell(self.objective.as_ref(), theta, 0, repeat, TRUTH_SEED)
                    .map_err(TruthError::Grid)?;
                Ok(Truth {
                    mean: c.mean,
                    std: c.var.sqrt(),
                })
            }
        }
    }

    /// The best policy for each κ, in the order given to [`Oracle::new`].
    pub fn best(&self) -> &[Best] {
        &self.best
    }
}

/// The minimum of `mean + κ·std` over the scenario's box (and constraints):
/// the best of a regular grid of about 10⁶ points, refined by a compass
/// search that halves its steps until they are 10⁻¹² of the box.
pub(crate) fn dense_best(
    scenario: &Scenario,
    objective: &dyn Objective,
    kappa: f64,
) -> Result<Best, TruthError> {
    let bounds = scenario.space().bounds();
    let d = bounds.len();
    let per_axis = (DENSE_BUDGET.powf(1.0 / d as f64).floor() as usize).max(2);
    let risk = |theta: &[f64]| -> Option<f64> {
        scenario.space().check_policy(theta).ok()?;
        objective.truth(theta).map(|t| t.mean + kappa * t.std)
    };
    let total = per_axis.pow(d as u32);
    let mut best: Option<(Vec<f64>, f64)> = None;
    let mut theta = vec![0.0; d];
    for index in 0..total {
        let mut rest = index;
        for (j, (lo, hi)) in bounds.iter().enumerate().rev() {
            let i = rest % per_axis;
            rest /= per_axis;
            theta[j] = lo + (hi - lo) * i as f64 / (per_axis - 1) as f64;
        }
        if let Some(r) = risk(&theta) {
            if best.as_ref().is_none_or(|(_, b)| r < *b) {
                best = Some((theta.clone(), r));
            }
        }
    }
    let (mut theta, mut value) = best.ok_or(TruthError::NoFeasiblePolicy)?;
    let mut steps: Vec<f64> = bounds
        .iter()
        .map(|(lo, hi)| (hi - lo) / (per_axis - 1) as f64)
        .collect();
    let finest: Vec<f64> = bounds.iter().map(|(lo, hi)| 1e-12 * (hi - lo)).collect();
    while steps.iter().zip(&finest).any(|(s, f)| s > f) {
        let mut moved = false;
        for j in 0..d {
            for sign in [-1.0, 1.0] {
                let mut candidate = theta.clone();
                candidate[j] = (theta[j] + sign * steps[j]).clamp(bounds[j].0, bounds[j].1);
                if let Some(r) = risk(&candidate) {
                    if r < value {
                        theta = candidate;
                        value = r;
                        moved = true;
                    }
                }
            }
        }
        if !moved {
            steps.iter_mut().for_each(|s| *s *= 0.5);
        }
    }
    Ok(Best {
        kappa,
        theta,
        risk: value,
    })
}

/// For each κ, the grid cell of least `mean + κ·std` among those inside
/// the scenario's box *and constraints*: a cell the optimizer may not
/// select is no reference for its selections (the uBot's `θ_left ≤
/// θ_right` cuts off the mirror-image cells, and the robot is not
/// mirror-symmetric). `NoFeasiblePolicy` when no cell is feasible.
fn sampled_best(
    space: &Space,
    cells: &[(Vec<f64>, Truth)],
    kappas: &[f64],
) -> Result<Vec<Best>, TruthError> {
    let feasible: Vec<&(Vec<f64>, Truth)> = cells
        .iter()
        .filter(|(theta, _)| space.check_policy(theta).is_ok())
        .collect();
    kappas
        .iter()
        .map(|&kappa| {
            feasible
                .iter()
                .map(|(theta, t)| (theta, t.mean + kappa * t.std))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map(|(theta, risk)| Best {
                    kappa,
                    theta: theta.clone(),
                    risk,
                })
                .ok_or(TruthError::NoFeasiblePolicy)
        })
        .collect()
}

/// The policies, means and stds of a `vbo grid` file.
fn read_grid(path: &Path, d: usize) -> Result<Vec<(Vec<f64>, Truth)>, TruthError> {
    let shown = || path.display().to_string();
    let csv_error = |source| TruthError::GridCsv {
        path: shown(),
        source,
    };
    let format = |reason: String| TruthError::GridFormat {
        path: shown(),
        reason,
    };
    let mut reader = csv::Reader::from_path(path).map_err(csv_error)?;
    let headers = reader.headers().map_err(csv_error)?.clone();
    let column = |name: &str| {
        headers
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| format(format!("no `{name}` column")))
    };
    let (mean, std) = (column("mean")?, column("std")?);
    let number = |record: &csv::StringRecord, i: usize| -> Result<f64, TruthError> {
        record
            .get(i)
            .and_then(|v| v.parse().ok())
            .ok_or_else(|| format(format!("column {i} of {record:?} is not a number")))
    };
    reader
        .records()
        .map(|record| {
            let record = record.map_err(csv_error)?;
            let theta = (0..d)
                .map(|i| number(&record, i))
                .collect::<Result<_, _>>()?;
            Ok((
                theta,
                Truth {
                    mean: number(&record, mean)?,
                    std: number(&record, std)?,
                },
            ))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use std::path::{Path, PathBuf};

    use super::*;
    use crate::objective::{Branin, Hartmann3, TwoMinima};
    use crate::study::KAPPAS;

    fn scenario_file(name: &str) -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("scenarios")
            .join(name)
    }

    #[test]
    fn the_sampled_best_is_the_best_feasible_cell() {
        let space = Space::new(vec![
            crate::Parameter::new("left", 0.0, 1.0),
            crate::Parameter::new("right", 0.0, 1.0),
        ])
        .expect("space")
        .with_constraint([("left", 1.0), ("right", -1.0)], 0.0)
        .expect("left ≤ right");
        let cell =
            |left: f64, right: f64, mean: f64, std: f64| (vec![left, right], Truth { mean, std });
        // The least cell of all, at κ = 0 and κ = 2, breaks left ≤ right.
        let cells = vec![
            cell(0.9, 0.1, 0.0, 0.0),
            cell(0.1, 0.9, 1.0, 0.5),
            cell(0.5, 0.5, 1.5, 0.0),
        ];
        let best = sampled_best(&space, &cells, &[0.0, 2.0]).expect("a feasible cell");
        assert_eq!(best[0].theta, vec![0.1, 0.9]);
        assert_eq!(best[0].risk, 1.0);
        assert_eq!(best[1].theta, vec![0.5, 0.5]);
        assert_eq!(best[1].risk, 1.5);
        for none in [&cells[..1], &[]] {
            assert!(matches!(
                sampled_best(&space, none, &[0.0]),
                Err(TruthError::NoFeasiblePolicy)
            ));
        }
    }

    #[test]
    fn the_dense_truth_finds_the_published_minima() {
        let cases: [(&str, Box<dyn Objective>, f64, f64); 3] = [
            ("fig1-synthetic-vbo.toml", Box::new(TwoMinima), 0.5, 1e-12),
            ("branin-vbo.toml", Box::new(Branin), 0.397_887, 1e-6),
            ("hartmann3-vbo.toml", Box::new(Hartmann3), -3.862_78, 1e-5),
        ];
        for (file, objective, published, tol) in cases {
            let scenario = Scenario::load(&scenario_file(file)).expect("loads");
            let best = dense_best(&scenario, objective.as_ref(), 0.0).expect("dense search");
            eprintln!(
                "{file}: κ = 0 best {:.8} at {:?} (published {published})",
                best.risk, best.theta
            );
            assert!(
                (best.risk - published).abs() < tol,
                "{file}: {} vs {published}",
                best.risk
            );
        }

        // κ ≠ 0 against a plain scan of 10⁷ points on the 1-D cost, and against
        // a 1500² scan of Branin (no refinement in either).
        let fig1 = Scenario::load(&scenario_file("fig1-synthetic-vbo.toml")).expect("loads");
        let branin = Scenario::load(&scenario_file("branin-vbo.toml")).expect("loads");
        for kappa in KAPPAS {
            let risk1 = |x: f64| {
                let t = TwoMinima.truth(&[x]).expect("truth");
                t.mean + kappa * t.std
            };
            let n = 10_000_000;
            let scan = (0..=n)
                .map(|i| risk1(i as f64 / n as f64))
                .fold(f64::INFINITY, f64::min);
            let best = dense_best(&fig1, &TwoMinima, kappa).expect("dense");
            eprintln!(
                "two_minima κ = {kappa}: dense {:.10}, scan {scan:.10}",
                best.risk
            );
            assert!(best.risk <= scan + 1e-12 && scan - best.risk < 1e-9);

            let risk2 = |x: &[f64]| {
                let t = Branin.truth(x).expect("truth");
                t.mean + kappa * t.std
            };
            let m = 1500;
            let mut scan = f64::INFINITY;
            for i in 0..=m {
                for j in 0..=m {
                    let x = [
                        -5.0 + 15.0 * i as f64 / m as f64,
                        15.0 * j as f64 / m as f64,
                    ];
                    scan = scan.min(risk2(&x));
                }
            }
            let best = dense_best(&branin, &Branin, kappa).expect("dense");
            eprintln!(
                "branin κ = {kappa}: dense {:.8} at {:?}, scan {scan:.8}",
                best.risk, best.theta
            );
            assert!(best.risk <= scan + 1e-12 && scan - best.risk < 1e-3);
        }
    }
}
