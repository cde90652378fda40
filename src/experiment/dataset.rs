//! Tables of policies read from CSV (the training data of `vbo fit`, the
//! query points of `vbo predict`) and the prediction table `vbo predict`
//! writes ([the contract](crate::reference::files#vbo-predict): the
//! parameters, `mean`, `var`, `std`, `latent_mean`, `latent_var`,
//! `noise_log_mean`, `noise_log_var`).
//!
//! Columns are found by name in the header, so an evaluation CSV
//! (`iteration`, `phase`, parameters, `cost`, …) is read as it is. Every
//! refusal names the file, the line and the column.

use std::io::Write;
use std::path::{Path, PathBuf};

use super::table::{self, Table};
use crate::surrogate::mixture::MixturePrediction;
use crate::surrogate::model::OriginalPrediction;

/// The name of the cost column.
pub const COST: &str = "cost";

/// The prediction columns after the parameters.
pub const PREDICTION_COLUMNS: [&str; 8] = [
    "mean",
    "var",
    "std",
    "latent_mean",
    "latent_var",
    "noise_log_mean",
    "noise_log_var",
    "noise_std",
];

/// The columns after [`PREDICTION_COLUMNS`] for a model with a failure
/// part: the probability that a trial fails, and the failure mixture's
/// mean and std ([`crate::surrogate::mixture`]).
pub const MIXTURE_COLUMNS: [&str; 3] = ["fail_probability", "mixture_mean", "mixture_std"];

/// Why a table could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    #[error("cannot read {path} as CSV")]
    Csv { path: PathBuf, source: csv::Error },
    #[error("{path}: no column named {column:?} (the header has: {header})")]
    MissingColumn {
        path: PathBuf,
        column: String,
        header: String,
    },
    #[error("parameter {0:?} is named twice")]
    RepeatedParameter(String),
    #[error("{path}, line {line}: {got} fields, but the header has {expected}")]
    Ragged {
        path: PathBuf,
        line: u64,
        got: usize,
        expected: usize,
    },
    #[error("{path}, line {line}, column {column:?}: {text:?} is not a number")]
    NotANumber {
        path: PathBuf,
        line: u64,
        column: String,
        text: String,
    },
    #[error("{path}, line {line}, column {column:?}: {value} is not finite")]
    NonFinite {
        path: PathBuf,
        line: u64,
        column: String,
        value: f64,
    },
    #[error("{path}, line {line}: cost {value:?} is too large: |cost| must be at most 1e150")]
    TooLarge {
        path: PathBuf,
        line: u64,
        value: f64,
    },
    #[error("{path}, line {line}, column {column:?}: {text:?} is not a failure flag (true, false, 1 or 0)")]
    NotAFlag {
        path: PathBuf,
        line: u64,
        column: String,
        text: String,
    },
    #[error("{path}: {rows} data rows; fitting needs at least 2")]
    TooFew { path: PathBuf, rows: usize },
    #[error("{path}: {rows} data rows; fitting more than {limit} is slow (O(N³) per step): pass --max-points M to fit the latest M rows")]
    TooMany {
        path: PathBuf,
        rows: usize,
        limit: usize,
    },
    #[error("writing predictions")]
    Io(#[from] std::io::Error),
}

/// Trials read for fitting: one row per trial.
#[derive(Debug, Clone, PartialEq)]
pub struct Trials {
    /// N×D parameter values in original units.
    pub x: Vec<Vec<f64>>,
    /// N costs.
    pub y: Vec<f64>,
    /// N failure flags, when the trials were read with a flag column
    /// ([`read_flagged_trials`]).
    pub failed: Option<Vec<bool>>,
}

/// The most rows `vbo fit` fits without `--max-points`: a VHGP fit costs
/// O(N³) per evaluation of its bound over N + 2D + 3 parameters, so 500
/// rows take about a minute (release build, 10 restarts), 2,000 did not
/// finish in minutes and 10,000 took gigabytes; a larger fit has to be
/// asked for with a window.
pub const FIT_LIMIT: usize = 500;

