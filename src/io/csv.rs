//! Small CSV tables: one header line, then rows of numbers (optionally after one text label
//! column, as in `profiles.csv`: `u_vs_y,0.5,-0.2,…`).
//!
//! Numbers are written with the shortest text that parses back to the same `f64` (plain
//! notation for magnitudes in `[1e-5, 1e16)`, exponent notation otherwise, e.g. `1e-7`);
//! non-finite values are written `NaN`, `inf`, `-inf`. Text cells are quoted (RFC 4180) only when
//! they contain a comma, quote or line break. Lines end with `\n`.
//!
//! Whole tables are written atomically ([`write_csv`], [`write_csv_labeled`]); a log that grows
//! during a run (`residuals.csv`) uses [`CsvAppender`].

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use super::atomic::{create_dir, parent_dir, write_atomic_with};
use super::vtk::fmt_f64;
use super::{IoError, Result};

/// Writes a numeric table to `path`, atomically. Every row must have `header.len()` values,
/// else [`IoError::Invalid`] (and the target is left untouched).
pub fn write_csv(
    path: &Path,
    header: &[&str],
    rows: impl IntoIterator<Item = Vec<f64>>,
) -> Result<()> {
    let cols = header.len();
    let mut bad: Option<(usize, usize)> = None;
    let res = write_atomic_with(path, |w| {
        write_text_row(w, header.iter().copied())?;
        for (i, row) in rows.into_iter().enumerate() {
            if row.len() != cols {
                bad = Some((i, row.len()));
                return Err(std::io::Error::other("row length mismatch"));
            }
            write_number_row(w, None, &row)?;
        }
        Ok(())
    });
    row_error(path, res, bad, cols)
}

/// Writes a table whose first column is a text label and the rest numbers, atomically.
/// `header` names all columns including the label column, so every row needs
/// `header.len() - 1` values, else [`IoError::Invalid`].
pub fn write_csv_labeled<L: AsRef<str>>(
    path: &Path,
    header: &[&str],
    rows: impl IntoIterator<Item = (L, Vec<f64>)>,
) -> Result<()> {
    if header.is_empty() {
        return Err(IoError::invalid(
            path,
            "a labeled table needs a label column",
        ));
    }
    let cols = header.len() - 1;
    let mut bad: Option<(usize, usize)> = None;
    let res = write_atomic_with(path, |w| {
        write_text_row(w, header.iter().copied())?;
        for (i, (label, row)) in rows.into_iter().enumerate() {
            if row.len() != cols {
                bad = Some((i, row.len()));
                return Err(std::io::Error::other("row length mismatch"));
            }
            write_number_row(w, Some(label.as_ref()), &row)?;
        }
        Ok(())
    });
    row_error(path, res, bad, cols)
}

/// Turns the abort caused by a bad row into an [`IoError::Invalid`].
fn row_error(path: &Path, res: Result<()>, bad: Option<(usize, usize)>, cols: usize) -> Result<()> {
    match bad {
        Some((i, len)) => Err(IoError::invalid(
            path,
            format!("row {i} has {len} values, expected {cols}"),
        )),
        None => res,
    }
}

/// Reads a CSV file into its header and rows of text cells (RFC 4180 quoting understood).
/// An empty file gives an empty header and no rows.
pub fn read_csv(path: &Path) -> Result<(Vec<String>, Vec<Vec<String>>)> {
    let text = std::fs::read_to_string(path).map_err(|e| IoError::read(path, e))?;
    let mut records = parse_records(&text).map_err(|m| IoError::parse(path, m))?;
    if records.is_empty() {
        return Ok((Vec::new(), Vec::new()));
    }
    let header = records.remove(0);
    Ok((header, records))
}

