//! The one CSV writer: journals, selections, grids, `vbo eval`, `vbo
//! suggest`, predictions and the figures' CSVs all write their rows through
//! [`line()`], so quoting and number formatting are the same in every file.
//! (The study's tables are serde records written by the `csv` crate, whose
//! floats are `ryu`'s `1.0` and `1e-7` where [`numbers`] writes `1` and
//! `0.0000001`: moving them here would change every study table.)
//!
//! Numbers are written in Rust's shortest round-trip form
//! (`f64::to_string`), so a value read back is the value written.

use std::io::Write;

/// One CSV record with a trailing newline, quoting a field that holds a
/// comma, a quote or a line break.
pub fn line<S: AsRef<str>>(fields: &[S]) -> String {
    let quoted: Vec<String> = fields
        .iter()
        .map(|f| {
            let f = f.as_ref();
            if f.contains([',', '"', '\n', '\r']) {
                format!("\"{}\"", f.replace('"', "\"\""))
            } else {
                f.to_owned()
            }
        })
        .collect();
    format!("{}\n", quoted.join(","))
}

/// The fields of numbers, in shortest round-trip form.
pub fn numbers(values: &[f64]) -> Vec<String> {
    values.iter().map(f64::to_string).collect()
}

/// A CSV table written row by row to `out`, header first.
pub struct Table<W: Write> {
    out: W,
}

impl<W: Write> Table<W> {
    /// Starts a table with its header row.
    pub fn new<S: AsRef<str>>(mut out: W, header: &[S]) -> std::io::Result<Self> {
        out.write_all(line(header).as_bytes())?;
        Ok(Self { out })
    }

    pub fn row<S: AsRef<str>>(&mut self, fields: &[S]) -> std::io::Result<()> {
        self.out.write_all(line(fields).as_bytes())
    }

    /// Flushes and hands back the writer.
    pub fn finish(mut self) -> std::io::Result<W> {
        self.out.flush()?;
        Ok(self.out)
    }
}
