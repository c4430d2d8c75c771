//! Result files written by `tait::io`, read back by independent readers (vtkio for VTK,
//! serde_json for JSON) or by the module's own readers.

use std::fs;
use std::path::Path;

use proptest::prelude::*;
use tait::io::atomic::{remove_stale_temps, write_atomic, write_atomic_with};
use tait::io::csv::{read_csv, write_csv, write_csv_labeled, CsvAppender};
use tait::io::json::{read_final_json, unit_of, write_final_json, write_json};
use tait::io::vtk::{write_vtu, PvdAppender, PvdCollection};
use tait::io::IoError;
use tait::sph::snapshot::{Field, ParticleKind, Snapshot};
use vtkio::model::{Attribute, CellType, DataSet, Piece, VertexNumbers};

/// Awkward values that a lossy encoding would change.
const AWKWARD: [f64; 8] = [
    0.0,
    -0.0,
    1e-300,
    5e-324,
    -1.7976931348623157e308,
    0.1,
    1.0 / 3.0,
    -273.15,
];

fn snapshot(n: usize) -> Snapshot {
    let f = |k: f64| -> Vec<f64> {
        (0..n)
            .map(|i| {
                if i < AWKWARD.len() {
                    AWKWARD[i] * k.signum()
                } else {
                    ((i as f64) * 0.618_033_988_749_895 * k).sin() * 10f64.powi((i % 7) as i32 - 3)
                }
            })
            .collect()
    };
    Snapshot {
        step: 42,
        time: 0.125 + 1e-12,
        x: f(1.0),
        y: f(-2.5),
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
            Field::new("T", "degC", f(3.0)),
            Field::new("vx", "m/s", f(0.7)),
            Field::new("vy", "m/s", f(-1.3)),
            Field::new("rho", "kg/m^3", f(1000.0)),
        ],
    }
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

fn leftovers(dir: &Path) -> Vec<String> {
    fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".tmp-"))
        .collect()
}

/// The single inline piece of a `.vtu` read by vtkio.
fn import_piece(path: &Path) -> vtkio::model::UnstructuredGridPiece {
    let vtk = vtkio::Vtk::import(path).expect("vtkio reads the .vtu");
    match vtk.data {
        DataSet::UnstructuredGrid { mut pieces, .. } => {
            assert_eq!(pieces.len(), 1);
            match pieces.remove(0) {
                Piece::Inline(p) => *p,
                _ => panic!("piece is not inline"),
            }
        }
        other => panic!("not an UnstructuredGrid: {other:?}"),
    }
}

/// Point-data arrays by name: (name, components, f64 values).
fn point_arrays(piece: &vtkio::model::UnstructuredGridPiece) -> Vec<(String, u32, Vec<f64>)> {
    piece
        .data
        .point
        .iter()
        .map(|a| match a {
            Attribute::DataArray(d) => {
                let vals: Vec<f64> = match &d.data {
                    vtkio::model::IOBuffer::F64(v) => v.clone(),
                    vtkio::model::IOBuffer::I32(v) => v.iter().map(|&k| f64::from(k)).collect(),
                    other => panic!("unexpected buffer type for {}: {other:?}", d.name),
                };
                (d.name.clone(), d.elem.num_comp(), vals)
            }
            Attribute::Field { name, .. } => panic!("unexpected legacy field {name}"),
        })
        .collect()
}

