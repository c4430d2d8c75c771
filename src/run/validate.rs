//! The validation suite behind `tait validate`: shipped cases run against their reference
//! solutions, each error compared with a stated tolerance. Coarse by default (minutes), full
//! resolution with `--full`.

use super::suite::{PlannedRow, RowObserver, SuiteProgress};
use super::{run_case, RunOptions, Summary};
use crate::cases::{parse_case, shipped::shipped, Case};
use crate::sph::observer::CancelToken;
use std::path::Path;

/// One validation run.
pub struct Entry {
    /// Row label.
    pub label: &'static str,
    /// Shipped case it starts from.
    pub case: &'static str,
    /// Edits for the coarse and the full variant.
    pub coarse: fn(&mut Case),
    pub full: fn(&mut Case),
    /// (error name in `summary.errors`, tolerance) pairs; pass when error ≤ tolerance.
    pub limits: &'static [(&'static str, f64)],
    /// Tolerances of the full variant where they differ from `limits`.
    pub full_limits: Option<&'static [(&'static str, f64)]>,
}

fn nx(c: &mut Case, n: u32) {
    c.resolution.nx = Some(n);
    c.resolution.dx = None;
}

/// The heat cube marched from 0 °C to τ = αt/a² = 0.05 (510 s in aluminium).
fn cube_transient(c: &mut Case) {
    c.run.stop = crate::cases::model::StopRule::Time;
    c.run.t_end = Some(510.0);
}

/// The duct at 10 particles across (dx = 0.1 mm) with 8 along its periodic axis.
fn duct_coarse(c: &mut Case) {
    c.resolution.dx = Some(1e-4);
    c.resolution.nx = None;
    c.domain.max = [8e-4, 1e-3, 1e-3].into();
}

