//! Checkpoint files: one per checkpoint, in a run's `checkpoints/` folder, written atomically
//! ([`super::atomic::write_atomic`]: temporary file, fsync, rename, fsync of the folder).
//!
//! # Format (version 3)
//!
//! | offset | bytes | content |
//! |-------:|------:|---------|
//! | 0      | 8     | magic `TAITCKPT` |
//! | 8      | 4     | format version, u32 little-endian ([`FORMAT_VERSION`]) |
//! | 12     | 4     | reserved, zero |
//! | 16     | 8     | payload length *L*, u64 little-endian |
//! | 24     | 32    | SHA-256 of the payload |
//! | 56     | *L*   | payload: the [postcard](https://docs.rs/postcard) encoding of the run layer's checkpoint record |
//!
//! postcard writes integers as varints, `f64` as its 8 IEEE-754 bytes (little-endian, so NaN and
//! infinities round-trip bit for bit), sequences as a varint length and their elements. It is not
//! self-describing: the payload's layout is the Rust type's, so any change to a type inside it
//! bumps [`FORMAT_VERSION`], and a file of another version is refused by name rather than
//! misread. A file that is short, has another magic, or whose payload does not hash to the
//! header's digest (a torn write, a flipped byte) is [`IoError::Invalid`];
//! [`load_latest`] then falls back to the previous checkpoint.
//!
//! Files are named `ckpt-<step, 12 digits>.tait`, so names sort by step; `final.tait` is a
//! finished run's end state (what a continuation starts from).

use super::{IoError, Result};
use serde::de::DeserializeOwned;
use serde::Serialize;
use sha2::{Digest, Sha256};
use std::io::{Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// The file's first 8 bytes.
pub const MAGIC: &[u8; 8] = b"TAITCKPT";
/// The payload layout this build reads and writes. Version 3: the fluid state is one layout for
/// 2D and 3D (per-axis lists, flattened per-particle vectors, the dimension named). Version 2
/// had dropped the first Δt from the fluid state (the run loop's state holds it). Files of
/// other versions are refused.
pub const FORMAT_VERSION: u32 = 3;
/// Header bytes before the payload.
pub const HEADER_LEN: usize = 56;
/// A finished run's end state.
pub const FINAL_NAME: &str = "final.tait";

/// Writes the checkpoint file holding `value` into `w` at its position, without building the
/// payload in memory (a fluid state is ~250 bytes per particle: 78 MB for the 3D dam break):
/// the header with the payload's length and digest zeroed, the payload streamed through
/// SHA-256, then the length (where the payload ends) and digest written into the header in
/// place. Returns the file's length in bytes.
pub fn encode_into<T: Serialize, W: Write + Seek>(value: &T, w: &mut W) -> std::io::Result<u64> {
    let start = w.stream_position()?;
    let mut header = [0u8; HEADER_LEN];
    header[..8].copy_from_slice(MAGIC);
    header[8..12].copy_from_slice(&FORMAT_VERSION.to_le_bytes());
    w.write_all(&header)?;
    let mut hash = Sha256::new();
    let payload = super::Tap {
        inner: &mut *w,
        seen: |b: &[u8]| hash.update(b),
    };
    postcard::to_io(value, payload).map_err(std::io::Error::other)?;
    let end = w.stream_position()?;
    let len = end - start - HEADER_LEN as u64;
    w.seek(SeekFrom::Start(start + 16))?;
    w.write_all(&len.to_le_bytes())?;
    w.write_all(&hash.finalize())?;
    w.seek(SeekFrom::Start(end))?;
    Ok(end - start)
}

/// Reads a checkpoint file's bytes back; `path` names it in errors.
pub fn decode<T: DeserializeOwned>(path: &Path, bytes: &[u8]) -> Result<T> {
    let bad = |m: String| IoError::invalid(path, m);
    if bytes.len() < HEADER_LEN {
        return Err(bad(format!(
            "{} bytes, shorter than the {HEADER_LEN}-byte checkpoint header (truncated?)",
            bytes.len()
        )));
    }
    if &bytes[..8] != MAGIC {
        return Err(bad("not a Tait checkpoint (bad magic)".to_owned()));
    }
    let word =
        |at: usize| u32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]]);
    let version = word(8);
    if version != FORMAT_VERSION {
        return Err(bad(format!(
            "checkpoint format version {version}; this build reads version {FORMAT_VERSION}"
        )));
    }
    let mut len = [0u8; 8];
    len.copy_from_slice(&bytes[16..24]);
    let len = u64::from_le_bytes(len);
    let payload = &bytes[HEADER_LEN..];
    if payload.len() as u64 != len {
        return Err(bad(format!(
            "payload is {} bytes, the header says {len} (truncated?)",
            payload.len()
        )));
    }
    if Sha256::digest(payload).as_slice() != &bytes[24..56] {
        return Err(bad(
            "payload does not match its SHA-256 checksum (corrupt)".to_owned()
        ));
    }
    postcard::from_bytes(payload).map_err(|e| bad(format!("payload does not decode: {e}")))
}