#[test]
fn vtu_reads_back_bit_exact_with_vtkio() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("frames/step_000042.vtu");
    // More than one base64 chunk per array, and NaN / inf in a field.
    let mut snap = snapshot(20_003);
    snap.fields[0].values[10] = f64::NAN;
    snap.fields[0].values[11] = f64::NEG_INFINITY;
    write_vtu(&path, &snap).unwrap();

    let piece = import_piece(&path);
    let n = snap.len();
    assert_eq!(piece.num_points(), n);
    let pts = piece
        .points
        .clone()
        .into_vec::<f64>()
        .expect("Float64 points");
    let xs: Vec<f64> = pts.chunks(3).map(|p| p[0]).collect();
    let ys: Vec<f64> = pts.chunks(3).map(|p| p[1]).collect();
    assert_eq!(bits(&xs), bits(&snap.x));
    assert_eq!(bits(&ys), bits(&snap.y));
    assert!(pts.chunks(3).all(|p| p[2].to_bits() == 0));

    assert_eq!(piece.cells.types.len(), n);
    assert!(piece.cells.types.iter().all(|t| *t == CellType::Vertex));
    match &piece.cells.cell_verts {
        VertexNumbers::XML {
            connectivity,
            offsets,
        } => {
            assert!(connectivity.iter().enumerate().all(|(i, &c)| c == i as u64));
            assert!(offsets.iter().enumerate().all(|(i, &o)| o == i as u64 + 1));
        }
        other => panic!("unexpected cell layout {other:?}"),
    }

    let arrays = point_arrays(&piece);
    let names: Vec<&str> = arrays.iter().map(|a| a.0.as_str()).collect();
    assert_eq!(names, ["T", "vx", "vy", "rho", "kind", "velocity"]);
    for f in &snap.fields {
        let (_, comps, vals) = arrays.iter().find(|a| a.0 == f.name).unwrap();
        assert_eq!(*comps, 1);
        assert_eq!(bits(vals), bits(&f.values), "field {}", f.name);
    }
    let (_, _, kind) = arrays.iter().find(|a| a.0 == "kind").unwrap();
    let expect: Vec<f64> = snap
        .kind
        .iter()
        .map(|k| match k {
            ParticleKind::Fluid => 0.0,
            ParticleKind::Boundary => 1.0,
        })
        .collect();
    assert_eq!(kind, &expect);
    let (_, comps, vel) = arrays.iter().find(|a| a.0 == "velocity").unwrap();
    assert_eq!(*comps, 3);
    let vx: Vec<f64> = vel.chunks(3).map(|v| v[0]).collect();
    let vy: Vec<f64> = vel.chunks(3).map(|v| v[1]).collect();
    assert_eq!(bits(&vx), bits(&snap.field("vx").unwrap().values));
    assert_eq!(bits(&vy), bits(&snap.field("vy").unwrap().values));

    // Time, header type and units are where the module doc says.
    let text = fs::read_to_string(&path).unwrap();
    assert!(text.contains("header_type=\"UInt64\""));
    assert!(
        text.contains("Name=\"TimeValue\" NumberOfTuples=\"1\" format=\"ascii\">0.125000000001<")
    );
    assert!(text.contains("units: T=degC vx=m/s vy=m/s rho=kg/m^3 velocity=m/s;"));
    assert!(leftovers(path.parent().unwrap()).is_empty());
}

#[test]
fn vtu_without_velocity_and_with_no_particles_reads_back() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("empty.vtu");
    let snap = Snapshot {
        fields: vec![Field::new("T", "degC", vec![])],
        ..Snapshot::default()
    };
    write_vtu(&path, &snap).unwrap();
    let piece = import_piece(&path);
    assert_eq!(piece.num_points(), 0);
    let names: Vec<String> = point_arrays(&piece).into_iter().map(|a| a.0).collect();
    assert_eq!(names, ["T", "kind"]);
}

#[test]
fn vtu_rejects_inconsistent_snapshots_without_touching_the_target() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.vtu");
    fs::write(&path, "old").unwrap();
    let mut snap = snapshot(10);
    snap.fields[1].values.pop();
    assert!(matches!(
        write_vtu(&path, &snap),
        Err(IoError::Invalid { .. })
    ));
    let mut snap = snapshot(10);
    snap.fields.push(Field::new("kind", "1", vec![0.0; 10]));
    assert!(matches!(
        write_vtu(&path, &snap),
        Err(IoError::Invalid { .. })
    ));
    let mut snap = snapshot(10);
    snap.fields.push(snap.fields[0].clone());
    assert!(matches!(
        write_vtu(&path, &snap),
        Err(IoError::Invalid { .. })
    ));
    let mut snap = snapshot(10);
    snap.time = f64::NAN;
    assert!(matches!(
        write_vtu(&path, &snap),
        Err(IoError::Invalid { .. })
    ));
    assert_eq!(fs::read_to_string(&path).unwrap(), "old");
    assert!(leftovers(dir.path()).is_empty());
}

