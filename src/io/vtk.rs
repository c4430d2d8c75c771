//! VTK XML output: one `.vtu` UnstructuredGrid per snapshot and a `.pvd` collection that
//! strings them into a time series for ParaView.
//!
//! # `.vtu` layout
//!
//! ```text
//! <?xml version="1.0"?>
//! <!-- tait snapshot step=.. time=.. units: T=degC vx=m/s ... kind: 0=fluid 1=boundary -->
//! <VTKFile type="UnstructuredGrid" version="1.0" byte_order="LittleEndian" header_type="UInt64">
//!   <UnstructuredGrid>
//!     <FieldData>
//!       <DataArray type="Float64" Name="TimeValue" NumberOfTuples="1" format="ascii">..</DataArray>
//!       <DataArray type="Int64" Name="Step" NumberOfTuples="1" format="ascii">..</DataArray>
//!     </FieldData>
//!     <Piece NumberOfPoints="N" NumberOfCells="N">
//!       <PointData Vectors="velocity">      (Vectors only when vx and vy exist)
//!         one Float64 array per field, named exactly as the field (T, vx, vy, rho, p, …)
//!         Int32 "kind" (0 fluid, 1 boundary)
//!         Float64 3-component "velocity" = (vx, vy, 0), when vx and vy exist
//!       </PointData>
//!       <Points> Float64, 3 components, z = 0 </Points>
//!       <Cells> Int64 connectivity 0..N, Int64 offsets 1..=N, UInt8 types = 1 (VTK_VERTEX) </Cells>
//!     </Piece>
//!   </UnstructuredGrid>
//! </VTKFile>
//! ```
//!
//! # Encoding
//!
//! Every heavy array is `format="binary"`: little-endian bytes, prefixed by a UInt64 byte count
//! (`header_type="UInt64"`, declared explicitly), header and data base64-encoded together as one
//! stream on a single line, uncompressed. This is what VTK/ParaView, meshio and vtkio 0.7 all
//! read (vtkio decodes header+data as one base64 block, so the header must not be padded
//! separately; raw `appended` data is not readable by vtkio without its non-default `binary`
//! feature). Values are stored as Float64, so a read-back is bit-exact. The test suite reads the
//! files back with vtkio; VTK 9.7's `vtkXMLUnstructuredGridReader` (what ParaView uses) and
//! meshio 5.3 were checked by hand to read the same files, FieldData included.
//!
//! # Units
//!
//! VTK XML has no unit slot that ParaView, meshio and vtkio all tolerate (string FieldData arrays
//! break meshio; `InformationKey` children break inline data parsing). Array names therefore stay
//! plain and the units of each field are listed in an XML comment right after the XML
//! declaration: `units: T=degC vx=m/s …`. Every XML reader skips comments, a person sees it with
//! `head file.vtu`, and `final.json` plus [`crate::io::json::unit_of`] stay the authoritative
//! source. The simulated time is in FieldData `TimeValue` (ParaView's convention), the step index
//! in FieldData `Step`.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::sph::snapshot::{ParticleKind, Snapshot};

use super::atomic::write_atomic_with;
use super::{IoError, Result};

/// Writes `snap` as a VTK XML UnstructuredGrid (`.vtu`) to `path`, atomically.
///
/// Fails with [`IoError::Invalid`] when array lengths disagree, the time is not finite, two
/// fields share a name, or a field is called `kind` (reserved for the particle kind array). A field called `velocity`
/// suppresses the derived velocity vector.
pub fn write_vtu(path: &Path, snap: &Snapshot) -> Result<()> {
    validate(path, snap)?;
    write_atomic_with(path, |w| write_vtu_body(w, snap))
}