/// Splits CSV text into records of cells.
fn parse_records(text: &str) -> std::result::Result<Vec<Vec<String>>, String> {
    let mut records = Vec::new();
    let mut record = Vec::new();
    let mut cell = String::new();
    let mut chars = text.chars().peekable();
    let mut line = 1usize;
    // Whether the current record has any content yet (so a final newline adds no record).
    let mut started = false;
    while let Some(c) = chars.next() {
        match c {
            '"' if cell.is_empty() => {
                started = true;
                loop {
                    match chars.next() {
                        Some('"') if chars.peek() == Some(&'"') => {
                            chars.next();
                            cell.push('"');
                        }
                        Some('"') => break,
                        Some(c) => {
                            if c == '\n' {
                                line += 1;
                            }
                            cell.push(c);
                        }
                        None => return Err(format!("unterminated quote starting on line {line}")),
                    }
                }
                if !matches!(chars.peek(), None | Some(',') | Some('\n') | Some('\r')) {
                    return Err(format!("text after a closing quote on line {line}"));
                }
            }
            ',' => {
                started = true;
                record.push(std::mem::take(&mut cell));
            }
            '\r' if chars.peek() == Some(&'\n') => {}
            '\n' => {
                line += 1;
                if started {
                    record.push(std::mem::take(&mut cell));
                    records.push(std::mem::take(&mut record));
                }
                started = false;
            }
            c => {
                started = true;
                cell.push(c);
            }
        }
    }
    if started {
        record.push(cell);
        records.push(record);
    }
    Ok(records)
}

/// Quotes a text cell if needed.
fn push_text_cell(out: &mut String, s: &str) {
    if s.contains([',', '"', '\n', '\r']) {
        out.push('"');
        out.push_str(&s.replace('"', "\"\""));
        out.push('"');
    } else {
        out.push_str(s);
    }
}

/// Writes one line of text cells.
fn write_text_row<'a, W: Write>(
    w: &mut W,
    cells: impl IntoIterator<Item = &'a str>,
) -> std::io::Result<()> {
    let mut line = String::new();
    for (i, c) in cells.into_iter().enumerate() {
        if i > 0 {
            line.push(',');
        }
        push_text_cell(&mut line, c);
    }
    line.push('\n');
    w.write_all(line.as_bytes())
}

/// Writes one line: the optional label, then the numbers.
fn write_number_row<W: Write>(w: &mut W, label: Option<&str>, row: &[f64]) -> std::io::Result<()> {
    let mut line = String::with_capacity(24 * (row.len() + 1));
    let mut first = true;
    if let Some(l) = label {
        push_text_cell(&mut line, l);
        first = false;
    }
    for &v in row {
        if !first {
            line.push(',');
        }
        first = false;
        line.push_str(&fmt_f64(v));
    }
    line.push('\n');
    w.write_all(line.as_bytes())
}

/// A CSV log grown row by row during a run (e.g. `residuals.csv`).
///
/// [`CsvAppender::create`] truncates the file and writes the header; [`CsvAppender::append`]
/// buffers a row and pushes the buffer to the OS once [`FLUSH_INTERVAL`] of wall time has passed
/// since the last push, so a process killed with `kill -9` loses at most about the last second of
/// rows (the kernel keeps what was pushed; a power cut may lose more, the log is not fsynced);
/// [`CsvAppender::flush`] pushes now (the run calls it at every snapshot and at the end). Rows
/// are handed to the buffer whole and the buffer only ever empties at a row boundary, so the file
/// holds whole lines; the exception is a write the kernel splits (a full disk), which can leave
/// one partial last line. Rows still buffered are flushed when the appender is dropped (errors
/// then are lost: call `flush` to see them).
#[derive(Debug)]
pub struct CsvAppender {
    path: PathBuf,
    cols: usize,
    out: BufWriter<File>,
    last_flush: Instant,
    bytes: u64,
}

/// Longest wall time rows wait in [`CsvAppender`]'s buffer.
pub const FLUSH_INTERVAL: Duration = Duration::from_secs(1);

