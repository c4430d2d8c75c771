//! Result files: VTK XML (`.vtu` + `.pvd`), JSON and CSV. Reads nothing of the service.
//!
//! Every finished file is written through [`atomic::write_atomic`] (or its streaming sibling
//! [`atomic::write_atomic_with`]): the bytes go to a hidden temporary file in the target's
//! directory, are fsynced, and are then renamed over the target. A reader (or a crash) therefore
//! sees either the old file or the complete new one, never a half-written file under the final
//! name. The one exception is [`csv::CsvAppender`], which grows a log file (e.g. `residuals.csv`)
//! in place during a run.
//!
//! - [`vtk`]: `.vtu` particle snapshots (base64 binary, Float64) and the `.pvd` time collection.
//! - [`json`]: the `final.json` results contract and pretty JSON for anything serialisable.
//! - [`checkpoint`]: versioned, checksummed checkpoint files (the binary format is documented there).
//! - [`csv`]: small CSV tables (`profiles.csv`, …) and the appending residual log.
//!
//! Layer rule: this module may use `crate::sph` data types and nothing above it.

use std::path::PathBuf;

pub mod atomic;
pub mod checkpoint;
pub mod csv;
pub mod json;
pub mod plot;
pub mod vtk;

/// What went wrong while writing or reading a result file, always naming the path concerned.
#[derive(Debug, thiserror::Error)]
pub enum IoError {
    /// The directory that should hold a file could not be created.
    #[error("cannot create directory {path}: {source}")]
    CreateDir {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// Creating, writing, flushing or syncing a file failed.
    #[error("cannot write {path}: {source}")]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// Renaming the finished temporary file over its target failed.
    #[error("cannot rename {from} to {to}: {source}")]
    Rename {
        from: PathBuf,
        to: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A file could not be opened or read.
    #[error("cannot read {path}: {source}")]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A file was read but is not well-formed (bad JSON, bad CSV quoting, …).
    #[error("cannot parse {path}: {message}")]
    Parse { path: PathBuf, message: String },
    /// The data to write, or the data read, does not fit the expected shape (mismatched
    /// lengths, clashing names, non-finite time, …).
    #[error("invalid content for {path}: {message}")]
    Invalid { path: PathBuf, message: String },
}

impl IoError {
    /// Shorthand for an [`IoError::Invalid`] about `path`.
    pub(crate) fn invalid(path: &std::path::Path, message: impl Into<String>) -> Self {
        IoError::Invalid {
            path: path.to_path_buf(),
            message: message.into(),
        }
    }

    /// Shorthand for an [`IoError::Parse`] about `path`.
    pub(crate) fn parse(path: &std::path::Path, message: impl Into<String>) -> Self {
        IoError::Parse {
            path: path.to_path_buf(),
            message: message.into(),
        }
    }

    /// Shorthand for an [`IoError::Read`] about `path`.
    pub(crate) fn read(path: &std::path::Path, source: std::io::Error) -> Self {
        IoError::Read {
            path: path.to_path_buf(),
            source,
        }
    }
}

/// Result of the file functions in [`crate::io`].
pub type Result<T> = std::result::Result<T, IoError>;

/// A writer that passes everything to `inner` and shows `seen` each chunk `inner` took: a
/// byte count (the CSV rows' sizes), a digest (a checkpoint's payload).
pub(crate) struct Tap<'a, W: std::io::Write, F: FnMut(&[u8])> {
    pub inner: &'a mut W,
    pub seen: F,
}

impl<W: std::io::Write, F: FnMut(&[u8])> std::io::Write for Tap<'_, W, F> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(buf)?;
        (self.seen)(&buf[..n]);
        Ok(n)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

/// Checks that `snap` is consistent before a writer turns it into a file: every array as long
/// as `x`, field names unique and none of the writer's `reserved` names.
pub(crate) fn check_snapshot(
    path: &std::path::Path,
    snap: &crate::sph::snapshot::Snapshot,
    reserved: &[&str],
) -> Result<()> {
    let n = snap.len();
    if snap.y.len() != n || snap.kind.len() != n {
        return Err(IoError::invalid(
            path,
            format!(
                "snapshot has {} x, {} y and {} kind values",
                n,
                snap.y.len(),
                snap.kind.len()
            ),
        ));
    }
    for (i, f) in snap.fields.iter().enumerate() {
        if f.values.len() != n {
            return Err(IoError::invalid(
                path,
                format!(
                    "field {:?} has {} values for {} particles",
                    f.name,
                    f.values.len(),
                    n
                ),
            ));
        }
        if reserved.contains(&f.name.as_str()) {
            return Err(IoError::invalid(
                path,
                format!("field name {:?} is reserved", f.name),
            ));
        }
        if snap.fields[..i].iter().any(|g| g.name == f.name) {
            return Err(IoError::invalid(
                path,
                format!("field {:?} appears twice", f.name),
            ));
        }
    }
    Ok(())
}