/// Checks that the snapshot can be written without producing an inconsistent file.
fn validate(path: &Path, snap: &Snapshot) -> Result<()> {
    super::check_snapshot(path, snap, &["kind"])?;
    if !snap.time.is_finite() {
        return Err(IoError::invalid(
            path,
            format!("snapshot time {} is not finite", snap.time),
        ));
    }
    let n = snap.len();
    if u32::try_from(n).is_err() {
        return Err(IoError::invalid(path, format!("{n} particles is too many")));
    }
    Ok(())
}

/// Writes the whole `.vtu` document into `w`.
fn write_vtu_body<W: Write>(w: &mut W, snap: &Snapshot) -> std::io::Result<()> {
    let n = snap.len();
    let vx = snap.field("vx");
    let vy = snap.field("vy");
    let velocity = match (vx, vy) {
        (Some(vx), Some(vy)) if snap.field("velocity").is_none() => Some((vx, vy)),
        _ => None,
    };

    w.write_all(b"<?xml version=\"1.0\"?>\n")?;
    write!(
        w,
        "<!-- tait snapshot step={} time={} s; units:",
        snap.step,
        fmt_f64(snap.time)
    )?;
    for f in &snap.fields {
        let unit = if f.unit.is_empty() { "?" } else { &f.unit };
        write!(w, " {}={}", comment_safe(&f.name), comment_safe(unit))?;
    }
    if velocity.is_some() {
        let unit = vx.map(|f| f.unit.as_str()).unwrap_or("");
        write!(w, " velocity={}", comment_safe(unit))?;
    }
    // A 2D state lies in the plane z = 0; a 3D one carries its z.
    let points = if snap.z.is_empty() {
        "x y z=0"
    } else {
        "x y z"
    };
    writeln!(w, "; kind: 0=fluid 1=boundary; points: {points} in m -->")?;
    w.write_all(
        b"<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" \
          header_type=\"UInt64\">\n  <UnstructuredGrid>\n    <FieldData>\n",
    )?;
    writeln!(
        w,
        "      <DataArray type=\"Float64\" Name=\"TimeValue\" NumberOfTuples=\"1\" \
         format=\"ascii\">{}</DataArray>",
        fmt_f64(snap.time)
    )?;
    writeln!(
        w,
        "      <DataArray type=\"Int64\" Name=\"Step\" NumberOfTuples=\"1\" \
         format=\"ascii\">{}</DataArray>",
        snap.step
    )?;
    w.write_all(b"    </FieldData>\n")?;
    writeln!(
        w,
        "    <Piece NumberOfPoints=\"{n}\" NumberOfCells=\"{n}\">"
    )?;

    if velocity.is_some() {
        w.write_all(b"      <PointData Vectors=\"velocity\">\n")?;
    } else {
        w.write_all(b"      <PointData>\n")?;
    }
    for f in &snap.fields {
        array_open(w, "Float64", &f.name, 1)?;
        let mut b = B64::new(w, n * 8);
        for &v in &f.values {
            b.push(&v.to_le_bytes())?;
        }
        b.finish()?;
        array_close(w)?;
    }
    array_open(w, "Int32", "kind", 1)?;
    let mut b = B64::new(w, n * 4);
    for &k in &snap.kind {
        let code: i32 = match k {
            ParticleKind::Fluid => 0,
            ParticleKind::Boundary => 1,
        };
        b.push(&code.to_le_bytes())?;
    }
    b.finish()?;
    array_close(w)?;
    if let Some((vx, vy)) = velocity {
        array_open(w, "Float64", "velocity", 3)?;
        let mut b = B64::new(w, n * 24);
        for (&a, &c) in vx.values.iter().zip(&vy.values) {
            b.push(&a.to_le_bytes())?;
            b.push(&c.to_le_bytes())?;
            b.push(&0f64.to_le_bytes())?;
        }
        b.finish()?;
        array_close(w)?;
    }
    w.write_all(b"      </PointData>\n      <Points>\n")?;

    array_open(w, "Float64", "Points", 3)?;
    let mut b = B64::new(w, n * 24);
    for (i, (&x, &y)) in snap.x.iter().zip(&snap.y).enumerate() {
        b.push(&x.to_le_bytes())?;
        b.push(&y.to_le_bytes())?;
        b.push(&snap.z_of(i).to_le_bytes())?;
    }
    b.finish()?;
    array_close(w)?;
    w.write_all(b"      </Points>\n      <Cells>\n")?;

    array_open(w, "Int64", "connectivity", 1)?;
    let mut b = B64::new(w, n * 8);
    for i in 0..n as i64 {
        b.push(&i.to_le_bytes())?;
    }
    b.finish()?;
    array_close(w)?;
    array_open(w, "Int64", "offsets", 1)?;
    let mut b = B64::new(w, n * 8);
    for i in 1..=n as i64 {
        b.push(&i.to_le_bytes())?;
    }
    b.finish()?;
    array_close(w)?;
    array_open(w, "UInt8", "types", 1)?;
    let mut b = B64::new(w, n);
    for _ in 0..n {
        b.push(&[1u8])?; // VTK_VERTEX
    }
    b.finish()?;
    array_close(w)?;

    w.write_all(b"      </Cells>\n    </Piece>\n  </UnstructuredGrid>\n</VTKFile>\n")?;
    Ok(())
}

