//! ParaView-clean output (issue #17): every `.pvd` entry at its own timestep, strictly
//! increasing, each naming a `.vtu` that exists — for a direct steady solve (the heat plate:
//! initial state at 0, converged state at its iteration count) and for a marched run; the fluid
//! and the boundary particles in two series, so the default view is the fluid.

use std::fs;
use std::path::Path;
use tait::cases::{parse_case, shipped::shipped};
use tait::run::{run_case, RunOptions, Summary};
use tait::sph::observer::{CancelToken, NoObserver};

fn run(v: serde_json::Value, dir: &Path) -> Summary {
    let case = parse_case(&v.to_string()).expect("valid case");
    run_case(
        &case,
        &RunOptions::new(dir),
        &mut NoObserver,
        &CancelToken::new(),
    )
    .expect("run")
}

fn shipped_json(name: &str) -> serde_json::Value {
    serde_json::from_str(shipped(name).expect("shipped")).expect("json")
}

/// (timestep, file) of every `<DataSet>` of a `.pvd`.
fn entries(pvd: &Path) -> Vec<(f64, String)> {
    fs::read_to_string(pvd)
        .expect("pvd")
        .lines()
        .filter(|l| l.trim_start().starts_with("<DataSet "))
        .map(|l| {
            let attr = |name: &str| {
                let start = l.find(&format!(" {name}=\"")).expect(name) + name.len() + 3;
                let len = l[start..].find('"').expect("closing quote");
                l[start..start + len].to_string()
            };
            (attr("timestep").parse().expect("number"), attr("file"))
        })
        .collect()
}

/// The fluid series `{name}.pvd` and the boundary series `{name}_boundary.pvd`: the same
/// strictly increasing timesteps, each entry naming a file that exists, every snapshot file
/// listed once. Returns the fluid series.
fn check_series(dir: &Path, name: &str) -> Vec<(f64, String)> {
    let e = entries(&dir.join(format!("{name}.pvd")));
    let b = entries(&dir.join(format!("{name}_boundary.pvd")));
    assert!(e.len() >= 2, "{e:?}");
    for w in e.windows(2) {
        assert!(w[1].0 > w[0].0, "timesteps not strictly increasing: {e:?}");
    }
    let times = |s: &[(f64, String)]| s.iter().map(|x| x.0).collect::<Vec<f64>>();
    assert_eq!(times(&e), times(&b), "the two series at the same times");
    for (_, f) in e.iter().chain(&b) {
        assert!(dir.join(f).is_file(), "{f} listed but missing");
    }
    let vtu = fs::read_dir(dir.join("snapshots")).unwrap().count();
    assert_eq!(vtu, e.len() + b.len(), "every snapshot file is listed once");
    e
}

/// A `.vtu` read back by vtkio: its number of points and its point arrays (name, values).
fn read_vtu(path: &Path) -> (usize, Vec<(String, Vec<f64>)>) {
    use vtkio::model::{Attribute, DataSet, IOBuffer, Piece};
    let vtk = vtkio::Vtk::import(path).expect("vtkio reads the .vtu");
    let DataSet::UnstructuredGrid { pieces, .. } = vtk.data else {
        panic!("not an UnstructuredGrid")
    };
    assert_eq!(pieces.len(), 1, "one piece per file");
    let Piece::Inline(p) = &pieces[0] else {
        panic!("not inline")
    };
    let arrays = p
        .data
        .point
        .iter()
        .filter_map(|a| match a {
            Attribute::DataArray(d) => Some((
                d.name.clone(),
                match &d.data {
                    IOBuffer::F64(v) => v.clone(),
                    IOBuffer::I32(v) => v.iter().map(|&k| f64::from(k)).collect(),
                    _ => return None,
                },
            )),
            Attribute::Field { .. } => None,
        })
        .collect();
    (p.points.len() / 3, arrays)
}

fn array<'a>(arrays: &'a [(String, Vec<f64>)], name: &str) -> &'a [f64] {
    &arrays.iter().find(|a| a.0 == name).expect(name).1
}

/// The heat plate in ParaView's default view (its `.pvd`) is the plate alone: every point is
/// fluid (`kind` 0) and the temperatures lie within the edges' 0–100 °C — the steady
/// conduction solution obeys the maximum principle, so a colour map over the default view
/// spans the physical range. The antisymmetric ghosts (mirror temperatures 2·T_wall − T,
/// outside that range by construction) are all in the boundary series, and the two files hold
/// every particle of `final.json` once.
#[test]
fn heat_plate_default_view_is_the_plate_within_its_physical_range() {
    let root = std::env::temp_dir().join(format!("tait-pvd-range-{}", std::process::id()));
    let _ = fs::remove_dir_all(&root);
    let mut plate = shipped_json("heat_plate");
    plate["output"]["vtk"] = true.into();
    let s = run(plate, &root);
    let e = check_series(&root, "heat_plate");
    let b = entries(&root.join("heat_plate_boundary.pvd"));
    let last = e.len() - 1;
    let (n, fluid) = read_vtu(&root.join(&e[last].1));
    assert_eq!(n, s.particles.fluid);
    assert!(array(&fluid, "kind").iter().all(|&k| k == 0.0));
    let t = array(&fluid, "T");
    let (lo, hi) = t
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    // The edge values bound the solution; the discrete operator keeps it inside (no slack).
    assert!(lo >= 0.0 && hi <= 100.0, "fluid T spans {lo}..{hi} °C");
    assert!(
        hi > 50.0,
        "the converged state, not the initial 0 °C: max {hi}"
    );
    let (nb, boundary) = read_vtu(&root.join(&b[last].1));
    assert_eq!(nb, s.particles.boundary);
    assert!(array(&boundary, "kind").iter().all(|&k| k == 1.0));
    let tb = array(&boundary, "T");
    assert!(
        tb.iter().any(|&v| !(0.0..=100.0).contains(&v)),
        "ghost temperatures mirror the plate's about the walls"
    );
    let fin = tait::io::json::read_final_json(&root.join("final.json")).unwrap();
    assert_eq!(n + nb, fin.len());
    let _ = fs::remove_dir_all(&root);
}

#[test]
fn steady_and_marched_series_have_strictly_increasing_timesteps() {
    let root = std::env::temp_dir().join(format!("tait-pvd-{}", std::process::id()));
    let _ = fs::remove_dir_all(&root);

    // The shipped heat plate: solved directly, both states at simulated t = 0.
    let mut plate = shipped_json("heat_plate");
    plate["output"]["vtk"] = true.into();
    let dir = root.join("plate");
    let s = run(plate, &dir);
    assert_eq!(s.status, "converged");
    let e = check_series(&dir, "heat_plate");
    assert_eq!(e.len(), 2);
    assert_eq!(e[0].0, 0.0);
    assert_eq!(
        e[1].0, s.steps as f64,
        "the converged state at its iteration count"
    );

    // A marched cavity (10², to t = 0.05 s, a snapshot every 0.01 s): simulated times.
    let mut cav = shipped_json("lid_driven_cavity");
    cav["resolution"] = serde_json::json!({ "nx": 10 });
    cav["run"]["t_end"] = 0.05.into();
    cav["output"]["vtk"] = true.into();
    cav["output"]["snapshot_interval"] = 0.01.into();
    let dir = root.join("cavity");
    let s = run(cav, &dir);
    let e = check_series(&dir, "lid_driven_cavity");
    assert_eq!(e[0].0, 0.0);
    assert!(
        (e.last().unwrap().0 - s.simulated_time).abs() <= 1e-12,
        "last entry at the end time"
    );
    let _ = fs::remove_dir_all(&root);
}
