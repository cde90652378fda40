//! `fits.jsonl`: the optimum of every fit of a run whose scenario asks for
//! warm starts (`[surrogate] warm_start = true`, issue #19), one JSON
//! [`WarmStart`] per line, appended and fsync'd before the suggestion it
//! chose is used. A fit starts from the record with the most trials below
//! its own, so a resumed run (or the next `vbo suggest`, a new process)
//! starts each fit where the uninterrupted run did, and the files stay the
//! same bit for bit. Without the setting the file is neither read nor
//! written.

use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};

use super::{io, ExperimentError};
use crate::optimizer::Optimizer;
use crate::surrogate::model::{Model, WarmStart};

/// The file's name in a run or journal folder.
pub const FILE: &str = "fits.jsonl";

fn path(dir: &Path) -> PathBuf {
    dir.join(FILE)
}

/// The folder of the journal at `journal` (where its `fits.jsonl` is; the
/// empty path, the current folder, for a bare file name).
pub(super) fn folder_of(journal: &Path) -> PathBuf {
    journal
        .parent()
        .map_or_else(PathBuf::new, Path::to_path_buf)
}

fn wanted(optimizer: &Optimizer) -> bool {
    optimizer.settings().surrogate().warm_start
}

/// Empties the record of a run starting afresh in `dir` (a new journal):
/// fits of an earlier run there must not start this one's.
pub(super) fn reset(dir: &Path, optimizer: &Optimizer) -> Result<(), ExperimentError> {
    let file = path(dir);
    if wanted(optimizer) || file.exists() {
        std::fs::File::create(&file)
            .and_then(|f| f.sync_all())
            .map_err(io(&file))?;
    }
    Ok(())
}

/// Gives `optimizer` the record of `dir` with the most trials below its
/// own, read from the file; a last line cut by a crash is dropped from the
/// file (its fit is recomputed when needed).
pub(super) fn load(dir: &Path, optimizer: &mut Optimizer) -> Result<(), ExperimentError> {
    let file = path(dir);
    if !wanted(optimizer) || !file.exists() {
        return Ok(());
    }
    let mut f = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(&file)
        .map_err(io(&file))?;
    let trials = optimizer.y().len();
    let mut best: Option<WarmStart> = None;
    let mut kept = 0u64;
    let mut reader = std::io::BufReader::new(&mut f);
    let mut line = String::new();
    let mut number = 0;
    loop {
        line.clear();
        let read = reader.read_line(&mut line).map_err(io(&file))?;
        if read == 0 {
            break;
        }
        number += 1;
        if !line.ends_with('\n') {
            break;
        }
        let record: WarmStart =
            serde_json::from_str(&line).map_err(|e| ExperimentError::Resume {
                path: file.display().to_string(),
                line: number,
                message: format!("not a fit record: {e}"),
            })?;
        kept += read as u64;
        if record.trials < trials && best.as_ref().is_none_or(|b| record.trials >= b.trials) {
            best = Some(record);
        }
    }
    drop(reader);
    if f.metadata().map_err(io(&file))?.len() != kept {
        f.set_len(kept)
            .and_then(|()| f.sync_all())
            .map_err(io(&file))?;
    }
    optimizer.set_warm_start(best);
    Ok(())
}

/// Records `model` (the fit that chose the next suggestions, made with
/// `trials` trials with a cost) in `dir`'s file, when there is a folder,
/// and gives it to `optimizer` for its later fits.
pub(super) fn keep(
    dir: Option<&Path>,
    optimizer: &mut Optimizer,
    model: &Model,
    trials: usize,
) -> Result<(), ExperimentError> {
    if !wanted(optimizer) {
        return Ok(());
    }
    let record = model.warm_start(trials);
    if let Some(dir) = dir {
        let file = path(dir);
        let mut line = serde_json::to_vec(&record).map_err(|e| io(&file)(e.into()))?;
        line.push(b'\n');
        std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&file)
            .and_then(|mut f| f.write_all(&line).and_then(|()| f.sync_all()))
            .map_err(io(&file))?;
    }
    optimizer.set_warm_start(Some(record));
    Ok(())
}