/// Opens a binary `<DataArray>` element, leaving the cursor where its base64 text goes.
fn array_open<W: Write>(w: &mut W, ty: &str, name: &str, comps: u32) -> std::io::Result<()> {
    write!(
        w,
        "        <DataArray type=\"{ty}\" Name=\"{}\"",
        xml_attr(name)
    )?;
    if comps != 1 {
        write!(w, " NumberOfComponents=\"{comps}\"")?;
    }
    w.write_all(b" format=\"binary\">")
}

/// Closes a `<DataArray>` element.
fn array_close<W: Write>(w: &mut W) -> std::io::Result<()> {
    w.write_all(b"</DataArray>\n")
}

/// Shortest text that parses back to exactly `v` (plain notation in a moderate range,
/// exponent notation outside it so tiny and huge values stay short).
pub(crate) fn fmt_f64(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 || (1e-5..1e16).contains(&a) || !v.is_finite() {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// Escapes text for use inside a double-quoted XML attribute.
fn xml_attr(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            '\n' => out.push_str("&#10;"),
            '\r' => out.push_str("&#13;"),
            '\t' => out.push_str("&#9;"),
            c => out.push(c),
        }
    }
    out
}

/// Makes text safe inside an XML comment (no `--`, no trailing `-`) and free of spaces, so the
/// `name=unit` list stays unambiguous.
fn comment_safe(s: &str) -> String {
    let mut out: String = s
        .chars()
        .map(|c| if c.is_whitespace() { '_' } else { c })
        .collect();
    while out.contains("--") {
        out = out.replace("--", "-_");
    }
    if out.ends_with('-') {
        out.push('_');
    }
    out
}

const B64_ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";

/// Input bytes buffered before encoding: a multiple of 3 (no padding mid-stream) and of 8.
const B64_CHUNK: usize = 3 * 8 * 2048;

/// Streaming base64 encoder for one VTK binary array: writes the UInt64 byte-count header and
/// then the pushed bytes as one continuous base64 stream.
struct B64<'a, W: Write> {
    out: &'a mut W,
    inbuf: Vec<u8>,
    outbuf: Vec<u8>,
}

impl<'a, W: Write> B64<'a, W> {
    /// Starts an array whose payload will be `nbytes` long.
    fn new(out: &'a mut W, nbytes: usize) -> Self {
        let mut inbuf = Vec::with_capacity(B64_CHUNK + 32);
        inbuf.extend_from_slice(&(nbytes as u64).to_le_bytes());
        Self {
            out,
            inbuf,
            outbuf: Vec::with_capacity(B64_CHUNK / 3 * 4 + 4),
        }
    }