#[test]
fn pvd_lists_all_entries_in_order() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out/run.pvd");
    let mut pvd = PvdCollection::new();
    let times = [0.0, 1e-7, 0.25, 1.5, 1e20];
    for (i, t) in times.iter().enumerate() {
        pvd.push(*t, format!("frames/step_{i:06}.vtu"));
    }
    pvd.push(2.0, "frames/a&b\"c.vtu");
    assert_eq!(pvd.len(), times.len() + 1);
    pvd.write(&path).unwrap();

    let text = fs::read_to_string(&path).unwrap();
    assert!(text.starts_with("<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\""));
    assert_eq!(text.matches("<Collection>").count(), 1);
    assert!(text.trim_end().ends_with("</Collection>\n</VTKFile>"));
    let entries: Vec<(f64, String)> = text
        .lines()
        .filter(|l| l.trim_start().starts_with("<DataSet "))
        .map(|l| {
            assert!(l.trim_end().ends_with("/>"), "{l}");
            assert!(l.contains(" group=\"\" part=\"0\" "), "{l}");
            let attr = |name: &str| {
                let start = l.find(&format!(" {name}=\"")).unwrap() + name.len() + 3;
                let len = l[start..].find('"').unwrap();
                l[start..start + len].to_string()
            };
            (attr("timestep").parse().unwrap(), attr("file"))
        })
        .collect();
    let mut expect: Vec<(f64, String)> = times
        .iter()
        .enumerate()
        .map(|(i, t)| (*t, format!("frames/step_{i:06}.vtu")))
        .collect();
    expect.push((2.0, "frames/a&amp;b&quot;c.vtu".into()));
    assert_eq!(entries, expect);

    // Rewriting with more entries replaces the file.
    pvd.push(3.0, "frames/last.vtu");
    pvd.write(&path).unwrap();
    let text = fs::read_to_string(&path).unwrap();
    assert_eq!(text.matches("<DataSet ").count(), times.len() + 2);
    assert!(leftovers(path.parent().unwrap()).is_empty());
}

#[test]
fn final_json_round_trips_with_fields_in_order() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("final.json");
    let snap = snapshot(500);
    write_final_json(&path, &snap).unwrap();

    let v: serde_json::Value = serde_json::from_slice(&fs::read(&path).unwrap()).unwrap();
    assert_eq!(v["time"].as_f64(), Some(snap.time));
    assert_eq!(v["particles"]["kind"][0], "boundary");
    assert_eq!(v["particles"]["kind"][1], "fluid");
    assert_eq!(v["particles"]["T"].as_array().unwrap().len(), 500);

    let back = read_final_json(&path).unwrap();
    assert_eq!(back.time.to_bits(), snap.time.to_bits());
    assert_eq!(bits(&back.x), bits(&snap.x));
    assert_eq!(bits(&back.y), bits(&snap.y));
    assert_eq!(back.kind, snap.kind);
    let names: Vec<&str> = back.fields.iter().map(|f| f.name.as_str()).collect();
    assert_eq!(names, ["T", "vx", "vy", "rho"]);
    for (a, b) in back.fields.iter().zip(&snap.fields) {
        assert_eq!(bits(&a.values), bits(&b.values), "field {}", a.name);
        assert_eq!(a.unit, b.unit);
    }
}

#[test]
fn final_json_writes_null_for_non_finite_and_reads_nan() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("final.json");
    let snap = Snapshot {
        step: 3,
        time: 1.0,
        x: vec![0.0, 1.0, 2.0],
        y: vec![0.0, f64::INFINITY, 0.0],
        z: Vec::new(),
        kind: vec![ParticleKind::Fluid; 3],
        fields: vec![Field::new(
            "p",
            "Pa",
            vec![f64::NAN, 1.5, f64::NEG_INFINITY],
        )],
    };
    write_final_json(&path, &snap).unwrap();
    let text = fs::read_to_string(&path).unwrap();
    assert!(!text.contains("NaN") && !text.contains("inf"), "{text}");
    let v: serde_json::Value = serde_json::from_str(&text).expect("valid JSON");
    assert_eq!(v["particles"]["p"], serde_json::json!([null, 1.5, null]));
    assert_eq!(v["particles"]["y"], serde_json::json!([0.0, null, 0.0]));

    let back = read_final_json(&path).unwrap();
    let p = back.field("p").unwrap();
    assert!(p.values[0].is_nan() && p.values[2].is_nan());
    assert_eq!(p.values[1], 1.5);
    assert_eq!(p.unit, "Pa");
    assert!(back.y[1].is_nan());
}

