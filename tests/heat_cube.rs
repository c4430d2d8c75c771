//! The first 3D case, `cases/heat_cube.json`: steady conduction in the unit cube, the face z = 0
//! at 100 °C and the other five at 0 °C, against the double Fourier series
//! (`cases::reference::heat_cube`), run as users run it — case file, `run_case`, the results
//! folder — with the conduction operator of the 2D plate (Cleary & Monaghan 1999, antisymmetric
//! mirror ghosts) on the dimension-generic kernel and cell grid, solved directly by conjugate
//! gradient.

use tait::cases::model::{Case, Point};
use tait::cases::reference::heat_cube::CubeReference;
use tait::cases::{parse_case, shipped::shipped};
use tait::run::{run_case, RunOptions, Summary};
use tait::sph::observer::{CancelToken, NoObserver};
use tait::sph::snapshot::{ParticleKind, Snapshot};

fn cube(n: u32) -> Case {
    let mut c = parse_case(shipped("heat_cube").expect("shipped")).expect("valid");
    c.resolution.nx = Some(n);
    c
}

/// Runs `case` into a temporary folder: its summary and its `final.json` read back.
fn run(case: &Case) -> (Summary, Snapshot) {
    let dir = tempfile::tempdir().expect("temp dir");
    let s = run_case(
        case,
        &RunOptions::new(dir.path()),
        &mut NoObserver,
        &CancelToken::new(),
    )
    .expect("the cube runs");
    let fin = tait::io::json::read_final_json(&dir.path().join("final.json")).expect("final.json");
    (s, fin)
}

/// The RMS error of a unit cube's final state with the hot face z = 0, computed here from the
/// series directly (the brute-force check of the scorer's frame), with the RMS of the exact
/// field over the same particles and their count.
fn rms_against_series(fin: &Snapshot) -> (f64, f64, usize) {
    let exact = CubeReference {
        a: 1.0,
        t_hot: 100.0,
        t_cold: 0.0,
    };
    let t = &fin.field("T").expect("T").values;
    let (mut s2, mut e2, mut n) = (0.0, 0.0, 0);
    for i in 0..fin.len() {
        let (x, y, z) = (fin.x[i], fin.y[i], fin.z[i]);
        if fin.kind[i] == ParticleKind::Fluid && exact.scored(x, y, z) {
            let te = exact.steady(x, y, z);
            s2 += (t[i] - te).powi(2);
            e2 += te * te;
            n += 1;
        }
    }
    ((s2 / n as f64).sqrt(), (e2 / n as f64).sqrt(), n)
}

/// 20³ within 0.05 °C RMS away from the hot face's edges and second order from 10³ to 20³ —
/// the 2D plate's figures, issue #14's targets for the cube. Measured: 10³ 0.037 °C, 20³
/// 0.0052 °C (order 2.85), 24 and 49 CG iterations. The summary's `rms_T` is the RMS computed
/// here from `final.json` and the series (to rounding: 1e-12 °C).
#[test]
#[cfg_attr(debug_assertions, ignore)]
fn heat_cube_is_second_order_and_within_five_hundredths_at_20_cubed() {
    let mut errs = Vec::new();
    for n in [10, 20] {
        let (s, fin) = run(&cube(n));
        assert_eq!(s.status, "converged", "{n}³: {:?}", s.reason);
        assert_eq!(fin.z.len(), fin.len(), "final.json carries z");
        let (rms, scale, count) = rms_against_series(&fin);
        // Not a trivial field: the scored temperatures span tens of degrees (RMS ≈ 20 °C).
        assert!(scale > 5.0, "RMS of the exact field {scale} °C");
        assert!(
            (s.errors["rms_T"] - rms).abs() < 1e-12,
            "{n}³: summary {} vs series {rms}",
            s.errors["rms_T"]
        );
        eprintln!(
            "heat cube {n}³: RMS {rms:.5} °C over {count} scored particles, {} CG iterations",
            s.steps
        );
        errs.push((rms, count));
    }
    let order = (errs[0].0 / errs[1].0).log2();
    eprintln!("heat cube: observed order {order:.2} from 10³ to 20³");
    assert!(
        errs[1].1 > 4000,
        "most of the cube is scored: {}",
        errs[1].1
    );
    assert!(errs[1].0 < 0.05, "20³ RMS {} °C", errs[1].0);
    assert!(order >= 1.8, "observed order {order}");
}