    /// Appends payload bytes.
    #[inline]
    fn push(&mut self, bytes: &[u8]) -> std::io::Result<()> {
        self.inbuf.extend_from_slice(bytes);
        if self.inbuf.len() >= B64_CHUNK {
            self.drain()?;
        }
        Ok(())
    }

    /// Encodes and writes every complete 3-byte group buffered so far.
    fn drain(&mut self) -> std::io::Result<()> {
        let whole = self.inbuf.len() / 3 * 3;
        self.outbuf.clear();
        encode_groups(&self.inbuf[..whole], &mut self.outbuf);
        self.out.write_all(&self.outbuf)?;
        self.inbuf.drain(..whole);
        Ok(())
    }

    /// Writes the remaining bytes with `=` padding.
    fn finish(mut self) -> std::io::Result<()> {
        self.drain()?;
        let rest = &self.inbuf[..];
        let tail: [u8; 4] = match *rest {
            [] => return Ok(()),
            [a] => [
                B64_ALPHABET[(a >> 2) as usize],
                B64_ALPHABET[((a & 0x03) << 4) as usize],
                b'=',
                b'=',
            ],
            [a, b] => [
                B64_ALPHABET[(a >> 2) as usize],
                B64_ALPHABET[(((a & 0x03) << 4) | (b >> 4)) as usize],
                B64_ALPHABET[((b & 0x0f) << 2) as usize],
                b'=',
            ],
            _ => unreachable!("drain leaves fewer than 3 bytes"),
        };
        self.out.write_all(&tail)
    }
}

/// Base64-encodes `input` (length a multiple of 3) onto `out`.
fn encode_groups(input: &[u8], out: &mut Vec<u8>) {
    for g in input.chunks_exact(3) {
        let n = (u32::from(g[0]) << 16) | (u32::from(g[1]) << 8) | u32::from(g[2]);
        out.extend_from_slice(&[
            B64_ALPHABET[(n >> 18) as usize & 63],
            B64_ALPHABET[(n >> 12) as usize & 63],
            B64_ALPHABET[(n >> 6) as usize & 63],
            B64_ALPHABET[n as usize & 63],
        ]);
    }
}

/// A `.pvd` time collection: `(time, file)` entries in the order pushed, `file` relative to the
/// `.pvd` file's directory.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PvdCollection {
    entries: Vec<(f64, String)>,
}

impl PvdCollection {
    /// An empty collection.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds the dataset `file` (path relative to the `.pvd`, e.g. `frames/step_000100.vtu`) at
    /// simulated time `time`.
    pub fn push(&mut self, time: f64, file: impl Into<String>) {
        self.entries.push((time, file.into()));
    }

    /// The entries in push order.
    pub fn entries(&self) -> &[(f64, String)] {
        &self.entries
    }

    /// Number of entries.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether no entry has been pushed.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Writes the collection as a `.pvd` file (`VTKFile type="Collection"`) to `path`,
    /// atomically. Fails with [`IoError::Invalid`] if a time is not finite.
    pub fn write(&self, path: &Path) -> Result<()> {
        if let Some((t, f)) = self.entries.iter().find(|(t, _)| !t.is_finite()) {
            return Err(IoError::invalid(
                path,
                format!("time {t} of {f:?} is not finite"),
            ));
        }
        let mut s = String::with_capacity(128 + 96 * self.entries.len());
        s.push_str(PVD_HEAD);
        for (t, f) in &self.entries {
            s.push_str("    <DataSet timestep=\"");
            s.push_str(&fmt_f64(*t));
            s.push_str("\" group=\"\" part=\"0\" file=\"");
            s.push_str(&xml_attr(f));
            s.push_str("\"/>\n");
        }
        s.push_str(PVD_TAIL);
        super::atomic::write_atomic(path, s.as_bytes())
    }
}

