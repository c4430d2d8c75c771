//! JSON output: the `final.json` results contract and pretty JSON for any serialisable value.
//!
//! # `final.json`
//!
//! ```json
//! {"time": 0.5,
//!  "particles": {"x": [..], "y": [..], "kind": ["fluid", "boundary", ..],
//!                "T": [..], "vx": [..], ...}}
//! ```
//!
//! Field names are the keys next to `x`, `y` and `kind`, in the snapshot's field order. Numbers
//! are written with the shortest representation that parses back to the same `f64` (serde_json
//! uses ryu), so a round trip is bit-exact. JSON has no NaN or infinity: **a non-finite value is
//! written as `null`**, and `null` reads back as NaN (the sign of an infinity is lost). Units and
//! the step index are not part of the contract; [`read_final_json`] takes units from
//! [`unit_of`] and sets the step to 0.

use std::fmt;
use std::io::Write;
use std::path::Path;

use serde::de::{self, DeserializeSeed, MapAccess, Visitor};
use serde::ser::{SerializeMap, SerializeSeq};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::sph::snapshot::{Field, ParticleKind, Snapshot};

use super::atomic::write_atomic_with;
use super::{IoError, Result};

/// The SI unit of a field of the results contract, by name: `T`→`degC`, `vx`/`vy`→`m/s`,
/// `rho`→`kg/m^3`, `p`→`Pa`, `m`→`kg`, `V`→`m^2` (2D: area per unit depth), anything else `1`.
pub fn unit_of(field_name: &str) -> &'static str {
    match field_name {
        "T" => "degC",
        "vx" | "vy" => "m/s",
        "rho" => "kg/m^3",
        "p" => "Pa",
        "m" => "kg",
        "V" => "m^2",
        _ => "1",
    }
}

/// Writes `value` as pretty-printed JSON (with a trailing newline) to `path`, atomically.
pub fn write_json<T: Serialize + ?Sized>(path: &Path, value: &T) -> Result<()> {
    write_atomic_with(path, |w| {
        serde_json::to_writer_pretty(&mut *w, value).map_err(std::io::Error::other)?;
        w.write_all(b"\n")
    })
}

/// Writes `snap` as `final.json` (compact) to `path`, atomically. Non-finite numbers become
/// `null`. Fails with [`IoError::Invalid`] when lengths disagree or a field is called `x`, `y`
/// or `kind`, or when two fields share a name.
pub fn write_final_json(path: &Path, snap: &Snapshot) -> Result<()> {
    super::check_snapshot(path, snap, &["x", "y", "kind"])?;
    write_atomic_with(path, |w| {
        serde_json::to_writer(&mut *w, &FinalJson(snap)).map_err(std::io::Error::other)?;
        w.write_all(b"\n")
    })
}

/// Reads a `final.json` written by [`write_final_json`] (or any file of the same contract).
/// `null` values become NaN, units come from [`unit_of`], the step is 0, unknown top-level keys
/// are ignored.
pub fn read_final_json(path: &Path) -> Result<Snapshot> {
    let bytes = std::fs::read(path).map_err(|e| IoError::read(path, e))?;
    let parsed: FinalIn =
        serde_json::from_slice(&bytes).map_err(|e| IoError::parse(path, e.to_string()))?;
    let FinalIn { time, particles } = parsed;
    let p = particles.ok_or_else(|| IoError::invalid(path, "missing \"particles\""))?;
    let x =
        p.x.ok_or_else(|| IoError::invalid(path, "missing \"particles.x\""))?;
    let y =
        p.y.ok_or_else(|| IoError::invalid(path, "missing \"particles.y\""))?;
    let kind = p
        .kind
        .ok_or_else(|| IoError::invalid(path, "missing \"particles.kind\""))?;
    let n = x.len();
    // A 2D file has no "z"; a 3D one has one value per particle.
    let z = p.z.unwrap_or_default();
    if !z.is_empty() && z.len() != n {
        return Err(IoError::invalid(
            path,
            format!("particles.z has {} values for {n} particles", z.len()),
        ));
    }
    if y.len() != n || kind.len() != n {
        return Err(IoError::invalid(
            path,
            format!(
                "particles have {} x, {} y and {} kind values",
                n,
                y.len(),
                kind.len()
            ),
        ));
    }
    if let Some(f) = p.fields.iter().find(|f| f.values.len() != n) {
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
    Ok(Snapshot {
        step: 0,
        time: time
            .ok_or_else(|| IoError::invalid(path, "missing \"time\""))?
            .unwrap_or(f64::NAN),
        x,
        y,
        z,
        kind,
        fields: p.fields,
    })
}

/// Serialises a float slice with `null` for non-finite values.
struct Floats<'a>(&'a [f64]);