/// The file name of the checkpoint at `step`.
pub fn file_name(step: u64) -> String {
    format!("ckpt-{step:012}.tait")
}

/// The step a periodic checkpoint's file name carries.
fn step_of(name: &str) -> Option<u64> {
    name.strip_prefix("ckpt-")?
        .strip_suffix(".tait")?
        .parse()
        .ok()
}

/// Periodic checkpoints in `dir`, oldest (lowest step) first; none when `dir` does not exist.
pub fn list(dir: &Path) -> Result<Vec<(u64, PathBuf)>> {
    let rd = match std::fs::read_dir(dir) {
        Ok(rd) => rd,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(IoError::read(dir, e)),
    };
    let mut out = Vec::new();
    for entry in rd {
        let entry = entry.map_err(|e| IoError::read(dir, e))?;
        let name = entry.file_name();
        if let Some(step) = name.to_str().and_then(step_of) {
            out.push((step, entry.path()));
        }
    }
    out.sort();
    Ok(out)
}

/// Writes the checkpoint holding `value` at `step`, streamed into the file ([`encode_into`],
/// atomically), and deletes all but the newest `keep` periodic checkpoints. Returns the new
/// file's path and length in bytes.
pub fn write<T: Serialize>(
    dir: &Path,
    step: u64,
    value: &T,
    keep: usize,
) -> Result<(PathBuf, u64)> {
    let path = dir.join(file_name(step));
    let len = write_at(&path, value)?;
    prune(dir, keep)?;
    Ok((path, len))
}

/// Writes the checkpoint holding `value` to `path` atomically, streamed ([`encode_into`]);
/// returns its length in bytes.
pub fn write_at<T: Serialize>(path: &Path, value: &T) -> Result<u64> {
    let mut len = 0;
    super::atomic::write_atomic_with(path, |w| {
        len = encode_into(value, w)?;
        Ok(())
    })?;
    Ok(len)
}

/// Deletes all but the newest `keep` periodic checkpoints in `dir`.
pub fn prune(dir: &Path, keep: usize) -> Result<()> {
    let all = list(dir)?;
    let drop = all.len().saturating_sub(keep);
    for (_, p) in &all[..drop] {
        match std::fs::remove_file(p) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => {
                return Err(IoError::Write {
                    path: p.clone(),
                    source: e,
                })
            }
        }
    }
    Ok(())
}

/// What a search for a checkpoint found.
#[derive(Debug)]
pub struct Found<T> {
    /// The newest readable one and its path; `None` when none is readable.
    pub newest: Option<(T, PathBuf)>,
    /// Newer ones skipped on the way, with the reason (corrupt, truncated, another version).
    pub skipped: Vec<(PathBuf, IoError)>,
}

/// The newest readable checkpoint among `candidates` (tried newest first).
pub fn load_newest<T: DeserializeOwned>(candidates: &[PathBuf]) -> Found<T> {
    let mut skipped = Vec::new();
    for p in candidates.iter().rev() {
        let r = std::fs::read(p)
            .map_err(|e| IoError::read(p, e))
            .and_then(|b| decode::<T>(p, &b));
        match r {
            Ok(v) => {
                return Found {
                    newest: Some((v, p.clone())),
                    skipped,
                }
            }
            Err(e) => skipped.push((p.clone(), e)),
        }
    }
    Found {
        newest: None,
        skipped,
    }
}