/// The `.pvd` header, up to and including `<Collection>`.
const PVD_HEAD: &str = "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" \
                        byte_order=\"LittleEndian\">\n  <Collection>\n";
/// The closing tags every complete `.pvd` ends with.
const PVD_TAIL: &str = "  </Collection>\n</VTKFile>\n";

/// A `.pvd` grown one entry at a time during a run, complete after every append.
///
/// [`PvdCollection::write`] rewrites the whole file per snapshot (O(n²) bytes over a run of n
/// snapshots). This keeps the file open and, per entry, overwrites the closing tags with the new
/// `<DataSet …/>` line followed by the closing tags again: one positioned write of O(1) bytes,
/// after which the file is byte-for-byte what [`PvdCollection::write`] would write for the same
/// entries. The write is followed by `sync_data`: the `.vtu` it names was itself fsynced by
/// [`write_vtu`] just before, so one more fsync per snapshot keeps the collection from ever
/// naming data a power cut could lose, at the cost the snapshot already pays twice. A process
/// killed mid-append leaves the previous complete file unless the kernel tore a sub-page write
/// (not seen on local file systems).
#[derive(Debug)]
pub struct PvdAppender {
    path: PathBuf,
    file: std::fs::File,
    /// Offset of the closing tags.
    tail_at: u64,
    entries: usize,
}

impl PvdAppender {
    /// Creates (or truncates) `path` as an empty, complete collection, creating missing parent
    /// directories.
    pub fn create(path: &Path) -> Result<Self> {
        super::atomic::create_dir(&super::atomic::parent_dir(path))?;
        let werr = |source| IoError::Write {
            path: path.to_path_buf(),
            source,
        };
        let mut file = std::fs::File::create(path).map_err(werr)?;
        file.write_all(PVD_HEAD.as_bytes()).map_err(werr)?;
        file.write_all(PVD_TAIL.as_bytes()).map_err(werr)?;
        file.sync_data().map_err(werr)?;
        Ok(Self {
            path: path.to_path_buf(),
            file,
            tail_at: PVD_HEAD.len() as u64,
            entries: 0,
        })
    }

    /// Reopens a collection a previous run of the same writer left, keeping its first `entries`
    /// entries: `tail_at` is where the closing tags stood after them ([`PvdAppender::tail_at`]
    /// at a checkpoint). The later entries are dropped and the file is complete again.
    pub fn reopen(path: &Path, tail_at: u64, entries: usize) -> Result<Self> {
        use std::io::{Seek, SeekFrom};
        let werr = |source| IoError::Write {
            path: path.to_path_buf(),
            source,
        };
        let mut file = std::fs::OpenOptions::new()
            .write(true)
            .open(path)
            .map_err(|e| IoError::read(path, e))?;
        let have = file.metadata().map_err(|e| IoError::read(path, e))?.len();
        if tail_at < PVD_HEAD.len() as u64 || have < tail_at {
            return Err(IoError::invalid(
                path,
                format!(
                    "{have} bytes; the checkpoint recorded its entries ending at byte {tail_at}"
                ),
            ));
        }
        file.set_len(tail_at).map_err(werr)?;
        file.seek(SeekFrom::Start(tail_at)).map_err(werr)?;
        file.write_all(PVD_TAIL.as_bytes()).map_err(werr)?;
        file.sync_data().map_err(werr)?;
        Ok(Self {
            path: path.to_path_buf(),
            file,
            tail_at,
            entries,
        })
    }

    /// Offset of the closing tags: the end of the last entry.
    pub fn tail_at(&self) -> u64 {
        self.tail_at
    }

