//! A particle snapshot: positions plus named per-particle fields, the one shape every consumer
//! (VTK/JSON/CSV writers, the WebSocket stream, reference-error scoring) reads.
//!
//! Plain data: the numerics fill it, the layers above serialise it. Units are SI (temperatures in
//! °C) and carried with each field.

use serde::{Deserialize, Serialize};

/// What a particle is, as output consumers see it. "fluid" covers every moving/inner particle of
/// any physics (the heat plate's inner particles too); "boundary" covers walls and ghosts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ParticleKind {
    Fluid,
    Boundary,
}

impl ParticleKind {
    pub fn as_str(self) -> &'static str {
        match self {
            ParticleKind::Fluid => "fluid",
            ParticleKind::Boundary => "boundary",
        }
    }
}

/// One named scalar field over all particles of a snapshot.
#[derive(Debug, Clone, PartialEq)]
pub struct Field {
    /// Stable name from the results contract: `T`, `vx`, `vy`, `rho`, `p`, …
    pub name: String,
    /// SI unit (`degC`, `m/s`, `kg/m^3`, `Pa`, `1`).
    pub unit: String,
    pub values: Vec<f64>,
}

impl Field {
    pub fn new(name: &str, unit: &str, values: Vec<f64>) -> Self {
        Self {
            name: name.to_owned(),
            unit: unit.to_owned(),
            values,
        }
    }
}

/// Positions, kinds and fields of every particle at one instant.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Snapshot {
    /// Step index at which the snapshot was taken.
    pub step: u64,
    /// Simulated time, s.
    pub time: f64,
    /// x coordinates, m.
    pub x: Vec<f64>,
    /// y coordinates, m.
    pub y: Vec<f64>,
    /// z coordinates, m, of a 3D snapshot; empty for a 2D one (every consumer then writes the
    /// plane z = 0, and 2D files and messages are unchanged).
    pub z: Vec<f64>,
    pub kind: Vec<ParticleKind>,
    pub fields: Vec<Field>,
}

impl Snapshot {
    /// Largest |a − b| over positions and every field of two snapshots of the same particles
    /// (fields paired by position in the list; they must have the same names).
    pub fn max_difference(&self, other: &Snapshot) -> f64 {
        let mut d: f64 = 0.0;
        for (u, v) in self
            .x
            .iter()
            .zip(&other.x)
            .chain(self.y.iter().zip(&other.y))
            .chain(self.z.iter().zip(&other.z))
        {
            d = d.max((u - v).abs());
        }
        for (fa, fb) in self.fields.iter().zip(&other.fields) {
            debug_assert_eq!(fa.name, fb.name);
            for (u, v) in fa.values.iter().zip(&fb.values) {
                d = d.max((u - v).abs());
            }
        }
        d
    }

    pub fn len(&self) -> usize {
        self.x.len()
    }

    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// The field called `name`, if present.
    pub fn field(&self, name: &str) -> Option<&Field> {
        self.fields.iter().find(|f| f.name == name)
    }

    /// The particles of one kind, in their order, with every field (the per-kind VTK series:
    /// a colour map over the fluid file spans the physical range, never the ghosts').
    pub fn of_kind(&self, kind: ParticleKind) -> Snapshot {
        let keep: Vec<usize> = (0..self.len()).filter(|&i| self.kind[i] == kind).collect();
        self.select(&keep)
    }

    /// The particles at `idx` (each < `len()`), in that order, with every field.
    pub fn select(&self, idx: &[usize]) -> Snapshot {
        self.select_fields(idx, |_| true)
    }

    /// The particles at `idx` (each < `len()`), in that order, with the fields whose name
    /// `keep` accepts (the others are not copied).
    pub fn select_fields(&self, idx: &[usize], keep: impl Fn(&str) -> bool) -> Snapshot {
        let pick = |v: &[f64]| idx.iter().map(|&i| v[i]).collect::<Vec<f64>>();
        Snapshot {
            step: self.step,
            time: self.time,
            x: pick(&self.x),
            y: pick(&self.y),
            z: if self.z.is_empty() {
                Vec::new()
            } else {
                pick(&self.z)
            },
            kind: idx.iter().map(|&i| self.kind[i]).collect(),
            fields: self
                .fields
                .iter()
                .filter(|f| keep(&f.name))
                .map(|f| Field {
                    name: f.name.clone(),
                    unit: f.unit.clone(),
                    values: pick(&f.values),
                })
                .collect(),
        }
    }

    /// Whether the snapshot is of a 3D scene (it has z coordinates).
    pub fn is_3d(&self) -> bool {
        !self.z.is_empty()
    }

    /// z of particle `i`, m (0 in a 2D snapshot).
    #[inline]
    pub fn z_of(&self, i: usize) -> f64 {
        self.z.get(i).copied().unwrap_or(0.0)
    }

    /// The coordinates along `axis` (0 x, 1 y, 2 z; z is empty in a 2D snapshot), m.
    pub fn coord(&self, axis: usize) -> &[f64] {
        match axis {
            0 => &self.x,
            1 => &self.y,
            _ => &self.z,
        }
    }

    /// Particles of `kind`.
    pub fn count(&self, kind: ParticleKind) -> usize {
        self.kind.iter().filter(|&&k| k == kind).count()
    }
}
