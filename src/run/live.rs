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
    /// `u_vs_y`, `v_vs_x` (cavity centre lines), `T_vs_d` (heat plate centre line), as in
    /// `profiles.csv`.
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
/// against. Steady references (the heat plate's series, Ghia's cavity tables) give exactly what
/// the summary reports when `snap` is the final state. Transient references give the state's own
/// figure: Taylor–Green's `peak_speed_decay_rel` at `snap.time` (the summary keeps the max over
/// all snapshots), the dam break's `front_points` covered by this one state (the summary scores
/// the whole front series); Poiseuille, Couette and hydrostatic cases have no live score.
pub fn live_score(case: &Case, snap: &Snapshot) -> Option<LiveScore> {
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
                    profiles(&rows, label)
                })
                .unwrap_or_default();
            (errors, profiles)
        }
        Physics::Fluid(spec) => match spec.reference {
            FluidReference::Ghia1982Re100 | FluidReference::Ghia1982Re1000 => {
                let (errors, rows) = super::steady_score(case, snap).ok()?;
                let label = match spec.reference {
                    FluidReference::Ghia1982Re100 => "Ghia, Ghia & Shin 1982, Re = 100",
                    _ => "Ghia, Ghia & Shin 1982, Re = 1000",
                };
                (errors, profiles(&rows, label))
            }
            FluidReference::TaylorGreen | FluidReference::MartinMoyce => (
                super::score_states(case, std::slice::from_ref(snap)).ok()?,
                Vec::new(),
            ),
            _ => return None,
        },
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

/// (axis, axis unit, quantity, unit) of a profile of `profiles.csv`.
fn describe(name: &str) -> (&'static str, &'static str, &'static str, &'static str) {
    match name {
        "u_vs_y" => ("y/L", "1", "u/U", "1"),
        "v_vs_x" => ("x/L", "1", "v/U", "1"),
        "T_vs_d" => ("distance from the hot edge", "m", "T", "degC"),
        _ => ("coordinate", "", "value", ""),
    }
}

/// Groups profile rows by name (in order of first appearance) into [`Profile`]s.
fn profiles(rows: &[ProfileRow], label: &str) -> Vec<Profile> {
    let mut out: Vec<Profile> = Vec::new();
    for (name, c, v, r) in rows {
        let i = match out.iter().position(|p| &p.name == name) {
            Some(i) => i,
            None => {
                let (axis, axis_unit, quantity, unit) = describe(name);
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