    /// Appends the dataset `file` (relative to the `.pvd`) at simulated time `time`, s; returns
    /// the bytes written (the entry line plus the closing tags: O(1) whatever the count).
    /// Fails with [`IoError::Invalid`] if `time` is not finite (the file is then unchanged).
    pub fn append(&mut self, time: f64, file: &str) -> Result<u64> {
        use std::io::{Seek, SeekFrom};
        if !time.is_finite() {
            return Err(IoError::invalid(
                &self.path,
                format!("time {time} of {file:?} is not finite"),
            ));
        }
        let mut line = String::with_capacity(96 + file.len() + PVD_TAIL.len());
        line.push_str("    <DataSet timestep=\"");
        line.push_str(&fmt_f64(time));
        line.push_str("\" group=\"\" part=\"0\" file=\"");
        line.push_str(&xml_attr(file));
        line.push_str("\"/>\n");
        let entry_len = line.len() as u64;
        line.push_str(PVD_TAIL);
        let path = &self.path;
        let werr = |source| IoError::Write {
            path: path.to_path_buf(),
            source,
        };
        self.file
            .seek(SeekFrom::Start(self.tail_at))
            .map_err(werr)?;
        self.file.write_all(line.as_bytes()).map_err(werr)?;
        self.file.sync_data().map_err(werr)?;
        self.tail_at += entry_len;
        self.entries += 1;
        Ok(line.len() as u64)
    }

    /// Entries appended so far.
    pub fn len(&self) -> usize {
        self.entries
    }

    /// Whether nothing has been appended.
    pub fn is_empty(&self) -> bool {
        self.entries == 0
    }

    /// Current size of the file, bytes.
    pub fn file_len(&self) -> u64 {
        self.tail_at + PVD_TAIL.len() as u64
    }
}

/// The `(timestep, file)` entries of a `.pvd` collection Tait wrote, in order (`file`
/// relative to the `.pvd`'s folder, XML entities decoded).
pub fn read_pvd(path: &Path) -> Result<Vec<(f64, String)>> {
    let text = std::fs::read_to_string(path).map_err(|e| IoError::read(path, e))?;
    let attr = |tag: &str, name: &str| -> Option<String> {
        let key = format!(" {name}=\"");
        let start = tag.find(&key)? + key.len();
        let len = tag[start..].find('"')?;
        Some(
            tag[start..start + len]
                .replace("&quot;", "\"")
                .replace("&lt;", "<")
                .replace("&gt;", ">")
                .replace("&apos;", "'")
                .replace("&amp;", "&"),
        )
    };
    let mut out = Vec::new();
    for tag in text.split("<DataSet").skip(1) {
        let tag = tag.split("/>").next().unwrap_or("");
        let time = attr(tag, "timestep")
            .and_then(|t| t.parse::<f64>().ok())
            .ok_or_else(|| IoError::parse(path, "a DataSet without a numeric timestep"))?;
        let file =
            attr(tag, "file").ok_or_else(|| IoError::parse(path, "a DataSet without a file"))?;
        out.push((time, file));
    }
    Ok(out)
}

/// The `step` of a `.vtu` Tait wrote, from its header comment (reads the first line or two).
pub fn vtu_step(path: &Path) -> Result<u64> {
    use std::io::Read;
    let mut head = [0u8; 512];
    let mut f = std::fs::File::open(path).map_err(|e| IoError::read(path, e))?;
    let n = f.read(&mut head).map_err(|e| IoError::read(path, e))?;
    let head = String::from_utf8_lossy(&head[..n]);
    head.split("step=")
        .nth(1)
        .and_then(|r| r.split(|c: char| !c.is_ascii_digit()).next())
        .and_then(|d| d.parse().ok())
        .ok_or_else(|| IoError::parse(path, "no `step=` in the header comment"))
}

