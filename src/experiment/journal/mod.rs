//! The evaluation journal (`evaluations.csv`): one row per trial, appended,
//! flushed and fsync'd before the next trial starts, so a crash loses at most
//! the trial that was running.
//!
//! Columns ([the contract](crate::reference::files#evaluationscsv)):
//! `iteration`, `phase`, one column per policy parameter, `cost`, then
//! `failure` and any extra columns of the objective. A trial that failed
//! has its reason in `failure` (empty for a trial that succeeded) and either
//! no cost (skipped, retried, or stopped on) or the scenario's penalty cost.
//! Numbers are written in Rust's shortest round-trip form, so a resumed run
//! reads back exactly the values an uninterrupted run holds in memory. Rows
//! carry no checksum: every row is validated (field count, numbers, phase,
//! cost range), but a digit flipped inside a well-formed number reads back
//! as written.
//!
//! This module owns the rows: their layout, appending and reading back;
//! `lock` owns the output folder's lock that keeps two writers apart.

use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use super::table;

mod lock;

pub use lock::{lock_folder, Holder, RunLock, OBSERVE_WAIT};

/// What can go wrong with a journal.
#[derive(Debug, thiserror::Error)]
pub enum JournalError {
    #[error("{path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("{path} already exists; pass --resume to continue it, or choose another output")]
    Exists { path: String },
    #[error("{path}: the header is {found:?}, but this scenario writes {expected:?}")]
    Header {
        path: String,
        found: Vec<String>,
        expected: Vec<String>,
    },
    #[error("{path}:{line}: the last line {text:?} has no newline at its end and is not a complete row ({message}); complete it or delete it")]
    Unterminated {
        path: String,
        line: usize,
        text: String,
        message: String,
    },
    #[error("{path}:{line}: {message}")]
    Row {
        path: String,
        line: usize,
        message: String,
    },
    #[error("{path} is in use by {holder} (lock file {lock})")]
    Locked {
        path: String,
        holder: String,
        lock: String,
    },
    #[error("{path} is still in use by {holder} after waiting {seconds} s for it")]
    Busy {
        path: String,
        holder: String,
        seconds: u64,
    },
}

/// The column after `cost`: why a trial failed, empty if it did not.
pub const FAILURE: &str = "failure";

pub use crate::optimizer::MAX_COST;

/// The `phase` names vbo writes: the selection rules of a scenario's phases
/// (`Selection::name`), `retry` (a failed policy tried again) and `manual`
/// (`vbo observe` of a policy other than the slot's suggestion).
pub const PHASES: &[&str] = &[
    "random",
    "ei",
    "cb",
    "randomized_cb",
    "eri",
    "risk_ei",
    "retry",
    "manual",
];

fn too_large(cost: f64) -> String {
    format!("cost {cost:?} is too large: |cost| must be at most {MAX_COST:?}")
}

/// One trial as recorded.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    pub iteration: usize,
    pub phase: String,
    pub theta: Vec<f64>,
    /// The cost; `None` only for a failed trial without a penalty.
    pub cost: Option<f64>,
    /// Why the trial failed, if it did (one line).
    pub failure: Option<String>,
    pub extras: Vec<String>,
}

impl Row {
    /// A trial that produced `cost`.
    pub fn succeeded(
        iteration: usize,
        phase: &str,
        theta: &[f64],
        cost: f64,
        extras: Vec<String>,
    ) -> Self {
        Self {
            iteration,
            phase: phase.to_owned(),
            theta: theta.to_vec(),
            cost: Some(cost),
            failure: None,
            extras,
        }
    }
}

/// The column layout of a journal.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    pub parameters: Vec<String>,
    pub extras: Vec<String>,
}

impl Layout {
    pub fn header(&self) -> Vec<String> {
        let mut h = vec!["iteration".to_owned(), "phase".to_owned()];
        h.extend(self.parameters.iter().cloned());
        h.push("cost".to_owned());
        h.push(FAILURE.to_owned());
        h.extend(self.extras.iter().cloned());
        h
    }
}

/// A journal's rows as read back, and whether a torn last line was dropped.
#[derive(Debug, Clone, PartialEq)]
pub struct Contents {
    pub rows: Vec<Row>,
    /// The bytes of an incomplete last line (a crash mid-write), if any.
    pub torn: Option<String>,
    /// The length of the file up to the end of the last complete line.
    pub complete_len: u64,
}

/// An open journal, appending.
#[derive(Debug)]
pub struct Journal {
    path: PathBuf,
    file: File,
    layout: Layout,
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> JournalError + '_ {
    move |source| JournalError::Io {
        path: path.display().to_string(),
        source,
    }
}

