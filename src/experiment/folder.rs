//! The run folder's own record (`vbo-run.json`: the seed and `--workers` a
//! run was started with, checked on `--resume`) and the refusal to start a
//! run over outputs vbo did not write there.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::{io, write_atomically, ExperimentError};

/// The run's own record of how it was started (`DIR/vbo-run.json`), so that
/// `--resume` with another seed, which would silently mix two runs' random
/// streams in one journal, is refused.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RunMetadata {
    seed: u64,
    /// `--workers`, written only when above 1 (so a one-at-a-time run's
    /// record is what it was before batches existed).
    #[serde(default = "one", skip_serializing_if = "is_one")]
    workers: usize,
}

fn one() -> usize {
    1
}

fn is_one(workers: &usize) -> bool {
    *workers == 1
}

/// The run's outputs other than the journal: in a folder without
/// `evaluations.csv` they are not from a vbo run there.
const OUTPUTS: [&str; 4] = [
    "model.json",
    "selections.csv",
    "selection_trials.csv",
    "calibration.csv",
];

/// Refuses to start a run in `dir` over outputs that are not vbo's own.
pub(super) fn refuse_foreign(dir: &Path) -> Result<(), ExperimentError> {
    match OUTPUTS.iter().map(|f| dir.join(f)).find(|p| p.exists()) {
        Some(path) => Err(ExperimentError::Foreign {
            path: path.display().to_string(),
            dir: dir.display().to_string(),
        }),
        None => Ok(()),
    }
}

pub(super) fn write_metadata(
    path: &Path,
    seed: u64,
    workers: usize,
) -> Result<(), ExperimentError> {
    let text = serde_json::to_string(&RunMetadata { seed, workers }).map_err(|e| {
        ExperimentError::Metadata {
            path: path.display().to_string(),
            message: e.to_string(),
        }
    })?;
    write_atomically(path, format!("{text}\n").as_bytes())
}

/// Checks the seed and the workers of a run being resumed against the ones
/// it was started with; a run folder from before the record existed gets
/// one now.
pub(super) fn check_seed(path: &Path, seed: u64, workers: usize) -> Result<(), ExperimentError> {
    let text = match std::fs::read_to_string(path) {
        Ok(text) => text,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return write_metadata(path, seed, workers)
        }
        Err(e) => return Err(io(path)(e)),
    };
    let recorded: RunMetadata =
        serde_json::from_str(&text).map_err(|e| ExperimentError::Metadata {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
    if recorded.seed != seed {
        return Err(ExperimentError::SeedMismatch {
            path: path.display().to_string(),
            recorded: recorded.seed,
            given: seed,
        });
    }
    if recorded.workers != workers {
        return Err(ExperimentError::WorkersMismatch {
            path: path.display().to_string(),
            recorded: recorded.workers,
            given: workers,
        });
    }
    Ok(())
}