/// [`load_newest`] over the periodic checkpoints in `dir`.
pub fn load_latest<T: DeserializeOwned>(dir: &Path) -> Result<Found<T>> {
    let paths: Vec<PathBuf> = list(dir)?.into_iter().map(|(_, p)| p).collect();
    Ok(load_newest(&paths))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, PartialEq, serde::Serialize, serde::Deserialize)]
    struct Thing {
        step: u64,
        xs: Vec<f64>,
    }

    /// The bytes of a checkpoint file holding `value` ([`encode_into`] in memory).
    fn encode<T: Serialize>(value: &T) -> std::io::Result<Vec<u8>> {
        let mut out = std::io::Cursor::new(Vec::new());
        encode_into(value, &mut out)?;
        Ok(out.into_inner())
    }

    fn thing(step: u64) -> Thing {
        Thing {
            step,
            xs: vec![0.1, -0.0, f64::INFINITY, f64::NAN, 1e-300, step as f64],
        }
    }

    fn same(a: &Thing, b: &Thing) -> bool {
        a.step == b.step
            && a.xs.len() == b.xs.len()
            && a.xs
                .iter()
                .zip(&b.xs)
                .all(|(p, q)| p.to_bits() == q.to_bits())
    }

    #[test]
    fn round_trips_bit_for_bit_and_names_every_kind_of_damage() {
        let p = Path::new("x.tait");
        let bytes = encode(&thing(7)).unwrap();
        assert!(same(&decode::<Thing>(p, &bytes).unwrap(), &thing(7)));
        // Every truncation, including inside the header, is refused.
        for cut in [0, 7, HEADER_LEN - 1, HEADER_LEN, bytes.len() - 1] {
            let e = decode::<Thing>(p, &bytes[..cut]).unwrap_err().to_string();
            assert!(
                e.contains("truncated") || e.contains("shorter"),
                "{cut}: {e}"
            );
        }
        // A flipped bit anywhere in the payload breaks the checksum.
        for at in HEADER_LEN..bytes.len() {
            let mut b = bytes.clone();
            b[at] ^= 0x10;
            let e = decode::<Thing>(p, &b).unwrap_err().to_string();
            assert!(e.contains("checksum"), "{at}: {e}");
        }
        let mut b = bytes.clone();
        let other = FORMAT_VERSION + 1;
        b[8..12].copy_from_slice(&other.to_le_bytes());
        assert!(decode::<Thing>(p, &b)
            .unwrap_err()
            .to_string()
            .contains(&format!("version {other}")));
        b = bytes.clone();
        b[0] = b'X';
        assert!(decode::<Thing>(p, &b)
            .unwrap_err()
            .to_string()
            .contains("magic"));
    }

    #[test]
    fn the_streamed_file_is_the_format_written_out_by_hand() {
        // The header's fields and the payload as the format table above lays them out, built
        // from postcard's in-memory encoding: the file streamed into a real file (header
        // patched in place after the payload) must be these bytes exactly.
        let big = Thing {
            step: 42,
            xs: (0..100_000).map(|i| f64::from(i).sin()).collect(),
        };
        let payload = postcard::to_allocvec(&big).unwrap();
        let mut want = Vec::new();
        want.extend_from_slice(MAGIC);
        want.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        want.extend_from_slice(&[0; 4]);
        want.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        want.extend_from_slice(&Sha256::digest(&payload));
        want.extend_from_slice(&payload);
        let dir = tempfile::tempdir().unwrap();
        let (path, len) = write(dir.path(), 42, &big, 2).unwrap();
        let got = std::fs::read(&path).unwrap();
        assert_eq!(len, got.len() as u64);
        assert!(got == want, "{} bytes against {}", got.len(), want.len());
        assert_eq!(encode(&big).unwrap(), want);
        // Written after other bytes, the file starts where the writer stood.
        let mut at = std::io::Cursor::new(b"abc".to_vec());
        at.seek(SeekFrom::End(0)).unwrap();
        assert_eq!(encode_into(&big, &mut at).unwrap(), want.len() as u64);
        assert!(at.into_inner()[3..] == want[..]);
        assert!(same(&decode::<Thing>(&path, &got).unwrap(), &big));
    }

    #[test]
    fn keeps_the_newest_two_and_falls_back_past_a_damaged_one() {
        let dir = tempfile::tempdir().unwrap();
        for step in [10u64, 200, 3000] {
            write(dir.path(), step, &thing(step), 2).unwrap();
        }
        let steps: Vec<u64> = list(dir.path()).unwrap().iter().map(|s| s.0).collect();
        assert_eq!(steps, [200, 3000]);
        let found = load_latest::<Thing>(dir.path()).unwrap();
        assert_eq!(found.newest.unwrap().0.step, 3000);
        assert!(found.skipped.is_empty());
        // Truncate the newest: the previous one is used, and the skip is reported.
        let newest = dir.path().join(file_name(3000));
        let b = std::fs::read(&newest).unwrap();
        std::fs::write(&newest, &b[..b.len() / 2]).unwrap();
        let found = load_latest::<Thing>(dir.path()).unwrap();
        assert!(same(&found.newest.unwrap().0, &thing(200)));
        assert_eq!(found.skipped.len(), 1);
        assert_eq!(found.skipped[0].0, newest);
    }
}