#[test]
fn final_json_rejects_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("final.json");
    fs::write(
        &path,
        "{\"time\": 1, \"particles\": {\"x\": [1], \"y\": [1, 2], \"kind\": [\"fluid\"]}}",
    )
    .unwrap();
    assert!(matches!(
        read_final_json(&path),
        Err(IoError::Invalid { .. })
    ));
    fs::write(
        &path,
        "{\"time\": 1, \"particles\": {\"x\": [1], \"y\": [1], \"kind\": [\"gas\"]}}",
    )
    .unwrap();
    assert!(matches!(read_final_json(&path), Err(IoError::Parse { .. })));
    fs::write(&path, "{\"time\": 1, \"particles\"").unwrap();
    assert!(matches!(read_final_json(&path), Err(IoError::Parse { .. })));
    assert!(matches!(
        read_final_json(&dir.path().join("missing.json")),
        Err(IoError::Read { .. })
    ));
    let mut snap = snapshot(4);
    snap.fields.push(Field::new("x", "m", vec![0.0; 4]));
    assert!(matches!(
        write_final_json(&path, &snap),
        Err(IoError::Invalid { .. })
    ));
}

#[test]
fn unit_table_matches_the_contract() {
    for (name, unit) in [
        ("T", "degC"),
        ("vx", "m/s"),
        ("vy", "m/s"),
        ("rho", "kg/m^3"),
        ("p", "Pa"),
        ("m", "kg"),
        ("V", "m^2"),
        ("anything", "1"),
    ] {
        assert_eq!(unit_of(name), unit, "{name}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]
    #[test]
    fn final_json_is_bit_exact_for_any_finite_value(raw in proptest::collection::vec(any::<u64>(), 1..40)) {
        let vals: Vec<f64> = raw
            .iter()
            .map(|&b| f64::from_bits(b))
            .map(|v| if v.is_finite() { v } else { 0.5 })
            .collect();
        let n = vals.len();
        let snap = Snapshot {
            step: 0,
            time: vals[0],
            x: vals.clone(),
            y: vals.iter().rev().copied().collect(),
            z: Vec::new(),
            kind: vec![ParticleKind::Boundary; n],
            fields: vec![Field::new("V", "m^2", vals.clone())],
        };
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("final.json");
        write_final_json(&path, &snap).unwrap();
        let back = read_final_json(&path).unwrap();
        prop_assert_eq!(back, snap);
    }
}

#[test]
fn write_json_is_pretty_and_atomic() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("meta/summary.json");
    write_json(&path, &serde_json::json!({"steps": 10, "dt": 1e-4})).unwrap();
    let text = fs::read_to_string(&path).unwrap();
    assert!(text.contains("\n  \"steps\": 10"), "{text}");
    assert!(text.ends_with("}\n"));
    assert!(leftovers(path.parent().unwrap()).is_empty());
}

#[test]
fn atomic_write_replaces_content_and_leaves_no_temp_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("a/b/file.txt");
    write_atomic(&path, b"first, a longer content").unwrap();
    assert_eq!(fs::read(&path).unwrap(), b"first, a longer content");
    write_atomic(&path, b"second").unwrap();
    assert_eq!(fs::read(&path).unwrap(), b"second");
    let names: Vec<String> = fs::read_dir(path.parent().unwrap())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, ["file.txt"]);
}

