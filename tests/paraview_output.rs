//! ParaView-clean output (issue #17): every `.pvd` entry at its own timestep, strictly
//! increasing, each naming a `.vtu` that exists — for a direct steady solve (the heat plate:
//! initial state at 0, converged state at its iteration count) and for a marched run.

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

fn check_series(dir: &Path, name: &str) -> Vec<(f64, String)> {
    let e = entries(&dir.join(format!("{name}.pvd")));
    assert!(e.len() >= 2, "{e:?}");
    for w in e.windows(2) {
        assert!(w[1].0 > w[0].0, "timesteps not strictly increasing: {e:?}");
    }
    for (_, f) in &e {
        assert!(dir.join(f).is_file(), "{f} listed but missing");
    }
    let vtu = fs::read_dir(dir.join("snapshots")).unwrap().count();
    assert_eq!(vtu, e.len(), "every snapshot file is listed once");
    e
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