impl Trials {
    /// The latest `max_points` rows (as a scenario's `max_points` windows a
    /// long run); without a window, more than [`FIT_LIMIT`] rows are
    /// refused rather than left to run for hours.
    pub fn window(mut self, path: &Path, max_points: Option<usize>) -> Result<Self, DatasetError> {
        let rows = self.y.len();
        match max_points {
            None if rows > FIT_LIMIT => Err(DatasetError::TooMany {
                path: path.to_owned(),
                rows,
                limit: FIT_LIMIT,
            }),
            Some(m) if m < 2 => Err(DatasetError::TooFew {
                path: path.to_owned(),
                rows: m,
            }),
            Some(m) if m < rows => {
                self.x.drain(..rows - m);
                self.y.drain(..rows - m);
                if let Some(failed) = &mut self.failed {
                    failed.drain(..rows - m);
                }
                Ok(self)
            }
            _ => Ok(self),
        }
    }
}

/// Reads the columns `params` and `cost` of a CSV with a header row; at
/// least 2 rows, all finite. In an evaluation CSV, a failed trial without a
/// cost (a non-empty `failure` column) is left out, as `vbo run` leaves it
/// out of its model.
pub fn read_trials(path: &Path, params: &[String]) -> Result<Trials, DatasetError> {
    read(path, params, None)
}

/// [`read_trials`] with each trial's failure flag from the column `flag`:
/// `true`/`false` or `1`/`0` (the uBot's `failed`), or, for the journal's
/// own `failure` column, failed when it is not empty (a hand-run failure
/// recorded with a penalty cost).
pub fn read_flagged_trials(
    path: &Path,
    params: &[String],
    flag: &str,
) -> Result<Trials, DatasetError> {
    read(path, params, Some(flag))
}

fn read(path: &Path, params: &[String], flag: Option<&str>) -> Result<Trials, DatasetError> {
    let mut columns: Vec<String> = params.to_vec();
    columns.extend(flag.map(str::to_owned));
    columns.push(COST.to_owned());
    let rows = read_columns(path, &columns, true, flag)?;
    if rows.len() < 2 {
        return Err(DatasetError::TooFew {
            path: path.to_owned(),
            rows: rows.len(),
        });
    }
    let mut failed = flag.map(|_| Vec::with_capacity(rows.len()));
    let (x, y) = rows
        .into_iter()
        .map(|mut r| {
            let cost = r.pop().unwrap_or(f64::NAN);
            if let Some(failed) = &mut failed {
                failed.push(r.pop().is_some_and(|f| f == 1.0));
            }
            (r, cost)
        })
        .unzip();
    Ok(Trials { x, y, failed })
}

/// Reads the columns `params` of a CSV with a header row: the points at
/// which to predict.
pub fn read_points(path: &Path, params: &[String]) -> Result<Vec<Vec<f64>>, DatasetError> {
    read_columns(path, params, false, None)
}

/// Writes the header and one row per point: the parameters, then
/// [`PREDICTION_COLUMNS`], then, for a model with a failure part,
/// [`MIXTURE_COLUMNS`] (the prediction columns then describe the trials
/// that do not fail).
pub fn write_predictions<W: Write>(
    out: W,
    params: &[String],
    points: &[Vec<f64>],
    predictions: &[OriginalPrediction],
    mixtures: Option<&[MixturePrediction]>,
) -> Result<(), DatasetError> {
    let header: Vec<&str> = params
        .iter()
        .map(String::as_str)
        .chain(PREDICTION_COLUMNS)
        .chain(
            mixtures
                .map_or(&[][..], |_| &MIXTURE_COLUMNS[..])
                .iter()
                .copied(),
        )
        .collect();
    let mut table = Table::new(out, &header)?;
    for (i, (point, p)) in points.iter().zip(predictions).enumerate() {
        let mut row = point.clone();
        row.extend([
            p.mean,
            p.var,
            p.std,
            p.latent_mean,
            p.latent_var,
            p.noise_log_mean,
            p.noise_log_var,
            p.noise_std(),
        ]);
        if let Some(m) = mixtures.and_then(|m| m.get(i)) {
            row.extend([m.fail_probability, m.mean(), m.std()]);
        }
        table.row(&table::numbers(&row))?;
    }
    table.finish()?;
    Ok(())
}

