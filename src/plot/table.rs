//! A CSV with a header row, read whole, whose columns are looked up by name:
//! the inputs of every figure (`evaluations.csv`, `selections.csv`, grid
//! files, uBot trial files), with errors naming the file, row and column.

use std::path::{Path, PathBuf};

use super::PlotError;
use crate::experiment::table as csv_out;

/// A CSV file's header and rows.
#[derive(Debug, Clone)]
pub struct Table {
    path: PathBuf,
    header: Vec<String>,
    rows: Vec<csv::StringRecord>,
}

impl Table {
    /// Reads `path` (header row first; every row as long as the header).
    pub fn read(path: &Path) -> Result<Table, PlotError> {
        let data_err = |message: String| PlotError::Data {
            path: path.display().to_string(),
            message,
        };
        let mut reader = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .from_path(path)
            .map_err(|e| data_err(e.to_string()))?;
        let header: Vec<String> = reader
            .headers()
            .map_err(|e| data_err(e.to_string()))?
            .iter()
            .map(str::to_owned)
            .collect();
        if header.iter().all(String::is_empty) {
            return Err(data_err("empty file: no header".to_owned()));
        }
        let rows = reader
            .records()
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| data_err(e.to_string()))?;
        Ok(Table {
            path: path.to_owned(),
            header,
            rows,
        })
    }

    /// The file this table was read from.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The column names.
    pub fn header(&self) -> &[String] {
        &self.header
    }

    /// The number of data rows.
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// Whether there are no data rows.
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// The table without the rows whose column `name` is empty (in an
    /// evaluation CSV: `cost` of the failed trials that have none).
    pub fn without_blank(mut self, name: &str) -> Result<Table, PlotError> {
        let j = self.index(name)?;
        self.rows
            .retain(|r| !r.get(j).unwrap_or_default().is_empty());
        Ok(self)
    }

    /// Whether the header has a column `name`.
    pub fn has(&self, name: &str) -> bool {
        self.header.iter().any(|h| h == name)
    }

    fn error(&self, message: String) -> PlotError {
        PlotError::Data {
            path: self.path.display().to_string(),
            message,
        }
    }

    fn index(&self, name: &str) -> Result<usize, PlotError> {
        self.header.iter().position(|h| h == name).ok_or_else(|| {
            self.error(format!(
                "no column {name:?} (the header is {})",
                self.header.join(",")
            ))
        })
    }

    /// The column `name` as text.
    pub fn strings(&self, name: &str) -> Result<Vec<String>, PlotError> {
        let j = self.index(name)?;
        Ok(self
            .rows
            .iter()
            .map(|r| r.get(j).unwrap_or_default().to_owned())
            .collect())
    }

    /// The column `name` as finite numbers.
    pub fn numbers(&self, name: &str) -> Result<Vec<f64>, PlotError> {
        let j = self.index(name)?;
        self.rows
            .iter()
            .map(|r| {
                let text = r.get(j).unwrap_or_default();
                match text.parse::<f64>() {
                    Ok(v) if v.is_finite() => Ok(v),
                    _ => Err(self.error(format!(
                        "row {}: column {name:?} is {text:?}, not a finite number",
                        line(r)
                    ))),
                }
            })
            .collect()
    }

    /// The column `name` as booleans (`true`/`false`, `1`/`0`, any case).
    pub fn flags(&self, name: &str) -> Result<Vec<bool>, PlotError> {
        let j = self.index(name)?;
        self.rows
            .iter()
            .map(|r| {
                let text = r.get(j).unwrap_or_default();
                match text.to_ascii_lowercase().as_str() {
                    "true" | "1" => Ok(true),
                    "false" | "0" => Ok(false),
                    _ => Err(self.error(format!(
                        "row {}: column {name:?} is {text:?}, not true/false/1/0",
                        line(r)
                    ))),
                }
            })
            .collect()
    }

    /// The columns `names` as rows of numbers.
    pub fn points(&self, names: &[String]) -> Result<Vec<Vec<f64>>, PlotError> {
        let columns = names
            .iter()
            .map(|n| self.numbers(n))
            .collect::<Result<Vec<_>, _>>()?;
        Ok((0..self.len())
            .map(|i| columns.iter().map(|c| c[i]).collect())
            .collect())
    }
}

/// Writes a CSV: `header`, then `rows` (numbers in Rust's shortest
/// round-trip form), through the one CSV writer
/// ([`crate::experiment::table`]) that journals and grids use.
pub fn write(path: &Path, header: &[&str], rows: &[Vec<String>]) -> Result<(), PlotError> {
    super::ensure_parent(path)?;
    let io = |source| PlotError::Io {
        path: path.display().to_string(),
        source,
    };
    let file = std::io::BufWriter::new(std::fs::File::create(path).map_err(io)?);
    let mut out = csv_out::Table::new(file, header).map_err(io)?;
    for row in rows {
        out.row(row).map_err(io)?;
    }
    out.finish().map_err(io)?;
    Ok(())
}

/// One CSV row from numbers.
pub fn row(values: &[f64]) -> Vec<String> {
    values.iter().map(|v| v.to_string()).collect()
}

/// The file line a row was read from (for messages).
fn line(r: &csv::StringRecord) -> u64 {
    r.position().map_or(0, csv::Position::line)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The figures' CSVs are the bytes the `csv` crate wrote for them before
    /// they moved to the one writer: for records of two or more fields its
    /// default quoting (a field with a comma, a quote or a line break) and
    /// `\n` terminator are the same, on awkward labels and on numbers.
    #[test]
    fn the_figure_csvs_are_the_bytes_the_csv_crate_writes() {
        let header = ["label", "kappa", "mean"];
        let mut rows = vec![
            vec!["VBO".to_owned(), "-1.5".to_owned(), "0.1".to_owned()],
            vec!["a, b".to_owned(), "2".to_owned(), "1e300".to_owned()],
            vec!["say \"hi\"".to_owned(), String::new(), "NaN".to_owned()],
            vec![
                "two\nlines".to_owned(),
                "cr\r".to_owned(),
                " padded ".to_owned(),
            ],
        ];
        rows.push(row(&[1.0, 1e-7, -0.0]));
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("figure.csv");
        write(&path, &header, &rows).expect("writes");
        let mut writer = csv::Writer::from_writer(Vec::new());
        writer.write_record(header).expect("header");
        for r in &rows {
            writer.write_record(r).expect("row");
        }
        let expected = writer.into_inner().expect("bytes");
        let written = std::fs::read(&path).expect("reads");
        assert_eq!(
            String::from_utf8_lossy(&written),
            String::from_utf8_lossy(&expected)
        );
        assert_eq!(written, expected);
    }
}
