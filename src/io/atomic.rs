//! Crash-safe file replacement: write a temporary file beside the target, fsync it, rename it
//! over the target.
//!
//! The temporary file is named `.{name}.tmp-{pid}-{counter}` in the target's directory (the
//! same file system, so the rename is atomic on POSIX). It is removed again if anything fails.
//! After the rename the directory is fsynced too (best effort, Unix only), so the new name itself
//! survives a power cut.

use std::fs::{self, File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use super::{IoError, Result};

/// Buffer size used for the streaming writer handed to [`write_atomic_with`].
const BUF_SIZE: usize = 1 << 20;

/// Distinguishes temporary files of concurrent writers in the same process.
static COUNTER: AtomicU64 = AtomicU64::new(0);

/// Writes `bytes` to `path` atomically: either the old content or all of `bytes` is visible under
/// `path`, never a prefix. Missing parent directories are created.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic_with(path, |w| w.write_all(bytes))
}

/// Like [`write_atomic`], but the content is produced by `fill`, which writes into a buffered
/// writer on the temporary file. Use it for large outputs that should not be built in memory
/// first. If `fill` fails, the target is left untouched and the temporary file is removed.
pub fn write_atomic_with<F>(path: &Path, fill: F) -> Result<()>
where
    F: FnOnce(&mut BufWriter<File>) -> std::io::Result<()>,
{
    let name = path
        .file_name()
        .ok_or_else(|| IoError::invalid(path, "path has no file name"))?
        .to_string_lossy()
        .into_owned();
    let dir = parent_dir(path);
    create_dir(&dir)?;

    let tmp = dir.join(format!(
        ".{name}.tmp-{}-{}",
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::Relaxed)
    ));
    let write_err = |source| IoError::Write {
        path: path.to_path_buf(),
        source,
    };

    let file = OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&tmp)
        .map_err(write_err)?;
    let written = (|| {
        let mut w = BufWriter::with_capacity(BUF_SIZE, file);
        fill(&mut w)?;
        let file = w.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()
    })();
    if let Err(source) = written {
        let _ = fs::remove_file(&tmp);
        return Err(write_err(source));
    }

    if let Err(source) = fs::rename(&tmp, path) {
        let _ = fs::remove_file(&tmp);
        return Err(IoError::Rename {
            from: tmp,
            to: path.to_path_buf(),
            source,
        });
    }
    sync_dir(&dir);
    Ok(())
}

/// Deletes the temporary files [`write_atomic_with`] leaves behind when a process dies
/// mid-write, anywhere under `dir` (recursively; symbolic links are not followed). A file is
/// stale when its name is `.{name}.tmp-{pid}-{n}` and it cannot belong to a write in flight in
/// this process: `pid` is another process's, or it is this process's id but `n` is a number this
/// process has not handed out yet (a previous process that had the same id, as a container's
/// PID 1 always does). Returns how many files were deleted. Call it when no other process writes
/// under `dir` (the service does, at start, on each job folder no other process may be writing
/// in: not on the folders of jobs still running on Slurm).
pub fn remove_stale_temps(dir: &Path) -> std::io::Result<usize> {
    let me = std::process::id();
    let issued = COUNTER.load(Ordering::Relaxed);
    let mut removed = 0;
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in fs::read_dir(&d)? {
            let entry = entry?;
            let kind = entry.file_type()?;
            if kind.is_dir() {
                stack.push(entry.path());
                continue;
            }
            if !kind.is_file() {
                continue;
            }
            let name = entry.file_name();
            let Some((pid, n)) = name.to_str().and_then(temp_owner) else {
                continue;
            };
            if pid != me || n >= issued {
                match fs::remove_file(entry.path()) {
                    Ok(()) => removed += 1,
                    Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                    Err(e) => return Err(e),
                }
            }
        }
    }
    Ok(removed)
}

/// (pid, counter) of a temporary file name `.{name}.tmp-{pid}-{counter}`, `None` for any other.
fn temp_owner(file_name: &str) -> Option<(u32, u64)> {
    let rest = file_name.strip_prefix('.')?;
    let (stem, tail) = rest.rsplit_once(".tmp-")?;
    if stem.is_empty() {
        return None;
    }
    let (pid, n) = tail.split_once('-')?;
    let digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    if !digits(pid) || !digits(n) {
        return None;
    }
    Some((pid.parse().ok()?, n.parse().ok()?))
}

/// Creates `dir` and its parents if missing.
pub(crate) fn create_dir(dir: &Path) -> Result<()> {
    fs::create_dir_all(dir).map_err(|source| IoError::CreateDir {
        path: dir.to_path_buf(),
        source,
    })
}

/// The directory holding `path` (`.` for a bare file name).
pub(crate) fn parent_dir(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Makes a rename inside `dir` durable. Best effort: some file systems refuse to sync
/// directories, and the data itself is already synced.
fn sync_dir(dir: &Path) {
    #[cfg(unix)]
    if let Ok(d) = File::open(dir) {
        let _ = d.sync_all();
    }
    #[cfg(not(unix))]
    let _ = dir;
}