#[test]
fn atomic_write_that_fails_midway_keeps_the_old_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("keep.txt");
    write_atomic(&path, b"old").unwrap();
    let err = write_atomic_with(&path, |w| {
        use std::io::Write;
        w.write_all(b"half of the new")?;
        Err(std::io::Error::other("simulated crash"))
    })
    .unwrap_err();
    assert!(matches!(err, IoError::Write { .. }));
    assert!(err.to_string().contains("keep.txt"), "{err}");
    assert_eq!(fs::read(&path).unwrap(), b"old");
    assert!(leftovers(dir.path()).is_empty());
    // A directory in the way of the target is reported, not clobbered.
    let blocked = dir.path().join("blocked");
    fs::create_dir(&blocked).unwrap();
    fs::write(blocked.join("inner"), "x").unwrap();
    assert!(matches!(
        write_atomic(&blocked, b"data"),
        Err(IoError::Rename { .. })
    ));
    assert!(leftovers(dir.path()).is_empty());
}

#[test]
fn csv_round_trips_full_precision() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("table.csv");
    let rows: Vec<Vec<f64>> = AWKWARD
        .chunks(2)
        .map(|c| vec![c[0], c[1], 1e-7, 12345678901234567890.0])
        .chain([vec![f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 2.0]])
        .collect();
    write_csv(&path, &["a", "b", "c,d", "e"], rows.clone()).unwrap();
    let (header, cells) = read_csv(&path).unwrap();
    assert_eq!(header, ["a", "b", "c,d", "e"]);
    assert_eq!(cells.len(), rows.len());
    for (got, want) in cells.iter().zip(&rows) {
        let got: Vec<f64> = got.iter().map(|c| c.parse().unwrap()).collect();
        let same = got
            .iter()
            .zip(want)
            .all(|(g, w)| g.to_bits() == w.to_bits() || (g.is_nan() && w.is_nan()));
        assert!(same, "{got:?} != {want:?}");
    }
    let text = fs::read_to_string(&path).unwrap();
    assert!(
        text.starts_with("a,b,\"c,d\",e\n0,-0,1e-7,1.2345678901234567e19\n1e-300,5e-324,"),
        "{text}"
    );

    // A short row is refused and the old table survives.
    let err = write_csv(&path, &["a", "b"], vec![vec![1.0, 2.0], vec![3.0]]).unwrap_err();
    assert!(matches!(err, IoError::Invalid { .. }), "{err}");
    assert_eq!(fs::read_to_string(&path).unwrap(), text);
    assert!(leftovers(dir.path()).is_empty());
}

#[test]
fn csv_labeled_rows_for_profiles() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("profiles.csv");
    write_csv_labeled(
        &path,
        &["profile", "y", "u"],
        vec![("u_vs_y", vec![0.5, -0.2]), ("T_vs_x", vec![0.25, 20.0])],
    )
    .unwrap();
    assert_eq!(
        fs::read_to_string(&path).unwrap(),
        "profile,y,u\nu_vs_y,0.5,-0.2\nT_vs_x,0.25,20\n"
    );
    let (header, rows) = read_csv(&path).unwrap();
    assert_eq!(header, ["profile", "y", "u"]);
    assert_eq!(rows[0], ["u_vs_y", "0.5", "-0.2"]);
}

#[test]
fn csv_appender_grows_a_log() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run/residuals.csv");
    let mut log = CsvAppender::create(&path, &["step", "time", "residual"]).unwrap();
    assert_eq!(fs::read_to_string(&path).unwrap(), "step,time,residual\n");
    log.append(&[1.0, 1e-4, 0.5]).unwrap();
    log.append(&[2.0, 2e-4, 0.25]).unwrap();
    assert!(matches!(log.append(&[3.0]), Err(IoError::Invalid { .. })));
    log.flush().unwrap();
    let (header, rows) = read_csv(&path).unwrap();
    assert_eq!(header, ["step", "time", "residual"]);
    assert_eq!(rows, [["1", "0.0001", "0.5"], ["2", "0.0002", "0.25"]]);
    log.append(&[3.0, 3e-4, 0.125]).unwrap();
    drop(log);
    assert_eq!(read_csv(&path).unwrap().1.len(), 3);
}