impl Journal {
    /// Creates a new journal with its header; refuses to overwrite one.
    pub fn create(path: &Path, layout: Layout) -> Result<Self, JournalError> {
        let mut file = OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(path)
            .map_err(|e| {
                if e.kind() == std::io::ErrorKind::AlreadyExists {
                    JournalError::Exists {
                        path: path.display().to_string(),
                    }
                } else {
                    io(path)(e)
                }
            })?;
        let line = table::line(&layout.header());
        file.write_all(line.as_bytes()).map_err(io(path))?;
        file.sync_all().map_err(io(path))?;
        Ok(Self {
            path: path.to_owned(),
            file,
            layout,
        })
    }

    /// Opens an existing journal to continue it: checks its header against
    /// `layout`, reads its rows, and cuts off a torn last line (returned in
    /// [`Contents::torn`] so the caller can warn).
    pub fn resume(path: &Path, layout: Layout) -> Result<(Self, Contents), JournalError> {
        let contents = read(path, &layout)?;
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .open(path)
            .map_err(io(path))?;
        if contents.torn.is_some() {
            file.set_len(contents.complete_len).map_err(io(path))?;
            file.sync_all().map_err(io(path))?;
        }
        file.seek(SeekFrom::End(0)).map_err(io(path))?;
        Ok((
            Self {
                path: path.to_owned(),
                file,
                layout,
            },
            contents,
        ))
    }

    /// Appends one trial and makes it durable (write, flush, fsync) before
    /// returning.
    pub fn append(&mut self, row: &Row) -> Result<(), JournalError> {
        if row.theta.len() != self.layout.parameters.len()
            || row.extras.len() != self.layout.extras.len()
        {
            return Err(JournalError::Row {
                path: self.path.display().to_string(),
                line: row.iteration + 1,
                message: format!(
                    "a row with {} parameters and {} extras does not fit the layout {:?}",
                    row.theta.len(),
                    row.extras.len(),
                    self.layout.header()
                ),
            });
        }
        let refuse = |message: String| JournalError::Row {
            path: self.path.display().to_string(),
            line: row.iteration + 1,
            message,
        };
        match (row.cost, &row.failure) {
            (Some(c), _) if !c.is_finite() => {
                return Err(refuse(format!(
                    "refusing to record a non-finite cost ({c})"
                )))
            }
            (Some(c), _) if c.abs() > MAX_COST => return Err(refuse(too_large(c))),
            (None, None) => {
                return Err(refuse(
                    "a trial without a cost must say why it failed".to_owned(),
                ))
            }
            _ => {}
        }
        let mut fields = vec![row.iteration.to_string(), row.phase.clone()];
        fields.extend(row.theta.iter().map(|v| v.to_string()));
        fields.push(row.cost.map_or_else(String::new, |c| c.to_string()));
        // One physical line per trial: a torn last line is then always the
        // part after the last newline.
        fields.push(row.failure.as_deref().map_or_else(String::new, reason));
        fields.extend(row.extras.iter().map(|e| one_line(e)));
        let line = table::line(&fields);
        let path = self.path.clone();
        self.file.write_all(line.as_bytes()).map_err(io(&path))?;
        self.file.flush().map_err(io(&path))?;
        self.file.sync_data().map_err(io(&path))?;
        Ok(())
    }

    pub fn path(&self) -> &Path {
        &self.path
    }
}

/// `text` on one line.
fn one_line(text: &str) -> String {
    text.replace(['\n', '\r'], " ")
}

/// A failure's reason on one line, and never empty (an empty `failure`
/// means success).
pub(crate) fn reason(text: &str) -> String {
    let line = one_line(text);
    if line.trim().is_empty() {
        "failed".to_owned()
    } else {
        line
    }
}

/// Reads a journal written with `layout`, validating every row.
pub fn read(path: &Path, layout: &Layout) -> Result<Contents, JournalError> {
    parse(&read_bytes(path)?, path, layout)
}

fn read_bytes(path: &Path) -> Result<Vec<u8>, JournalError> {
    let mut bytes = Vec::new();
    File::open(path)
        .and_then(|mut f| f.read_to_end(&mut bytes))
        .map_err(io(path))?;
    Ok(bytes)
}

/// Ends a last line that lacks its newline (as `printf` or an editor may
/// leave a journal kept by hand) when it is a complete row, so that
/// appending after it neither glues two rows together nor drops it as torn;
/// refuses, naming the line, when it is not a row. Returns the line number
/// it completed, if any.
pub fn complete_last_line(path: &Path, layout: &Layout) -> Result<Option<usize>, JournalError> {
    let mut bytes = read_bytes(path)?;
    if bytes.last().is_none_or(|&b| b == b'\n') {
        return Ok(None);
    }
    let line = bytes.iter().filter(|&&b| b == b'\n').count() + 1;
    let text = String::from_utf8_lossy(
        &bytes[bytes.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1)..],
    )
    .into_owned();
    bytes.push(b'\n');
    match parse(&bytes, path, layout) {
        Ok(_) => {}
        Err(JournalError::Row {
            line: l, message, ..
        }) if l == line => {
            return Err(JournalError::Unterminated {
                path: path.display().to_string(),
                line,
                text,
                message,
            })
        }
        Err(e) => return Err(e),
    }
    let mut file = OpenOptions::new()
        .append(true)
        .open(path)
        .map_err(io(path))?;
    file.write_all(b"\n").map_err(io(path))?;
    file.sync_data().map_err(io(path))?;
    Ok(Some(line))
}