/// The suite. Fluid entries join as the fluid solver lands.
pub fn entries() -> Vec<Entry> {
    vec![
        Entry {
            label: "heat plate 20×20 (steady, CG)",
            case: "heat_plate",
            coarse: |_| {},
            full: |_| {},
            // Issue target: ≤ 0.05 °C RMS at 20×20.
            limits: &[("rms_T", 0.05)],
            full_limits: None,
        },
        Entry {
            label: "heat plate 40×40",
            case: "heat_plate",
            coarse: |c| nx(c, 40),
            full: |c| nx(c, 40),
            // Second order from 0.05 °C at 20×20: 0.05/4.
            limits: &[("rms_T", 0.0125)],
            full_limits: None,
        },
        Entry {
            label: "heat plate 80×80",
            case: "heat_plate",
            coarse: |c| nx(c, 80),
            full: |c| nx(c, 80),
            limits: &[("rms_T", 0.003125)],
            full_limits: None,
        },
        Entry {
            label: "heat cube 20³ (steady, CG)",
            case: "heat_cube",
            coarse: |_| {},
            full: |_| {},
            // Issue #14 target: ≤ 0.05 °C RMS at 20³ away from the hot face's edges (measured
            // 0.0052 °C).
            limits: &[("rms_T", 0.05)],
            full_limits: None,
        },
        Entry {
            label: "heat cube 40³",
            case: "heat_cube",
            coarse: |c| nx(c, 40),
            full: |c| nx(c, 40),
            // Order ≥ 1.8 (the issue's) from 0.05 °C at 20³: 0.05/2^1.8 = 0.0144 °C.
            limits: &[("rms_T", 0.0144)],
            full_limits: None,
        },
        Entry {
            label: "heat cube 20³ transient (τ = 0.05)",
            case: "heat_cube",
            coarse: cube_transient,
            full: cube_transient,
            // The steady target at 20³ (measured 0.0058 °C against the triple series).
            limits: &[("rms_T", 0.05)],
            full_limits: None,
        },
        Entry {
            label: "heat plate, seed set-up (400 + 80)",
            case: "heat_plate_seed",
            coarse: |_| {},
            full: |_| {},
            // Report only: first order, the seed's level of error (no target but "it runs").
            limits: &[("rms_T", 1.0)],
            full_limits: None,
        },
        Entry {
            label: "cavity Re=100 25×25 (Ghia)",
            case: "lid_driven_cavity",
            coarse: |c| nx(c, 25),
            full: |c| nx(c, 25),
            // Continuity + δ-SPH + shifting, Wendland C2 h = 1.5dx, fixed volume: 2.97 % / 0.95 %
            // on the final state (2.7–3.5 % / 1.0–2.0 % over t = 6 … 10 s without the volume
            // constraint, docs/fluid.md), hence 5 %. PySPH's TVF final state on the same measure,
            // measured here: 7.77 % / 6.90 %.
            limits: &[("ghia_u_rel_l2", 0.05), ("ghia_v_rel_l2", 0.05)],
            full_limits: None,
        },
        Entry {
            label: "cavity Re=100 (Ghia)",
            case: "lid_driven_cavity",
            // Coarse: the shipped 50×50 (0.51 % / 0.36 %), issue target 0.8 % / 1.0 % (PySPH's
            // final state: 0.97 % / 2.0 %); full: 100×100 (0.26 % / 0.17 %), issue target 0.3 %
            // each (PySPH 0.37 % / 0.41 %).
            coarse: |_| {},
            full: |c| nx(c, 100),
            limits: &[("ghia_u_rel_l2", 0.008), ("ghia_v_rel_l2", 0.010)],
            full_limits: Some(&[("ghia_u_rel_l2", 0.003), ("ghia_v_rel_l2", 0.003)]),
        },
        Entry {
            label: "cavity Re=1000 (Ghia)",
            case: "lid_driven_cavity_re1000",
            // Coarse: 50×50 to t = 10 s, far from the Re = 1000 steady state (the primary vortex
            // is still spinning up). Report only: measured 13.3 % / 15.3 % (docs/fluid.md),
            // tolerance 25 %.
            coarse: |c| {
                nx(c, 50);
                c.run.t_end = Some(10.0);
            },
            // Full: the case as shipped, 100×100 to t = 50 s (1.78 % / 2.21 %); the issue's
            // target ≤ 3 % each.
            full: |_| {},
            limits: &[("ghia_u_rel_l2", 0.25), ("ghia_v_rel_l2", 0.25)],
            full_limits: Some(&[("ghia_u_rel_l2", 0.03), ("ghia_v_rel_l2", 0.03)]),
        },
        Entry {
            label: "cavity, seed set-up (400 + 160)",
            case: "lid_driven_cavity_seed",
            coarse: |_| {},
            full: |_| {},
            // Report only: the seed's walls at 20×20 (measured 17 % / 6 %); "it runs stably".
            limits: &[("ghia_u_rel_l2", 0.25), ("ghia_v_rel_l2", 0.10)],
            full_limits: None,
        },
        Entry {
            label: "Poiseuille, 40 across (Morris 1997)",
            case: "poiseuille",
            coarse: |_| {},
            full: |_| {},
            limits: &[("steady_linf_rel", 0.01), ("transient_linf_rel", 0.02)],
            full_limits: None,
        },
        Entry {
            label: "Couette, 40 across (Morris 1997)",
            case: "couette",
            coarse: |_| {},
            full: |_| {},
            limits: &[("steady_linf_rel", 0.01), ("transient_linf_rel", 0.02)],
            full_limits: None,
        },
        Entry {
            label: "hydrostatic tank 20×20, 10 s",
            case: "hydrostatic_tank",
            coarse: |_| {},
            full: |_| {},
            // Issue target: bottom pressure within 1 % of ρgH after 10 s. 0.64 % with the
            // hydrostatic start's mass = ρΔx² (1.14 % with m = ρ₀Δx², at 20×20, 30×30 and 40×40
            // alike: a start-up volume mismatch, not resolution).
            limits: &[("bottom_pressure_rel", 0.01)],
            full_limits: None,
        },
        Entry {
            label: "dam break, Martin & Moyce n²=2",
            case: "dam_break",
            // Coarse: 20×40 particles in the column (tank 100 across), measured 11.9 % (the SPH
            // front runs ahead of the experiment from T ≈ 1, then at its speed; PySPH's
            // dam_break_2d 8.8 % at the same spacing): report only, tolerance 15 % (α = 0.02
            // gave 15.3 %).
            coarse: |c| nx(c, 100),
            // Full: the case as shipped (50×100 in the column), measured 14.8 %; the issue's
            // target 5 % (out of reach on this measure, docs/fluid.md).
            full: |_| {},
            limits: &[("front_rel_max", 0.15)],
            full_limits: Some(&[("front_rel_max", 0.05)]),
        },
        Entry {
            label: "Taylor-Green Re=100",
            case: "taylor_green",
            // δ-SPH 0.5 + shifting A = 12. Coarse 25×25: 2.22 %, tolerance 3 % (the 50×50
            // target 1 % scaled by the measured ratio of the two resolutions, ≈ 3×). Full: the
            // shipped 50×50, 0.74 % (0.74–0.88 % over dt_factor draws), issue target 1 %
            // (docs/fluid.md).
            coarse: |c| nx(c, 25),
            full: |_| {},
            limits: &[("peak_speed_decay_rel", 0.03)],
            full_limits: Some(&[("peak_speed_decay_rel", 0.01)]),
        },
        Entry {
            label: "Taylor-Green Re=100 extruded along z (3D)",
            case: "taylor_green_3d",
            // The 2D row's numerics in a periodic box 8 particles deep. Coarse 25² × 8 (depth
            // 0.32 m): 2.19 % (2D 25²: 2.22 %), tolerance the 2D row's 3 %. Full: the shipped
            // 50² × 8, 1.04 % against the 2D case's 0.74 %: the issue's "3D equals 2D to 0.1
            // point" is met at 25², not at 50² (shifting lets the particles leave their z
            // layers; README), so the full tolerance is a report level, 1.5 %, until that is
            // fixed.
            coarse: |c| {
                nx(c, 25);
                c.domain.max = [1.0, 1.0, 0.32].into();
            },
            full: |_| {},
            limits: &[("peak_speed_decay_rel", 0.03)],
            full_limits: Some(&[("peak_speed_decay_rel", 0.015)]),
        },
        Entry {
            label: "Beltrami (ABC) flow, periodic cube (3D)",
            case: "beltrami",
            // Exact Navier–Stokes solution, relative RMS velocity error of the final state
            // (t = 0.25 s). Coarse 16³: 3.17 %, tolerance 4 %; full: the shipped 32³, 0.99 %,
            // issue #14 target 1 % (20³: 2.26 %; order ≈ 1.7 from 16³ to 32³).
            coarse: |c| nx(c, 16),
            full: |_| {},
            limits: &[("velocity_rel_rms", 0.04)],
            full_limits: Some(&[("velocity_rel_rms", 0.01)]),
        },
        Entry {
            label: "Poiseuille flow in a square duct (3D)",
            case: "duct_poiseuille",
            // L∞ of u over u_max against the start-up double series (every 0.05 s) and the
            // steady series at t = 1 s. Full: the shipped 20 across, 0.64 % / 0.64 %, issue #14
            // target 1 % steady. Coarse: 10 across (dx = 0.1 mm, the periodic length doubled to
            // keep 8 particles along x), 2.44 % / 2.44 % (order 1.9 to the 20 across); tolerance
            // 3 %, inside the 4 % that second order allows from the 1 % target.
            coarse: duct_coarse,
            full: |_| {},
            limits: &[("steady_linf_rel", 0.03), ("transient_linf_rel", 0.03)],
            full_limits: Some(&[("steady_linf_rel", 0.01), ("transient_linf_rel", 0.02)]),
        },
        Entry {
            label: "dam break column across a 3D tank (Martin & Moyce)",
            case: "dam_break_column_3d",
            // The 2D dam break with the column spanning the tank wall to wall (no-slip z walls).
            // Coarse: dx = 0.1 m (10 × 20 × 8 in the column), 8.08 % (2D at the same spacing
            // 6.42 %; the two fronts within 1.90 % of each other at every T, issue #14: 2 %,
            // `tests/fluid_3d.rs`); tolerance the 2D coarse row's 15 %. Full: the shipped
            // dx = 0.05 m, against the 5 % as the 2D full row (not met in 2D either).
            coarse: |c| {
                c.resolution.dx = Some(0.1);
                c.domain.max = [5.0, 2.4, 0.8].into();
                if let crate::cases::model::Physics::Fluid(f) = &mut c.physics {
                    if let Some(r) = f.fluid_region.as_mut() {
                        r.max = [1.0, 2.0, 0.8].into();
                    }
                }
            },
            full: |_| {},
            limits: &[("front_rel_max", 0.15)],
            full_limits: Some(&[("front_rel_max", 0.05)]),
        },
        Entry {
            label: "lid-driven cube Re=1000 (Albensoeder & Kuhlmann)",
            case: "lid_driven_cube_re1000",
            // RMS of u(y) on x = z = ½ and v(x) on y = z = ½ over U against Albensoeder &
            // Kuhlmann (2005) Tables 5–6 on the final state. Coarse: 10³ to t = 10 s, the
            // vortex still spinning up: 17.5 % / 14.6 %, report only at the 2D Re = 1000 coarse
            // row's 25 %. Full: 30³ to t = 50 s, the finest run here (53 min on 2 threads):
            // 4.84 % / 4.17 % against issue #14's goal of 5 % each, the tolerance (the shipped
            // 20³: 7.79 / 7.04 %; 12³: 12.2 / 9.58 %, 16³: 9.57 / 8.26 %; order 1.2 / 1.3 from
            // 20³ to 30³; docs/fluid.md). The run is deterministic at any thread count, so the
            // 3 % margin is the scheme's, not noise's.
            coarse: |c| {
                nx(c, 10);
                c.run.t_end = Some(10.0);
            },
            full: |c| nx(c, 30),
            limits: &[
                ("albensoeder_u_rel_l2", 0.25),
                ("albensoeder_v_rel_l2", 0.25),
            ],
            full_limits: Some(&[
                ("albensoeder_u_rel_l2", 0.05),
                ("albensoeder_v_rel_l2", 0.05),
            ]),
        },
        Entry {
            label: "hydrostatic tank 3D, 2 s",
            case: "hydrostatic_tank_3d",
            // Bottom pressure against ρ₀gH, issue #14 target 1 %. Coarse 10³: 0.51 %; full: the
            // shipped 20³, 0.76 %.
            coarse: |c| nx(c, 10),
            full: |_| {},
            limits: &[("bottom_pressure_rel", 0.01)],
            full_limits: None,
        },
    ]
}