/// Reads a `.vtu` Tait wrote ([`write_vtu`]) back into a [`Snapshot`], bit-exact: positions,
/// every scalar field with its unit (from the header comment), the `kind` array (absent: every
/// particle is `default_kind`), step and time. The derived `velocity` vector is not a field.
/// Files of other writers are read when they have the same shape (one inline piece, Float64
/// points and scalar arrays).
pub fn read_vtu(path: &Path, default_kind: ParticleKind) -> Result<Snapshot> {
    use vtkio::model::{Attribute, DataSet, IOBuffer, Piece};
    let step = vtu_step(path).unwrap_or(0);
    let head = {
        use std::io::Read;
        let mut head = [0u8; 4096];
        let mut f = std::fs::File::open(path).map_err(|e| IoError::read(path, e))?;
        let n = f.read(&mut head).map_err(|e| IoError::read(path, e))?;
        String::from_utf8_lossy(&head[..n]).into_owned()
    };
    let comment = head.split("-->").next().unwrap_or("");
    let time = comment
        .split("time=")
        .nth(1)
        .and_then(|r| r.split_whitespace().next())
        .and_then(|t| t.trim_end_matches(';').parse::<f64>().ok());
    let units: Vec<(String, String)> = comment
        .split("units:")
        .nth(1)
        .map(|u| u.split(';').next().unwrap_or(""))
        .unwrap_or("")
        .split_whitespace()
        .filter_map(|kv| kv.split_once('='))
        .map(|(k, v)| (k.to_owned(), v.to_owned()))
        .collect();
    let vtk = vtkio::Vtk::import(path).map_err(|e| IoError::parse(path, e.to_string()))?;
    let piece = match vtk.data {
        DataSet::UnstructuredGrid { mut pieces, .. } if pieces.len() == 1 => {
            match pieces.remove(0) {
                Piece::Inline(p) => *p,
                _ => return Err(IoError::invalid(path, "the piece is not inline")),
            }
        }
        _ => return Err(IoError::invalid(path, "not one UnstructuredGrid piece")),
    };
    let pts = match &piece.points {
        IOBuffer::F64(v) => v.clone(),
        IOBuffer::F32(v) => v.iter().map(|&x| f64::from(x)).collect(),
        _ => return Err(IoError::invalid(path, "points are not Float64/Float32")),
    };
    let n = pts.len() / 3;
    let mut snap = Snapshot {
        step,
        time: time.unwrap_or(0.0),
        x: pts.iter().step_by(3).copied().collect(),
        y: pts.iter().skip(1).step_by(3).copied().collect(),
        // A plane z = 0 is a 2D snapshot (what the 2D writer puts there).
        z: if pts.iter().skip(2).step_by(3).any(|&z| z != 0.0) {
            pts.iter().skip(2).step_by(3).copied().collect()
        } else {
            Vec::new()
        },
        kind: vec![default_kind; n],
        fields: Vec::new(),
    };
    for a in &piece.data.point {
        let Attribute::DataArray(d) = a else { continue };
        if d.elem.num_comp() != 1 {
            continue;
        }
        let vals: Vec<f64> = match &d.data {
            IOBuffer::F64(v) => v.clone(),
            IOBuffer::F32(v) => v.iter().map(|&x| f64::from(x)).collect(),
            IOBuffer::I32(v) => v.iter().map(|&x| f64::from(x)).collect(),
            _ => continue,
        };
        if vals.len() != n {
            return Err(IoError::invalid(
                path,
                format!("array {} has {} values for {n} points", d.name, vals.len()),
            ));
        }
        if d.name == "kind" {
            snap.kind = vals
                .iter()
                .map(|&k| {
                    if k == 0.0 {
                        ParticleKind::Fluid
                    } else {
                        ParticleKind::Boundary
                    }
                })
                .collect();
            continue;
        }
        let unit = units
            .iter()
            .find(|(k, _)| *k == d.name)
            .map_or("", |(_, u)| u.as_str());
        snap.fields
            .push(crate::sph::snapshot::Field::new(&d.name, unit, vals));
    }
    Ok(snap)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn b64(bytes: &[u8]) -> String {
        let mut out = Vec::new();
        let mut b = B64 {
            out: &mut out,
            inbuf: Vec::new(),
            outbuf: Vec::new(),
        };
        b.push(bytes).unwrap();
        b.finish().unwrap();
        String::from_utf8(out).unwrap()
    }

    #[test]
    fn base64_matches_rfc4648_vectors() {
        assert_eq!(b64(b""), "");
        assert_eq!(b64(b"f"), "Zg==");
        assert_eq!(b64(b"fo"), "Zm8=");
        assert_eq!(b64(b"foo"), "Zm9v");
        assert_eq!(b64(b"foob"), "Zm9vYg==");
        assert_eq!(b64(b"fooba"), "Zm9vYmE=");
        assert_eq!(b64(b"foobar"), "Zm9vYmFy");
    }

    #[test]
    fn base64_is_continuous_across_chunks() {
        let data: Vec<u8> = (0..(B64_CHUNK * 2 + 7))
            .map(|i| (i * 31 % 251) as u8)
            .collect();
        let mut whole = Vec::new();
        encode_groups(&data[..data.len() / 3 * 3], &mut whole);
        let streamed = {
            let mut out = Vec::new();
            let mut b = B64 {
                out: &mut out,
                inbuf: Vec::new(),
                outbuf: Vec::new(),
            };
            for c in data.chunks(5) {
                b.push(c).unwrap();
            }
            b.finish().unwrap();
            out
        };
        assert_eq!(&streamed[..whole.len()], &whole[..]);
        assert_eq!(streamed.len(), data.len().div_ceil(3) * 4);
    }

    #[test]
    fn comment_text_never_closes_the_comment() {
        assert!(!comment_safe("a--b-").contains("--"));
        assert!(!comment_safe("a--b-").ends_with('-'));
        assert_eq!(comment_safe("m/s"), "m/s");
    }

    #[test]
    fn read_vtu_round_trips_what_write_vtu_wrote() {
        use crate::sph::snapshot::Field;
        let dir = std::env::temp_dir().join(format!("tait-vtu-rt-{}", std::process::id()));
        let path = dir.join("snapshots/c_00003.vtu");
        let n = 7;
        let snap = Snapshot {
            step: 42,
            time: 0.1 + 0.2,
            x: (0..n).map(|i| i as f64 / 3.0).collect(),
            y: (0..n).map(|i| -(i as f64) * 1e-300).collect(),
            z: Vec::new(),
            kind: (0..n)
                .map(|i| {
                    if i % 3 == 0 {
                        ParticleKind::Boundary
                    } else {
                        ParticleKind::Fluid
                    }
                })
                .collect(),
            fields: vec![
                Field::new("vx", "m/s", (0..n).map(|i| (i as f64).sin()).collect()),
                Field::new("vy", "m/s", (0..n).map(|i| (i as f64).cos()).collect()),
                Field::new("p", "Pa", (0..n).map(|i| i as f64 * 1e5).collect()),
            ],
        };
        write_vtu(&path, &snap).expect("write");
        let back = read_vtu(&path, ParticleKind::Fluid).expect("read");
        assert_eq!(back, snap);
        let mut pvd = PvdCollection::new();
        pvd.push(0.3, "snapshots/c_00003.vtu");
        pvd.push(1.5, "snapshots/a&b.vtu");
        pvd.write(&dir.join("c.pvd")).expect("pvd");
        let entries = read_pvd(&dir.join("c.pvd")).expect("read pvd");
        assert_eq!(
            entries,
            vec![
                (0.3, "snapshots/c_00003.vtu".to_owned()),
                (1.5, "snapshots/a&b.vtu".to_owned())
            ]
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn fmt_f64_round_trips() {
        for v in [
            0.0,
            -0.0,
            0.5,
            1e-7,
            1e300,
            -3.25e-310,
            123456.789,
            f64::MAX,
        ] {
            assert_eq!(fmt_f64(v).parse::<f64>().unwrap().to_bits(), v.to_bits());
        }
    }
}