/// Reads a journal kept by hand: like [`read`], but a last line without its
/// newline that is a complete row counts as a row (as
/// [`complete_last_line`] would make it), so `vbo suggest` sees the trial
/// the next `vbo observe` will keep.
pub fn read_by_hand(path: &Path, layout: &Layout) -> Result<Contents, JournalError> {
    let mut bytes = read_bytes(path)?;
    let contents = parse(&bytes, path, layout)?;
    if contents.torn.is_none() {
        return Ok(contents);
    }
    bytes.push(b'\n');
    Ok(parse(&bytes, path, layout).map_or(contents, |mut whole| {
        whole.complete_len -= 1;
        whole
    }))
}

fn parse(bytes: &[u8], path: &Path, layout: &Layout) -> Result<Contents, JournalError> {
    let complete_len = bytes.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
    let torn = (complete_len < bytes.len())
        .then(|| String::from_utf8_lossy(&bytes[complete_len..]).into_owned());
    let text = std::str::from_utf8(&bytes[..complete_len]).map_err(|e| JournalError::Row {
        path: path.display().to_string(),
        line: bytes[..e.valid_up_to()]
            .iter()
            .filter(|&&b| b == b'\n')
            .count()
            + 1,
        message: format!("not UTF-8 text: {e}"),
    })?;
    let shown = path.display().to_string();
    let row_err = |line: usize, message: String| JournalError::Row {
        path: shown.clone(),
        line,
        message,
    };

    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .from_reader(text.as_bytes());
    let mut records = reader.records();
    let expected = layout.header();
    let header: Vec<String> = match records.next() {
        Some(r) => r
            .map_err(|e| row_err(1, e.to_string()))?
            .iter()
            .map(|s| s.trim().to_owned())
            .collect(),
        None => {
            return Err(row_err(1, "empty file: no header".to_owned()));
        }
    };
    if header != expected {
        return Err(JournalError::Header {
            path: shown.clone(),
            found: header,
            expected,
        });
    }
    let d = layout.parameters.len();
    let mut rows = Vec::new();
    for (i, record) in records.enumerate() {
        let line = i + 2;
        let record = record.map_err(|e| row_err(line, e.to_string()))?;
        if record.len() != expected.len() {
            return Err(row_err(
                line,
                format!("{} fields, expected {}", record.len(), expected.len()),
            ));
        }
        let number = |j: usize| -> Result<f64, JournalError> {
            let field = record.get(j).unwrap_or_default().trim();
            let v: f64 = field.parse().map_err(|_| {
                row_err(
                    line,
                    format!("`{}` = {field:?} is not a number", expected[j]),
                )
            })?;
            if !v.is_finite() {
                return Err(row_err(
                    line,
                    format!("`{}` = {field} is not finite", expected[j]),
                ));
            }
            Ok(v)
        };
        let iteration: usize = record
            .get(0)
            .unwrap_or_default()
            .trim()
            .parse()
            .map_err(|_| row_err(line, "`iteration` is not a whole number".to_owned()))?;
        let theta = (2..2 + d).map(number).collect::<Result<Vec<_>, _>>()?;
        let failure = Some(record.get(3 + d).unwrap_or_default().trim())
            .filter(|f| !f.is_empty())
            .map(str::to_owned);
        let phase = record.get(1).unwrap_or_default().trim();
        if !PHASES.contains(&phase) {
            return Err(row_err(
                line,
                format!(
                    "`phase` = {phase:?} is not a phase vbo writes ({})",
                    PHASES.join(", ")
                ),
            ));
        }
        let cost = if record.get(2 + d).unwrap_or_default().trim().is_empty() {
            if failure.is_none() {
                return Err(row_err(
                    line,
                    "`cost` is empty but `failure` does not say why".to_owned(),
                ));
            }
            None
        } else {
            let cost = number(2 + d)?;
            if cost.abs() > MAX_COST {
                return Err(row_err(line, too_large(cost)));
            }
            Some(cost)
        };
        rows.push(Row {
            iteration,
            phase: phase.to_owned(),
            theta,
            cost,
            failure,
            extras: (4 + d..expected.len())
                .map(|j| record.get(j).unwrap_or_default().to_owned())
                .collect(),
        });
    }
    Ok(Contents {
        rows,
        torn,
        complete_len: complete_len as u64,
    })
}