impl Serialize for Floats<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        let mut seq = s.serialize_seq(Some(self.0.len()))?;
        for &v in self.0 {
            if v.is_finite() {
                seq.serialize_element(&v)?;
            } else {
                seq.serialize_element(&())?;
            }
        }
        seq.end()
    }
}

/// Serialises kinds as their lowercase names.
struct Kinds<'a>(&'a [ParticleKind]);

impl Serialize for Kinds<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.collect_seq(self.0.iter().map(|k| k.as_str()))
    }
}

/// The `particles` object of `final.json`.
struct Particles<'a>(&'a Snapshot);

impl Serialize for Particles<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        let snap = self.0;
        let dims = if snap.is_3d() { 4 } else { 3 };
        let mut m = s.serialize_map(Some(dims + snap.fields.len()))?;
        m.serialize_entry("x", &Floats(&snap.x))?;
        m.serialize_entry("y", &Floats(&snap.y))?;
        if snap.is_3d() {
            m.serialize_entry("z", &Floats(&snap.z))?;
        }
        m.serialize_entry("kind", &Kinds(&snap.kind))?;
        for f in &snap.fields {
            m.serialize_entry(&f.name, &Floats(&f.values))?;
        }
        m.end()
    }
}

/// The whole `final.json` document.
struct FinalJson<'a>(&'a Snapshot);

impl Serialize for FinalJson<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        let mut m = s.serialize_map(Some(2))?;
        let t = self.0.time;
        m.serialize_entry("time", &t.is_finite().then_some(t))?;
        m.serialize_entry("particles", &Particles(self.0))?;
        m.end()
    }
}

/// Top level of `final.json` on read. `time` is `Some(None)` for `null`.
#[derive(Deserialize)]
struct FinalIn {
    #[serde(default, deserialize_with = "some_nullable")]
    time: Option<Option<f64>>,
    particles: Option<ParticlesIn>,
}

/// Distinguishes a missing `time` (None) from `"time": null` (Some(None)).
fn some_nullable<'de, D: Deserializer<'de>>(
    d: D,
) -> std::result::Result<Option<Option<f64>>, D::Error> {
    Option::<f64>::deserialize(d).map(Some)
}

/// The `particles` object on read, fields kept in file order.
struct ParticlesIn {
    x: Option<Vec<f64>>,
    y: Option<Vec<f64>>,
    z: Option<Vec<f64>>,
    kind: Option<Vec<ParticleKind>>,
    fields: Vec<Field>,
}

impl<'de> Deserialize<'de> for ParticlesIn {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        d.deserialize_map(ParticlesVisitor)
    }
}

struct ParticlesVisitor;

impl<'de> Visitor<'de> for ParticlesVisitor {
    type Value = ParticlesIn;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("an object of per-particle arrays")
    }

    fn visit_map<A: MapAccess<'de>>(
        self,
        mut map: A,
    ) -> std::result::Result<ParticlesIn, A::Error> {
        let mut out = ParticlesIn {
            x: None,
            y: None,
            z: None,
            kind: None,
            fields: Vec::new(),
        };
        while let Some(key) = map.next_key::<String>()? {
            match key.as_str() {
                "x" => out.x = Some(map.next_value_seed(NullableFloats)?),
                "y" => out.y = Some(map.next_value_seed(NullableFloats)?),
                "z" => out.z = Some(map.next_value_seed(NullableFloats)?),
                "kind" => out.kind = Some(map.next_value()?),
                _ => {
                    if out.fields.iter().any(|f| f.name == key) {
                        return Err(de::Error::custom(format!("duplicate field {key:?}")));
                    }
                    let values = map.next_value_seed(NullableFloats)?;
                    out.fields.push(Field::new(&key, unit_of(&key), values));
                }
            }
        }
        Ok(out)
    }
}

/// Reads a JSON array of numbers or `null`s into floats, `null` → NaN, without an intermediate
/// `Vec<Option<f64>>`.
struct NullableFloats;

impl<'de> DeserializeSeed<'de> for NullableFloats {
    type Value = Vec<f64>;

    fn deserialize<D: Deserializer<'de>>(self, d: D) -> std::result::Result<Vec<f64>, D::Error> {
        d.deserialize_seq(self)
    }
}

impl<'de> Visitor<'de> for NullableFloats {
    type Value = Vec<f64>;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("an array of numbers or nulls")
    }

    fn visit_seq<A: de::SeqAccess<'de>>(
        self,
        mut seq: A,
    ) -> std::result::Result<Vec<f64>, A::Error> {
        let mut v = Vec::with_capacity(seq.size_hint().unwrap_or(0));
        while let Some(x) = seq.next_element::<Option<f64>>()? {
            v.push(x.unwrap_or(f64::NAN));
        }
        Ok(v)
    }
}
