//! `diagnostics.csv`: a fixed header, then one row of numbers per readback.
//! The whole file is rewritten atomically on every push (rows are few).
//!
//! Numbers are written with Rust's shortest round-trip digits (plain notation
//! for ordinary magnitudes, `1.5e-7` style otherwise; `NaN`, `inf`, `-inf` for
//! non-finite values), so [`read_csv`] gives back the same bits. Header cells
//! containing `,`, `"` or line breaks are quoted as RFC 4180 says.

use std::path::{Path, PathBuf};

use crate::io::snapshot::{fmt_f64, write_atomic, SnapshotError};

/// An append-only CSV table kept in memory and written whole on each push.
#[derive(Debug, Clone, PartialEq)]
pub struct CsvLog {
    path: PathBuf,
    header: Vec<String>,
    /// Formatted lines, without the line break.
    rows: Vec<String>,
}

fn needs_quotes(cell: &str) -> bool {
    cell.contains([',', '"', '\n', '\r'])
}

/// A CSV cell, quoted when it holds a comma, a quote or a line break.
pub(crate) fn quote(cell: &str) -> String {
    if needs_quotes(cell) {
        format!("\"{}\"", cell.replace('"', "\"\""))
    } else {
        cell.to_string()
    }
}

impl CsvLog {
    /// A log with the given column names. Nothing is written until the first
    /// [`push`](CsvLog::push) (or [`write`](CsvLog::write), which writes the
    /// header alone).
    pub fn new(path: PathBuf, header: Vec<String>) -> Self {
        CsvLog {
            path,
            header,
            rows: Vec::new(),
        }
    }

    fn check_len(&self, got: usize) -> Result<(), SnapshotError> {
        if self.header.is_empty() {
            return Err(SnapshotError::Format(format!(
                "{}: a CSV log needs at least one column",
                self.path.display()
            )));
        }
        if got != self.header.len() {
            return Err(SnapshotError::Length {
                field: format!("row {} of {}", self.rows.len() + 1, self.path.display()),
                expected: self.header.len(),
                got,
            });
        }
        Ok(())
    }

    fn push_line(&mut self, line: String) -> Result<(), SnapshotError> {
        self.rows.push(line);
        if let Err(e) = self.write() {
            self.rows.pop();
            return Err(e);
        }
        Ok(())
    }

    /// Appends a row of numbers (one per column) and rewrites the file. A row
    /// of the wrong length is an error ([`SnapshotError::Length`]) and changes
    /// nothing; so is a failed write (the row is dropped again).
    pub fn push(&mut self, row: &[f64]) -> Result<(), SnapshotError> {
        self.check_len(row.len())?;
        let line = row
            .iter()
            .map(|&v| fmt_f64(v))
            .collect::<Vec<_>>()
            .join(",");
        self.push_line(line)
    }

    /// Appends a row of preformatted cells (quoted when needed) and rewrites
    /// the file. Same length rule as [`push`](CsvLog::push). [`read_csv`] only
    /// reads numeric cells back.
    pub fn push_formatted(&mut self, cells: &[&str]) -> Result<(), SnapshotError> {
        self.check_len(cells.len())?;
        let line = cells.iter().map(|c| quote(c)).collect::<Vec<_>>().join(",");
        self.push_line(line)
    }

    /// Writes the header and the rows so far, atomically.
    pub fn write(&self) -> Result<(), SnapshotError> {
        let mut text = String::with_capacity(64 * (self.rows.len() + 1));
        let header: Vec<String> = self.header.iter().map(|h| quote(h)).collect();
        text.push_str(&header.join(","));
        text.push('\n');
        for r in &self.rows {
            text.push_str(r);
            text.push('\n');
        }
        write_atomic(&self.path, text.as_bytes())?;
        Ok(())
    }

    /// The data rows so far, formatted (a checkpoint keeps them).
    pub fn lines(&self) -> &[String] {
        &self.rows
    }