/// The same problem turned and moved: the hot face is y = max (`top`) of the box
/// [2, 3] × [−1, 0] × [5, 6]. The lattice, the ghosts and the operator are those of the
/// z = 0 cube mapped by a rigid motion, so the scorer, placing the series in the case's frame,
/// must report the same errors; a frame mistake would be off by degrees. Tolerance 1e-4 °C: the
/// two conjugate-gradient runs meet the relative residual 1e-9 by different rounding, a
/// difference in T of at most the condition number (≈ n² = 100) × 1e-9 × 100 °C = 1e-5 °C.
#[test]
#[cfg_attr(debug_assertions, ignore)]
fn the_score_follows_the_hot_face_and_the_box_wherever_they_are() {
    use tait::cases::heat::HeatEdge;
    use tait::cases::model::Physics;
    let base = cube(10);
    let mut turned = base.clone();
    turned.domain.min = Point::xyz(2.0, -1.0, 5.0);
    turned.domain.max = Point::xyz(3.0, 0.0, 6.0);
    let Physics::Heat(h) = &mut turned.physics else {
        unreachable!("a heat case")
    };
    h.edges.z_min = Some(HeatEdge::Temperature(0.0));
    h.edges.top = HeatEdge::Temperature(100.0);
    let (a, _) = run(&base);
    let (b, fin) = run(&turned);
    for name in ["rms_T", "max_T"] {
        let (ea, eb) = (a.errors[name], b.errors[name]);
        assert!(
            (ea - eb).abs() < 1e-4,
            "{name}: z = 0 cube {ea}, turned {eb}"
        );
    }
    // And the turned run's hot particles are where its hot face is: the warmest inner
    // particle sits on the row next to y = 0.
    let t = &fin.field("T").expect("T").values;
    let hottest = (0..fin.len())
        .filter(|&i| fin.kind[i] == ParticleKind::Fluid)
        .max_by(|&i, &j| t[i].total_cmp(&t[j]))
        .expect("inner particles");
    assert!(fin.y[hottest] > -0.1, "hottest at y = {}", fin.y[hottest]);
}

/// `tait check`'s count of a 3D heat case, made without laying particles out, equals what the
/// builder lays out: inner particles and ghosts (faces, edges, corners), on a box with unequal
/// sides and on the cube at two resolutions.
#[test]
fn the_estimated_particle_counts_of_a_3d_case_are_the_built_ones() {
    let mut boxy = cube(10);
    boxy.domain.max = Point::xyz(1.0, 0.6, 0.3);
    for case in [cube(6), cube(13), boxy] {
        let est = tait::run::estimate(&case);
        let tait::cases::model::Physics::Heat(spec) = &case.physics else {
            unreachable!("a heat case")
        };
        let built = tait::cases::build::heat_setup(&case, spec);
        assert_eq!(est.particles.fluid, built.x.len(), "{:?}", case.domain);
        assert_eq!(
            est.particles.boundary,
            built.ghosts.len(),
            "{:?}",
            case.domain
        );
    }
}

/// The transient: from 0 °C with the hot face switched on at t = 0, marched explicitly to
/// τ = αt/a² = 0.05 (t = 510 s in aluminium) and scored against the triple series
/// (`CubeReference::transient`). Measured: 10³ 0.039 °C, 20³ 0.0058 °C (order 2.75). Before the
/// conduction operator's lattice correction (`physics::cleary1999_conduction::lattice_correction`)
/// the 3D operator diffused 1.5 % slowly and the error stayed near 0.075 °C at 10³, 20³ and 40³:
/// this test failed on both counts. Bounds: the steady targets', 0.05 °C at 20³ and order ≥ 1.8.
#[test]
#[cfg_attr(debug_assertions, ignore)]
fn the_cube_transient_converges_at_second_order() {
    use tait::cases::model::StopRule;
    let mut errs = Vec::new();
    for n in [10, 20] {
        let mut c = cube(n);
        c.run.stop = StopRule::Time;
        c.run.t_end = Some(510.0);
        c.output.vtk = false;
        let (s, fin) = run(&c);
        assert_eq!(s.status, "completed", "{n}³: {:?}", s.reason);
        assert!(
            (fin.time - 510.0).abs() < 1e-9,
            "ends at t_end: {}",
            fin.time
        );
        eprintln!(
            "heat cube transient {n}³: RMS {:.5} °C after {} steps",
            s.errors["rms_T"], s.steps
        );
        errs.push(s.errors["rms_T"]);
    }
    let order = (errs[0] / errs[1]).log2();
    assert!(errs[1] < 0.05, "20³ transient RMS {} °C", errs[1]);
    assert!(order >= 1.8, "observed order {order} ({errs:?})");
}
