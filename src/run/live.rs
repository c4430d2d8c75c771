//! The live score: a state's error against the case's reference while the run goes, with the
//! scoring code the final summary uses (no second implementation). No async, no I/O: the
//! service calls [`live_score`] on the solver thread for the snapshots it streams.

use super::heat;
use crate::cases::fluid::FluidReference;
use crate::cases::model::{Case, Physics};
use crate::cases::reference::heat_plate::{centre_line_profile, PlateReference};
use crate::cases::reference::ProfileRow;
use crate::sph::snapshot::Snapshot;
use serde::Serialize;
use std::collections::BTreeMap;

/// One sampled profile beside its reference, for plotting.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Profile {
    /// `u_vs_y`, `v_vs_x` (cavity centre lines; `u_vs_y` is also the channel flows' profile
    /// across), `T_vs_d` (heat plate centre line), `p_vs_y` (hydrostatic tank), `front_vs_T`
    /// (dam break), as in `profiles.csv`.
    pub name: String,
    /// The coordinate along the profile (`y/L`, `x/L`, `d`).
    pub axis: String,
    /// Its unit (`1` for fractions of the cavity side, `m`).
    pub axis_unit: String,
    /// The plotted quantity (`u/U`, `v/U`, `T`).
    pub quantity: String,
    /// Its unit (`1` for fractions of the lid speed, `degC`).
    pub unit: String,
    /// [coordinate, SPH value] pairs.
    pub sampled: Vec<[f64; 2]>,
    /// [coordinate, reference value] pairs (Ghia's table points, or the exact solution at the
    /// sampled coordinates).
    pub reference: Vec<[f64; 2]>,
    pub reference_label: String,
}

/// A state's score: the error figures (names and units as `summary.json`'s `errors`) and the
/// profiles behind them.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LiveScore {
    /// Step of the scored state.
    pub step: u64,
    /// Simulated time of the scored state, s.
    pub time: f64,
    pub errors: BTreeMap<String, f64>,
    pub profiles: Vec<Profile>,
}

/// The score of one state of a run of `case`, or `None` when the case has nothing to score
/// against, from that state alone: exactly what the summary reports for the steady references
/// (the heat plate's series, Ghia's cavity tables, the channel flows' steady profile, the
/// hydrostatic bottom pressure) when `snap` is the final state; the transient figures
/// (Taylor–Green's decay, the channel flows' transient L∞, the dam break's front) of this one
/// state. A run's stream uses a [`LiveScorer`], which carries the transient figures over the
/// run's output snapshots as the summary does.
pub fn live_score(case: &Case, snap: &Snapshot) -> Option<LiveScore> {
    let mut s = LiveScorer::new(case.clone());
    s.record(snap);
    s.score(snap)
}

/// The live score of a run: [`LiveScorer::record`] every output snapshot (the transient
/// figures' maximum over time and the dam break's front series, as the summary keeps them) and
/// [`LiveScorer::score`] the states to show. The last score of a run that ran to its end, on
/// its final state, has the summary's figures; after a resume the transient figures count
/// from the resumed state.
#[derive(Debug, Clone)]
pub struct LiveScorer {
    case: Case,
    worst: Option<f64>,
    front: Vec<(f64, f64)>,
}

impl LiveScorer {
    pub fn new(case: Case) -> Self {
        Self {
            case,
            worst: None,
            front: Vec::new(),
        }
    }

    /// Takes an output snapshot into the transient figures (O(particles)).
    pub fn record(&mut self, snap: &Snapshot) {
        let Physics::Fluid(spec) = &self.case.physics else {
            return;
        };
        if let Some(e) = super::fluid::state_error(&self.case, spec, snap) {
            self.worst = Some(self.worst.map_or(e, |w| w.max(e)));
        }
        if spec.reference == FluidReference::MartinMoyce {
            if let Some(p) = super::fluid::FrontScale::of(&self.case, spec).point(snap) {
                self.front.push(p);
            }
        }
    }