    /// A log that continues from `rows` (formatted lines, as [`lines`](CsvLog::lines) gave them), written
    /// at once: a resumed run's log, without the rows its last run pushed after the checkpoint.
    pub fn resume(
        path: PathBuf,
        header: Vec<String>,
        rows: Vec<String>,
    ) -> Result<Self, SnapshotError> {
        let log = CsvLog { path, header, rows };
        log.write()?;
        Ok(log)
    }

    /// Number of data rows pushed.
    pub fn rows(&self) -> usize {
        self.rows.len()
    }

    /// The column names.
    pub fn header(&self) -> &[String] {
        &self.header
    }

    /// The file this log maintains.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

/// Splits CSV text into records of cells (RFC 4180 quoting, `\n` or `\r\n`
/// line ends, optional final line break).
fn records(text: &str) -> Result<Vec<Vec<String>>, SnapshotError> {
    let mut out = Vec::new();
    let mut rec: Vec<String> = Vec::new();
    let mut cell = String::new();
    let mut quoted = false; // inside quotes
    let mut was_quoted = false; // the current cell started with a quote
    let mut chars = text.chars().peekable();
    while let Some(c) = chars.next() {
        if quoted {
            if c == '"' {
                if chars.peek() == Some(&'"') {
                    chars.next();
                    cell.push('"');
                } else {
                    quoted = false;
                }
            } else {
                cell.push(c);
            }
            continue;
        }
        match c {
            '"' if cell.is_empty() && !was_quoted => {
                quoted = true;
                was_quoted = true;
            }
            '"' => {
                return Err(SnapshotError::Format(format!(
                    "CSV line {}: stray quote",
                    out.len() + 1
                )))
            }
            ',' => {
                rec.push(std::mem::take(&mut cell));
                was_quoted = false;
            }
            '\r' if chars.peek() == Some(&'\n') => {}
            '\n' => {
                rec.push(std::mem::take(&mut cell));
                was_quoted = false;
                out.push(std::mem::take(&mut rec));
            }
            _ if was_quoted => {
                return Err(SnapshotError::Format(format!(
                    "CSV line {}: text after a closing quote",
                    out.len() + 1
                )))
            }
            c => cell.push(c),
        }
    }
    if quoted {
        return Err(SnapshotError::Format("CSV: unterminated quote".into()));
    }
    if !cell.is_empty() || !rec.is_empty() || was_quoted {
        rec.push(cell);
        out.push(rec);
    }
    Ok(out)
}

/// Parses CSV text as written by [`CsvLog`]: the header, then rows of numbers,
/// each with as many cells as the header.
pub fn parse_csv(text: &str) -> Result<(Vec<String>, Vec<Vec<f64>>), SnapshotError> {
    let mut recs = records(text)?.into_iter();
    let header = recs
        .next()
        .ok_or_else(|| SnapshotError::Format("CSV: empty file, no header".into()))?;
    let mut rows = Vec::new();
    for (i, rec) in recs.enumerate() {
        if rec.len() != header.len() {
            return Err(SnapshotError::Format(format!(
                "CSV row {}: {} cells, header has {}",
                i + 1,
                rec.len(),
                header.len()
            )));
        }
        let row = rec
            .iter()
            .map(|c| {
                c.trim().parse::<f64>().map_err(|_| {
                    SnapshotError::Format(format!("CSV row {}: '{c}' is not a number", i + 1))
                })
            })
            .collect::<Result<Vec<f64>, _>>()?;
        rows.push(row);
    }
    Ok((header, rows))
}

/// Reads a CSV file written by [`CsvLog`].
pub fn read_csv(path: &Path) -> Result<(Vec<String>, Vec<Vec<f64>>), SnapshotError> {
    let bytes = std::fs::read(path)?;
    let text = std::str::from_utf8(&bytes)
        .map_err(|e| SnapshotError::Format(format!("CSV is not UTF-8: {e}")))?;
    parse_csv(text)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::snapshot::test_util::{list_dir, scratch_dir};

    fn header(names: &[&str]) -> Vec<String> {
        names.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn round_trip_is_bit_exact() {
        let dir = scratch_dir("csv-roundtrip");
        let path = dir.join("diagnostics.csv");
        let mut log = CsvLog::new(path.clone(), header(&["time", "kinetic_energy", "max_T"]));
        let rows = [
            [0.0, 0.0, 1500.0],
            [1e-7, 0.1 + 0.2, -0.0],
            [1.234_567_890_123_456_7e-5, 5e-324, f64::MAX],
            [3.0, f64::INFINITY, f64::NEG_INFINITY],
        ];
        for (i, r) in rows.iter().enumerate() {
            log.push(r).unwrap();
            assert_eq!(log.rows(), i + 1);
            assert_eq!(read_csv(&path).unwrap().1.len(), i + 1);
        }
        let (h, back) = read_csv(&path).unwrap();
        assert_eq!(h, header(&["time", "kinetic_energy", "max_T"]));
        assert_eq!(back.len(), rows.len());
        for (a, b) in rows.iter().zip(&back) {
            let a: Vec<u64> = a.iter().map(|x| x.to_bits()).collect();
            let b: Vec<u64> = b.iter().map(|x| x.to_bits()).collect();
            assert_eq!(a, b);
        }
        assert_eq!(list_dir(&dir), vec!["diagnostics.csv"]);
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(
            text.starts_with("time,kinetic_energy,max_T\n0,0,1500\n"),
            "{text}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn nan_survives() {
        let dir = scratch_dir("csv-nan");
        let path = dir.join("d.csv");
        let mut log = CsvLog::new(path.clone(), header(&["x"]));
        log.push(&[f64::NAN]).unwrap();
        let (_, rows) = read_csv(&path).unwrap();
        assert!(rows[0][0].is_nan());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn row_length_error() {
        let dir = scratch_dir("csv-length");
        let path = dir.join("d.csv");
        let mut log = CsvLog::new(path.clone(), header(&["a", "b"]));
        log.push(&[1.0, 2.0]).unwrap();
        match log.push(&[1.0]) {
            Err(SnapshotError::Length { expected, got, .. }) => assert_eq!((expected, got), (2, 1)),
            other => panic!("expected a Length error, got {other:?}"),
        }
        assert!(log.push(&[1.0, 2.0, 3.0]).is_err());
        assert!(log.push_formatted(&["1"]).is_err());
        assert_eq!(log.rows(), 1);
        assert_eq!(read_csv(&path).unwrap().1, vec![vec![1.0, 2.0]]);

        let mut empty = CsvLog::new(dir.join("e.csv"), vec![]);
        assert!(empty.push(&[]).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn header_only_and_quoting() {
        let dir = scratch_dir("csv-quote");
        let path = dir.join("q.csv");
        let names = header(&["plain", "with,comma", "with \"quote\"", "two\nlines"]);
        let mut log = CsvLog::new(path.clone(), names.clone());
        log.write().unwrap();
        assert_eq!(read_csv(&path).unwrap(), (names.clone(), vec![]));
        log.push_formatted(&["1.5", "2", "-3e-9", "inf"]).unwrap();
        let (h, rows) = read_csv(&path).unwrap();
        assert_eq!(h, names);
        assert_eq!(rows, vec![vec![1.5, 2.0, -3e-9, f64::INFINITY]]);
        assert_eq!(log.header(), names.as_slice());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn malformed_text() {
        assert!(parse_csv("").is_err());
        assert!(parse_csv("a,b\n1\n").is_err());
        assert!(parse_csv("a,b\n1,x\n").is_err());
        assert!(parse_csv("a,b\n1,2,3\n").is_err());
        assert!(parse_csv("\"a,b\n").is_err());
        assert!(parse_csv("a\"b\n").is_err());
        assert!(parse_csv("\"a\"b\n").is_err());
        let (h, rows) = parse_csv("a,b\r\n1,2\r\n3,4").unwrap();
        assert_eq!(h, header(&["a", "b"]));
        assert_eq!(rows, vec![vec![1.0, 2.0], vec![3.0, 4.0]]);
        // A truncated file: a cut row is an error.
        assert!(parse_csv("a,b\n1,2\n3").is_err());
    }
}