impl CsvAppender {
    /// Creates (or truncates) `path`, creating missing parent directories, and writes and
    /// flushes the header line.
    pub fn create(path: &Path, header: &[&str]) -> Result<Self> {
        create_dir(&parent_dir(path))?;
        let file = File::create(path).map_err(|e| write_error(path, e))?;
        let mut me = Self {
            path: path.to_path_buf(),
            cols: header.len(),
            out: BufWriter::new(file),
            last_flush: Instant::now(),
            bytes: 0,
        };
        let mut line = Vec::new();
        write_text_row(&mut line, header.iter().copied()).map_err(|e| write_error(path, e))?;
        me.out.write_all(&line).map_err(|e| write_error(path, e))?;
        me.bytes += line.len() as u64;
        me.flush()?;
        Ok(me)
    }

    /// Reopens a log a previous run of the same writer left, cut back to its first `len` bytes
    /// (a checkpoint's record of it: the rows after the checkpoint are dropped, so a resumed run
    /// writes them once). Fails if the file is shorter than `len` (rows were lost) or does not
    /// start with `header`.
    pub fn reopen(path: &Path, header: &[&str], len: u64) -> Result<Self> {
        use std::io::{Read, Seek, SeekFrom};
        let mut file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .open(path)
            .map_err(|e| IoError::read(path, e))?;
        let have = file.metadata().map_err(|e| IoError::read(path, e))?.len();
        if have < len {
            return Err(IoError::invalid(
                path,
                format!("{have} bytes, shorter than the {len} the checkpoint recorded"),
            ));
        }
        let mut line = Vec::new();
        write_text_row(&mut line, header.iter().copied()).map_err(|e| write_error(path, e))?;
        let mut head = vec![0u8; line.len()];
        file.read_exact(&mut head)
            .map_err(|e| IoError::read(path, e))?;
        if head != line {
            return Err(IoError::invalid(path, "its header is not this run's"));
        }
        file.set_len(len).map_err(|e| write_error(path, e))?;
        file.seek(SeekFrom::Start(len))
            .map_err(|e| write_error(path, e))?;
        Ok(Self {
            path: path.to_path_buf(),
            cols: header.len(),
            out: BufWriter::new(file),
            last_flush: Instant::now(),
            bytes: len,
        })
    }

    /// A handle on the file for `sync_data` from another thread (after [`CsvAppender::flush`]).
    pub fn sync_handle(&self) -> Result<File> {
        self.out
            .get_ref()
            .try_clone()
            .map_err(|e| write_error(&self.path, e))
    }

    /// Appends one row of numbers; it must have as many values as the header has columns.
    /// Returns the bytes the row takes in the file.
    pub fn append(&mut self, row: &[f64]) -> Result<u64> {
        if row.len() != self.cols {
            return Err(IoError::invalid(
                &self.path,
                format!("row has {} values, expected {}", row.len(), self.cols),
            ));
        }
        let mut n = 0;
        let mut counter = super::Tap {
            inner: &mut self.out,
            seen: |b: &[u8]| n += b.len() as u64,
        };
        write_number_row(&mut counter, None, row).map_err(|e| write_error(&self.path, e))?;
        self.bytes += n;
        if self.last_flush.elapsed() >= FLUSH_INTERVAL {
            self.flush()?;
        }
        Ok(n)
    }

    /// Pushes buffered rows to the file.
    pub fn flush(&mut self) -> Result<()> {
        self.last_flush = Instant::now();
        self.out.flush().map_err(|e| write_error(&self.path, e))
    }

    /// Bytes written so far (header and rows, buffered or not).
    pub fn bytes_written(&self) -> u64 {
        self.bytes
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

fn write_error(path: &Path, source: std::io::Error) -> IoError {
    IoError::Write {
        path: path.to_path_buf(),
        source,
    }
}

#[cfg(test)]
mod tests {
    use super::parse_records;

    #[test]
    fn parses_quotes_and_line_endings() {
        let r = parse_records("a,\"b,\"\"c\"\"\"\r\n1,\n\n").unwrap();
        assert_eq!(
            r,
            vec![
                vec!["a".to_string(), "b,\"c\"".to_string()],
                vec!["1".to_string(), String::new()],
            ]
        );
        assert!(parse_records("\"open").is_err());
        assert!(parse_records("\"a\"b").is_err());
    }
}