/// The numbers in `columns` of every row; with `skip_failed`, rows whose
/// `failure` column is non-empty and whose last column is empty are left out.
/// The column named `flag` holds a failure flag, read as 1 or 0.
fn read_columns(
    path: &Path,
    columns: &[String],
    skip_failed: bool,
    flag: Option<&str>,
) -> Result<Vec<Vec<f64>>, DatasetError> {
    let csv_error = |source| DatasetError::Csv {
        path: path.to_owned(),
        source,
    };
    for (i, c) in columns.iter().enumerate() {
        if columns[..i].contains(c) {
            return Err(DatasetError::RepeatedParameter(c.clone()));
        }
    }
    let mut reader = csv::ReaderBuilder::new()
        .flexible(true)
        .trim(csv::Trim::All)
        .from_path(path)
        .map_err(csv_error)?;
    let header: Vec<String> = reader
        .headers()
        .map_err(csv_error)?
        .iter()
        .map(str::to_owned)
        .collect();
    let indices = columns
        .iter()
        .map(|c| {
            header
                .iter()
                .position(|h| h == c)
                .ok_or_else(|| DatasetError::MissingColumn {
                    path: path.to_owned(),
                    column: c.clone(),
                    header: header.join(", "),
                })
        })
        .collect::<Result<Vec<usize>, _>>()?;
    let failure = header
        .iter()
        .position(|h| h == crate::experiment::journal::FAILURE)
        .filter(|_| skip_failed);
    let mut rows = Vec::new();
    for record in reader.records() {
        let record = record.map_err(csv_error)?;
        let line = record.position().map_or(0, |p| p.line());
        if record.len() != header.len() {
            return Err(DatasetError::Ragged {
                path: path.to_owned(),
                line,
                got: record.len(),
                expected: header.len(),
            });
        }
        let failed_without_cost = failure.is_some_and(|f| !record[f].is_empty())
            && indices.last().is_some_and(|&c| record[c].is_empty());
        if failed_without_cost {
            continue;
        }
        let row = indices
            .iter()
            .zip(columns)
            .map(|(&i, column)| {
                let text = &record[i];
                if Some(column.as_str()) == flag {
                    return failure_flag(text, column).ok_or_else(|| DatasetError::NotAFlag {
                        path: path.to_owned(),
                        line,
                        column: column.clone(),
                        text: text.to_owned(),
                    });
                }
                let value: f64 = text.parse().map_err(|_| DatasetError::NotANumber {
                    path: path.to_owned(),
                    line,
                    column: column.clone(),
                    text: text.to_owned(),
                })?;
                if column == COST && value.abs() > crate::experiment::journal::MAX_COST {
                    Err(DatasetError::TooLarge {
                        path: path.to_owned(),
                        line,
                        value,
                    })
                } else if value.is_finite() {
                    Ok(value)
                } else {
                    Err(DatasetError::NonFinite {
                        path: path.to_owned(),
                        line,
                        column: column.clone(),
                        value,
                    })
                }
            })
            .collect::<Result<Vec<f64>, _>>()?;
        rows.push(row);
    }
    Ok(rows)
}

/// A failure flag as 1 or 0: `true`/`false`, `1`/`0`, or for the journal's
/// `failure` column any reason (failed) or none.
fn failure_flag(text: &str, column: &str) -> Option<f64> {
    match text {
        "true" | "1" => Some(1.0),
        "false" | "0" => Some(0.0),
        "" if column == crate::experiment::journal::FAILURE => Some(0.0),
        _ if column == crate::experiment::journal::FAILURE => Some(1.0),
        _ => None,
    }
}