    /// The score of `snap` (an output snapshot already recorded, or a live one: its own
    /// transient figure and front point then join the recorded ones for this score only).
    pub fn score(&self, snap: &Snapshot) -> Option<LiveScore> {
        let case = &self.case;
        let (errors, profiles) = match &case.physics {
            Physics::Heat(spec) => {
                let errors = heat::errors(case, spec, snap);
                let profiles = PlateReference::from_case(case, spec)
                    .map(|r| {
                        let steady = case.run.stop == crate::cases::model::StopRule::Steady;
                        let dx = crate::cases::build::spacing(case);
                        let t = snap.time;
                        let rows = if steady || !r.transient_applies(spec) {
                            centre_line_profile(&r, snap, dx, |x, y| r.steady(x, y))
                        } else {
                            centre_line_profile(&r, snap, dx, |x, y| r.transient(x, y, t))
                        };
                        let label = if steady {
                            "exact steady solution (series)"
                        } else {
                            "exact transient solution (series)"
                        };
                        profiles(&rows, label, &FluidReference::None)
                    })
                    .unwrap_or_default();
                (errors, profiles)
            }
            Physics::Fluid(spec) => {
                if spec.reference == FluidReference::None {
                    return None;
                }
                let own = super::fluid::state_error(case, spec, snap);
                let worst = match (self.worst, own) {
                    (Some(w), Some(e)) => Some(w.max(e)),
                    (w, e) => w.or(e),
                };
                let mut front = self.front.clone();
                if spec.reference == FluidReference::MartinMoyce {
                    if let Some(p) = super::fluid::FrontScale::of(case, spec).point(snap) {
                        if front.last().is_none_or(|l| l.0 < p.0) {
                            front.push(p);
                        }
                    }
                }
                let (errors, rows) = super::fluid::figures(case, spec, snap, worst, &front);
                let label = match spec.reference {
                    FluidReference::Ghia1982Re100
                    | FluidReference::Ghia1982Re1000
                    | FluidReference::Albensoeder2005Re1000 => {
                        spec.reference.cavity_table().map_or("", |t| t.label())
                    }
                    FluidReference::Poiseuille => "Poiseuille series (Morris et al. 1997)",
                    FluidReference::Couette => "Couette series (Morris et al. 1997)",
                    FluidReference::Hydrostatic => "hydrostatic ρ₀|g|(H − y)",
                    FluidReference::MartinMoyce => "Martin & Moyce 1952, n² = 2",
                    FluidReference::DuctPoiseuille => "duct Poiseuille series (White 2006)",
                    FluidReference::TaylorGreen
                    | FluidReference::Beltrami
                    | FluidReference::None => "",
                };
                (errors, profiles(&rows, label, &spec.reference))
            }
        };
        if errors.is_empty() && profiles.is_empty() {
            return None;
        }
        Some(LiveScore {
            step: snap.step,
            time: snap.time,
            errors,
            profiles,
        })
    }
}

/// (axis, axis unit, quantity, unit) of a profile of `profiles.csv`.
fn describe(
    name: &str,
    reference: &FluidReference,
) -> (&'static str, &'static str, &'static str, &'static str) {
    let channel = matches!(
        reference,
        FluidReference::Poiseuille | FluidReference::Couette
    );
    match name {
        "u_vs_y" if channel => ("y", "m", "u", "m/s"),
        "u_vs_y" => ("y/L", "1", "u/U", "1"),
        "v_vs_x" => ("x/L", "1", "v/U", "1"),
        "T_vs_d" => ("distance from the hot edge", "m", "T", "degC"),
        "p_vs_y" => ("y", "m", "p", "Pa"),
        "front_vs_T" => ("T = t√(2g/a)", "1", "Z = x_front/a", "1"),
        _ => ("coordinate", "", "value", ""),
    }
}

/// Groups profile rows by name (in order of first appearance) into [`Profile`]s.
fn profiles(rows: &[ProfileRow], label: &str, reference: &FluidReference) -> Vec<Profile> {
    let mut out: Vec<Profile> = Vec::new();
    for (name, c, v, r) in rows {
        let i = match out.iter().position(|p| &p.name == name) {
            Some(i) => i,
            None => {
                let (axis, axis_unit, quantity, unit) = describe(name, reference);
                out.push(Profile {
                    name: name.clone(),
                    axis: axis.to_owned(),
                    axis_unit: axis_unit.to_owned(),
                    quantity: quantity.to_owned(),
                    unit: unit.to_owned(),
                    sampled: Vec::new(),
                    reference: Vec::new(),
                    reference_label: label.to_owned(),
                });
                out.len() - 1
            }
        };
        out[i].sampled.push([*c, *v]);
        out[i].reference.push([*c, *r]);
    }
    out
}