#[test]
fn pvd_appender_is_a_complete_collection_after_every_append() {
    // Reference: the whole-file writer. After each append the file must equal, byte for byte,
    // what PvdCollection::write produces for the entries so far, and the append must have
    // written only the new line plus the closing tags.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out/run.pvd");
    let reference = dir.path().join("reference.pvd");
    let mut live = PvdAppender::create(&path).unwrap();
    let mut whole = PvdCollection::new();
    whole.write(&reference).unwrap();
    assert_eq!(fs::read(&path).unwrap(), fs::read(&reference).unwrap());
    let tail = "  </Collection>\n</VTKFile>\n".len() as u64;
    for i in 0..200 {
        let (t, f) = (i as f64 * 0.125 + 1e-9, format!("snapshots/run_{i:05}.vtu"));
        let before = fs::metadata(&path).unwrap().len();
        let n = live.append(t, &f).unwrap();
        whole.push(t, f.clone());
        whole.write(&reference).unwrap();
        let text = fs::read_to_string(&path).unwrap();
        assert_eq!(text, fs::read_to_string(&reference).unwrap(), "after {i}");
        assert_eq!(text.matches("<DataSet ").count(), i + 1);
        // O(1): the new line (≈ 80 bytes + the name) and the closing tags, nothing more.
        let grew = fs::metadata(&path).unwrap().len() - before;
        assert_eq!(n, grew + tail);
        assert!(n < 120 + f.len() as u64, "{n} bytes for one entry");
    }
    assert_eq!(live.len(), 200);
    assert!(matches!(
        live.append(f64::NAN, "x.vtu"),
        Err(IoError::Invalid { .. })
    ));
    assert_eq!(
        fs::read_to_string(&path).unwrap(),
        fs::read_to_string(&reference).unwrap()
    );
}

#[test]
fn stale_temp_files_of_dead_writers_are_removed() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path();
    fs::create_dir_all(root.join("jobs/a/snapshots")).unwrap();
    // Make sure this process has handed out temp number 0 (tests share the counter).
    write_atomic(&root.join("warm.txt"), b"x").unwrap();
    let me = std::process::id();
    let other = if me == 1 { 2 } else { me - 1 };
    let stale = [
        format!("jobs/a/.final.json.tmp-{other}-0"),
        format!("jobs/a/snapshots/.c_00001.vtu.tmp-{other}-17"),
        // Our pid, a number not handed out yet: a previous process with the same id.
        format!("jobs/.summary.json.tmp-{me}-{}", u64::MAX),
    ];
    let kept = [
        // Our pid and an issued number: possibly a write in flight.
        format!("jobs/.summary.json.tmp-{me}-0"),
        "jobs/a/final.json".to_owned(),
        "jobs/a/notes.tmp-12-3".to_owned(),
        "jobs/a/.x.tmp-12a-3".to_owned(),
        "jobs/a/.x.tmp-12-".to_owned(),
        "jobs/a/.tmp-12-3".to_owned(),
    ];
    for f in stale.iter().chain(&kept) {
        fs::write(root.join(f), b"partial").unwrap();
    }
    assert_eq!(remove_stale_temps(&root.join("jobs")).unwrap(), stale.len());
    for f in &stale {
        assert!(!root.join(f).exists(), "{f} survived");
    }
    for f in &kept {
        assert!(root.join(f).exists(), "{f} was removed");
    }
    assert_eq!(remove_stale_temps(&root.join("jobs")).unwrap(), 0);
    assert!(remove_stale_temps(&root.join("missing")).is_err());
}