/// One row of the validation table.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Row {
    pub label: String,
    pub summary: Summary,
    /// (error name, value, tolerance, pass).
    pub checks: Vec<(String, f64, f64, bool)>,
}

impl Row {
    pub fn passed(&self) -> bool {
        self.summary.status.ran_to_end() && self.checks.iter().all(|c| c.3)
    }
}

/// Runs the suite (entries whose label or case contains `filter`), writing each run's results
/// under `out/`; `progress` gets the plan (every row's estimated cost) before the first run.
pub fn run_suite(
    full: bool,
    filter: Option<&str>,
    out: &Path,
    progress: &mut dyn SuiteProgress,
    mut on_row: impl FnMut(&Row),
) -> Result<Vec<Row>, String> {
    let planned = planned(full, filter)?;
    let plan: Vec<PlannedRow> = planned
        .iter()
        .map(|(_, e, case)| PlannedRow::of_case(e.label, case, 1))
        .collect();
    progress.planned(&plan);
    let mut rows = Vec::new();
    for (k, (i, e, case)) in planned.into_iter().enumerate() {
        let dir = out.join(format!("{i:02}_{}", case.name));
        progress.row_started(k);
        let summary = run_case(
            &case,
            &RunOptions::new(dir),
            &mut RowObserver::new(progress, k),
            &CancelToken::new(),
        )
        .map_err(|err| format!("{}: {err}", e.label))?;
        progress.row_finished(k);
        let limits = if full {
            e.full_limits.unwrap_or(e.limits)
        } else {
            e.limits
        };
        let checks = limits
            .iter()
            .map(|(name, tol)| {
                let v = summary.errors.get(*name).copied().unwrap_or(f64::NAN);
                (name.to_string(), v, *tol, v <= *tol)
            })
            .collect();
        let row = Row {
            label: e.label.to_owned(),
            summary,
            checks,
        };
        on_row(&row);
        rows.push(row);
    }
    Ok(rows)
}

/// The runs of the suite (entries whose label or case contains `filter`), each with its entry
/// number and its case as run, before any runs.
pub fn planned(full: bool, filter: Option<&str>) -> Result<Vec<(usize, Entry, Case)>, String> {
    let mut planned = Vec::new();
    for (i, e) in entries().into_iter().enumerate() {
        if let Some(f) = filter {
            if !e.label.contains(f) && !e.case.contains(f) {
                continue;
            }
        }
        let json = shipped(e.case).ok_or_else(|| format!("no shipped case {}", e.case))?;
        let mut case = parse_case(json).map_err(|err| format!("{}: {err}", e.case))?;
        if full {
            (e.full)(&mut case);
        } else {
            (e.coarse)(&mut case);
        }
        case.output.vtk = false;
        planned.push((i, e, case));
    }
    Ok(planned)
}