#[test]
fn residual_log_survives_kill_9_with_whole_rows_up_to_the_last_second() {
    use std::time::{Duration, Instant};
    // A long march (tests/common long_case style) writing a residual row every 2000 steps:
    // a few rows a second, so an 8 KiB buffer alone would hold them for tens of seconds.
    let dir = tempfile::tempdir().unwrap();
    let case = dir.path().join("long.json");
    let mut c: serde_json::Value =
        serde_json::from_str(tait::cases::shipped::shipped("heat_plate").unwrap()).unwrap();
    c["name"] = "long_plate".into();
    c["resolution"] = serde_json::json!({ "nx": 80 });
    c["run"] = serde_json::json!({ "stop": "time", "t_end": 1e15, "max_steps": 100_000_000u64 });
    c["output"] = serde_json::json!({ "residual_every": 2000, "snapshot_every": 0, "vtk": false });
    fs::write(&case, c.to_string()).unwrap();
    let out = dir.path().join("out");
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_tait"))
        .args([
            "run",
            case.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .args(["--threads", "1"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let csv = out.join("residuals.csv");
    let rows = || {
        fs::read_to_string(&csv)
            .map(|t| t.lines().count().saturating_sub(1))
            .unwrap_or(0)
    };
    // Wait until the run has written rows for at least 5 s of wall time (60 s at most).
    let deadline = Instant::now() + Duration::from_secs(60);
    let mut first_row: Option<Instant> = None;
    let mut history: Vec<(Instant, usize)> = Vec::new();
    loop {
        let n = rows();
        let now = Instant::now();
        history.push((now, n));
        if n > 0 && first_row.is_none() {
            first_row = Some(now);
        }
        if first_row.is_some_and(|f| now - f >= Duration::from_secs(5)) {
            break;
        }
        assert!(now < deadline, "no rows after 60 s ({n})");
        assert!(child.try_wait().unwrap().is_none(), "the run ended early");
        std::thread::sleep(Duration::from_millis(50));
    }
    child.kill().unwrap(); // SIGKILL on Unix
    let killed = Instant::now();
    child.wait().unwrap();
    let text = fs::read_to_string(&csv).unwrap();
    // Whole lines only: every line ends with '\n' and has the header's column count, numbers.
    assert!(
        text.ends_with('\n'),
        "partial last line: {:?}",
        text.lines().last()
    );
    let mut lines = text.lines();
    let cols = lines.next().unwrap().split(',').count();
    let mut n = 0;
    for l in lines {
        let cells: Vec<&str> = l.split(',').collect();
        assert_eq!(cells.len(), cols, "{l}");
        assert!(cells.iter().all(|c| c.parse::<f64>().is_ok()), "{l}");
        n += 1;
    }
    // Rows up to within a few seconds of the kill: the file grew during the last 3 s before
    // it (rows are pushed at least every second of wall time; 3 s leaves room for a loaded
    // machine), and holds at least what a reader saw just before it.
    let seen_before = history
        .iter()
        .rev()
        .find(|(t, _)| killed - *t >= Duration::from_secs(3))
        .map_or(0, |(_, n)| *n);
    assert!(n >= history.last().unwrap().1);
    assert!(
        n > seen_before,
        "{n} rows at the kill, {seen_before} three seconds before"
    );
}

/// A 3D snapshot carries its z through `final.json` ("z" after "y", bit for bit) and the
/// `.vtu` points (the third component); a 2D one writes no "z" key and z = 0 points, and reads
/// back as 2D.
#[test]
fn the_third_coordinate_round_trips_and_2d_files_are_unchanged() {
    let dir = tempfile::tempdir().unwrap();
    let flat = snapshot(50);
    let mut solid = flat.clone();
    solid.z = solid.x.iter().map(|x| 0.5 - 0.25 * x).collect();
    for (name, snap) in [("flat", &flat), ("solid", &solid)] {
        let json = dir.path().join(format!("{name}.json"));
        write_final_json(&json, snap).unwrap();
        let v: serde_json::Value = serde_json::from_slice(&fs::read(&json).unwrap()).unwrap();
        assert_eq!(v["particles"].get("z").is_some(), snap.is_3d(), "{name}");
        let back = read_final_json(&json).unwrap();
        assert_eq!(bits(&back.z), bits(&snap.z), "{name}");
        let vtu = dir.path().join(format!("{name}.vtu"));
        write_vtu(&vtu, snap).unwrap();
        let back = tait::io::vtk::read_vtu(&vtu, ParticleKind::Fluid).unwrap();
        assert_eq!(bits(&back.z), bits(&snap.z), "{name}");
        assert_eq!(back.is_3d(), snap.is_3d());
    }
}
