//! The case format: shipped cases parse, bad cases are rejected with the field's path, the
//! checked-in JSON Schema is the one the types generate.

use proptest::prelude::*;
use tait::cases::{case_schema, parse_case, shipped::SHIPPED, CaseError};

fn errors(json: &str) -> Vec<String> {
    match parse_case(json) {
        Ok(_) => vec![],
        Err(e) => e.field_errors().iter().map(|f| f.to_string()).collect(),
    }
}

const GOOD: &str = include_str!("../cases/heat_plate.json");

fn edit(f: impl FnOnce(&mut serde_json::Value)) -> String {
    let mut v: serde_json::Value = serde_json::from_str(GOOD).unwrap();
    f(&mut v);
    v.to_string()
}

#[test]
fn every_file_in_cases_is_shipped_and_valid() {
    let mut files: Vec<String> = std::fs::read_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/cases"))
        .unwrap()
        .filter_map(|e| {
            let p = e.ok()?.path();
            (p.extension()? == "json").then(|| p.file_stem()?.to_str().map(str::to_owned))?
        })
        .collect();
    files.sort();
    let mut shipped: Vec<String> = SHIPPED.iter().map(|(n, _)| n.to_string()).collect();
    shipped.sort();
    assert_eq!(files, shipped, "cases/ and the shipped list differ");
    for (name, json) in SHIPPED {
        let c = parse_case(json).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(&c.name, name, "a case's name is its file name");
    }
}

#[test]
fn checked_in_schema_is_current() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/api/case.schema.json");
    let want = serde_json::to_string_pretty(&case_schema()).unwrap() + "\n";
    if std::env::var_os("TAIT_BLESS").is_some() {
        std::fs::write(path, &want).unwrap();
    }
    let have = std::fs::read_to_string(path).unwrap_or_default();
    assert!(
        have == want,
        "api/case.schema.json is stale: regenerate with `TAIT_BLESS=1 cargo test --release --test cases`"
    );
}

#[test]
fn negative_conductivity_is_named_with_its_path() {
    let e = errors(&edit(|v| {
        v["physics"]["heat"]["material"]["conductivity"] = (-1.0).into()
    }));
    assert_eq!(
        e,
        vec!["physics.heat.material.conductivity: must be > 0, got -1"]
    );
}

#[test]
fn all_invalid_fields_are_reported_at_once() {
    let e = errors(&edit(|v| {
        v["physics"]["heat"]["material"]["density"] = 0.0.into();
        v["run"]["dt_factor"] = 1.5.into();
        v["kernel"]["h_over_dx"] = 9.0.into();
    }));
    assert_eq!(e.len(), 3, "{e:?}");
    assert!(e
        .iter()
        .any(|m| m.starts_with("physics.heat.material.density:")));
    assert!(e.iter().any(|m| m.starts_with("run.dt_factor:")));
    assert!(e.iter().any(|m| m.starts_with("kernel.h_over_dx:")));
}

#[test]
fn unknown_fields_and_wrong_types_name_their_path() {
    let e = errors(&edit(|v| {
        v["physics"]["heat"]["material"]["colour"] = "red".into()
    }));
    assert_eq!(e.len(), 1);
    assert!(e[0].starts_with("physics.heat.material.colour:"), "{e:?}");
    assert!(e[0].contains("colour"), "{e:?}");

    let e = errors(&edit(|v| v["resolution"]["nx"] = "twenty".into()));
    assert!(e[0].starts_with("resolution.nx:"), "{e:?}");

    let e = errors(&edit(|v| {
        v["physics"]["heat"]["edges"]
            .as_object_mut()
            .unwrap()
            .remove("top");
    }));
    assert!(
        e[0].starts_with("physics.heat.edges:") && e[0].contains("top"),
        "{e:?}"
    );

    let e = errors(&edit(|v| v["physics"] = serde_json::json!({"plasma": {}})));
    assert!(e[0].starts_with("physics"), "{e:?}");
    assert!(e[0].contains("plasma"), "{e:?}");

    let e = errors(&edit(|v| {
        v["physics"]["heat"]["edges"]["top"]["temperature"] = "hot".into()
    }));
    assert!(
        e[0].starts_with("physics.heat.edges.top.temperature:"),
        "{e:?}"
    );
}

#[test]
fn malformed_json_is_a_syntax_error() {
    let err = parse_case("{\"name\": \"x\",").unwrap_err();
    assert!(err.is_syntax(), "{err}");
    let err = parse_case(&edit(|v| {
        v["physics"]["heat"]["material"]["density"] = (-3.0).into()
    }))
    .unwrap_err();
    assert!(!err.is_syntax());
    assert!(matches!(err, CaseError::Invalid(_)));
}

#[test]
fn resolution_must_be_exactly_one_of_nx_or_dx_and_divide_the_domain() {
    let e = errors(&edit(|v| {
        v["resolution"] = serde_json::json!({"nx": 10, "dx": 0.1})
    }));
    assert_eq!(
        e,
        vec!["resolution: give exactly one of nx or dx, got both"]
    );
    let e = errors(&edit(|v| v["resolution"] = serde_json::json!({"dx": 0.3})));
    assert!(e.iter().any(|m| m.contains("whole particles")), "{e:?}");
    let e = errors(&edit(|v| {
        v["resolution"] = serde_json::json!({"nx": 1000000})
    }));
    assert!(e.iter().any(|m| m.contains("more than the limit")), "{e:?}");
    let e = errors(&edit(|v| v["run"]["stop"] = "time".into()));
    assert_eq!(e, vec!["run.t_end: is required when run.stop = \"time\""]);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    /// Any numbers in any numeric field: the parser/validator answers, never panics, and what
    /// it accepts has the properties validation promises.
    #[test]
    fn arbitrary_numbers_never_panic(
        k in prop::num::f64::ANY, rho in prop::num::f64::ANY, nx in 0u64..5000,
        h in prop::num::f64::ANY, tol in prop::num::f64::ANY, x0 in -10.0f64..10.0,
    ) {
        let json = edit(|v| {
            v["physics"]["heat"]["material"]["conductivity"] = serde_json::json!(k);
            v["physics"]["heat"]["material"]["density"] = serde_json::json!(rho);
            v["resolution"]["nx"] = nx.into();
            v["kernel"]["h_over_dx"] = serde_json::json!(h);
            v["run"]["steady_tolerance"] = serde_json::json!(tol);
            v["domain"]["min"][0] = serde_json::json!(x0);
        });
        if let Ok(c) = parse_case(&json) {
            let tait::cases::model::Physics::Heat(s) = &c.physics else { unreachable!() };
            prop_assert!(s.material.conductivity > 0.0 && s.material.density > 0.0);
            prop_assert!(c.kernel.h_over_dx >= 0.5 && c.domain.width() > 0.0);
        }
    }

    /// Arbitrary text never panics the parser.
    #[test]
    fn arbitrary_text_never_panics(s in ".{0,200}") {
        let _ = parse_case(&s);
    }
}

#[test]
fn an_extra_key_in_a_tagged_enum_is_a_shape_error_not_a_syntax_error() {
    let err = parse_case(&edit(|v| v["physics"]["plasma"] = serde_json::json!({}))).unwrap_err();
    assert!(!err.is_syntax(), "{err}");
    assert!(err.to_string().starts_with("physics"), "{err}");
}

#[test]
fn dt_factor_scales_the_time_step_of_heat_and_fluid_cases() {
    for (name, default) in [
        ("heat_plate_seed", 0.9),
        ("poiseuille", 1.0),
        ("lid_driven_cavity", 1.0),
    ] {
        let json = SHIPPED.iter().find(|(n, _)| *n == name).unwrap().1;
        let mut c = parse_case(json).unwrap();
        c.run.dt_factor = None;
        let base = tait::run::check(&c).unwrap().dt;
        c.run.dt_factor = Some(0.5);
        let half = tait::run::check(&c).unwrap().dt;
        // The step is linear in the factor (the limits are coefficient × length/speed).
        assert!(
            (half / base - 0.5 / default).abs() < 1e-12,
            "{name}: dt {base} → {half} for factor 0.5"
        );
    }
}

#[test]
fn shifting_wall_reach_is_checked_with_its_path() {
    let with = |r: f64| {
        let mut v: serde_json::Value =
            serde_json::from_str(include_str!("../cases/lid_driven_cavity.json")).unwrap();
        v["physics"]["fluid"]["shifting_wall_reach"] = r.into();
        errors(&v.to_string())
    };
    assert_eq!(with(0.0), Vec::<String>::new());
    assert_eq!(with(2.0), Vec::<String>::new());
    for bad in [-0.5, 2.5] {
        let e = with(bad);
        assert_eq!(e.len(), 1, "{e:?}");
        assert!(
            e[0].starts_with("physics.fluid.shifting_wall_reach: must be within [0, 2]"),
            "{e:?}"
        );
    }
}

#[test]
fn neighbour_skin_is_checked_and_fluid_only() {
    let fluid = |skin: f64| {
        let mut v: serde_json::Value =
            serde_json::from_str(include_str!("../cases/bench_dam_break.json")).unwrap();
        v["run"]["neighbour_skin"] = skin.into();
        errors(&v.to_string())
    };
    assert_eq!(fluid(0.0), Vec::<String>::new());
    assert_eq!(fluid(2.0), Vec::<String>::new());
    let e = fluid(-0.1);
    assert_eq!(e.len(), 1, "{e:?}");
    assert!(e[0].starts_with("run.neighbour_skin:"), "{e:?}");
    assert!(fluid(2.5)[0].starts_with("run.neighbour_skin:"));
    let heat = errors(&edit(|v| v["run"]["neighbour_skin"] = 0.1.into()));
    assert_eq!(heat.len(), 1, "{heat:?}");
    assert!(heat[0].contains("fluid cases only"), "{heat:?}");
}

/// A 3D case (issue #14): three coordinates on both corners, six faces; the dimensions must
/// agree and each mistake is named with its path — a mismatched corner, a z face on a 2D case,
/// a 3D case missing one, the 2D-only seed walls, a region with the wrong dimension, a spacing
/// that does not divide the depth; for fluids the moving walls' and gravity's components, the
/// obstacles and regions, and the 2D-only or cube-only choices.
#[test]
fn three_dimensional_cases_are_checked_with_their_paths() {
    const CUBE: &str = include_str!("../cases/heat_cube.json");
    let cube = |f: &dyn Fn(&mut serde_json::Value)| {
        let mut v: serde_json::Value = serde_json::from_str(CUBE).unwrap();
        f(&mut v);
        v.to_string()
    };
    let c = parse_case(CUBE).expect("the cube parses");
    assert_eq!(c.domain.dim(), 3);
    assert_eq!(c.domain.depth(), 1.0);
    // Round trip: a 3D corner serialises as three numbers, a 2D one as two.
    let back = serde_json::to_value(&c).unwrap();
    assert_eq!(back["domain"]["max"], serde_json::json!([1.0, 1.0, 1.0]));
    let plate = parse_case(GOOD).unwrap();
    assert_eq!(
        serde_json::to_value(&plate).unwrap()["domain"]["max"],
        serde_json::json!([1.0, 1.0])
    );

    let e = errors(&cube(&|v| {
        v["domain"]["max"] = serde_json::json!([1.0, 1.0])
    }));
    assert!(
        e.iter()
            .any(|m| m.starts_with("domain.max: must have as many coordinates as domain.min (3)")),
        "{e:?}"
    );
    let e = errors(&cube(&|v| v["domain"]["min"] = serde_json::json!([0.0])));
    assert!(
        e.iter()
            .any(|m| m.starts_with("domain.min: expected 2 or 3 coordinates")),
        "{e:?}"
    );
    let e = errors(&cube(&|v| {
        v["physics"]["heat"]["edges"]
            .as_object_mut()
            .unwrap()
            .remove("z_max");
    }));
    assert_eq!(
        e,
        vec!["physics.heat.edges: a 3D domain needs the face z_max (z = max)"]
    );
    let e = errors(&edit(|v| {
        v["physics"]["heat"]["edges"]["z_min"] = serde_json::json!("insulated")
    }));
    assert_eq!(
        e,
        vec!["physics.heat.edges.z_min: is a face of a 3D domain; this case is 2D (domain.min has 2 coordinates)"]
    );
    let e = errors(&cube(&|v| v["physics"]["heat"]["walls"] = "seed".into()));
    assert!(
        e.iter()
            .any(|m| m.starts_with("physics.heat.walls: the seed wall treatment")),
        "{e:?}"
    );
    let e = errors(&cube(
        &|v| {
            v["physics"]["heat"]["regions"] =
                serde_json::json!([{"min": [0.0, 0.0], "max": [0.5, 0.5], "conductivity": 1.0}])
        },
    ));
    assert_eq!(e.len(), 2, "{e:?}");
    assert!(e[0].starts_with("physics.heat.regions[0].min: must have 3 coordinates"));
    let e = errors(&cube(&|v| v["domain"]["max"][2] = 1.02.into()));
    assert!(
        e.iter()
            .any(|m| m.contains("must divide the domain depth 1.02 m")),
        "{e:?}"
    );
    let e = errors(&cube(&|v| v["domain"]["max"][2] = (-1.0).into()));
    assert!(
        e.iter()
            .any(|m| m.starts_with("domain.max[2]: must exceed")),
        "{e:?}"
    );
    // A 2D fluid case given a third coordinate must name its z faces, and every 3D fluid
    // field with the wrong number of components, or a 2D-only choice, is named.
    let mut dam: serde_json::Value =
        serde_json::from_str(include_str!("../cases/dam_break.json")).unwrap();
    let (lo, hi) = (dam["domain"]["min"].clone(), dam["domain"]["max"].clone());
    dam["domain"]["min"] = serde_json::json!([lo[0], lo[1], 0.0]);
    dam["domain"]["max"] = serde_json::json!([hi[0], hi[1], hi[1]]);
    let e = errors(&dam.to_string());
    assert!(
        e.iter()
            .any(|m| m.starts_with("physics.fluid.edges: a 3D domain needs the face z_min")),
        "{e:?}"
    );
    assert!(
        e.iter()
            .any(|m| m.starts_with("physics.fluid.gravity: must have 3 components")),
        "{e:?}"
    );
    const TANK: &str = include_str!("../cases/hydrostatic_tank_3d.json");
    let tank = |f: &dyn Fn(&mut serde_json::Value)| {
        let mut v: serde_json::Value = serde_json::from_str(TANK).unwrap();
        f(&mut v["physics"]["fluid"]);
        errors(&v.to_string())
    };
    assert_eq!(tank(&|_| {}), Vec::<String>::new());
    let e = tank(&|f| f["edges"]["top"] = serde_json::json!({"moving_wall": [1.0, 0.0]}));
    assert!(
        e[0].starts_with("physics.fluid.edges.top.moving_wall: must have 3 components"),
        "{e:?}"
    );
    let e = tank(&|f| f["edges"]["top"] = serde_json::json!({"moving_wall": [1.0, 0.5, 0.0]}));
    assert!(
        e[0].starts_with("physics.fluid.edges.top.moving_wall: a wall moves along itself"),
        "{e:?}"
    );
    let e = tank(&|f| f["walls"] = "seed".into());
    assert!(
        e[0].starts_with("physics.fluid.walls: the seed walls"),
        "{e:?}"
    );
    let e = tank(&|f| f["gravity"] = serde_json::json!([0.0, -9.81, -1.0]));
    assert!(
        e[0].starts_with("physics.fluid.gravity: a hydrostatic start"),
        "{e:?}"
    );
    let e = tank(&|f| f["initial"] = "beltrami".into());
    assert!(
        e[0].starts_with("physics.fluid.initial: the Beltrami flow lives on a periodic cube"),
        "{e:?}"
    );
    let e = tank(&|f| {
        f["obstacles"] = serde_json::json!([
            {"min": [0.1, 0.1, 0.0], "max": [0.5, 0.5, 0.5]},
            {"min": [0.4, 0.4, 0.0], "max": [0.6, 0.6, 0.3]},
            {"min": [0.1, 0.1], "max": [0.2, 0.2]}
        ])
    });
    assert!(
        e.iter()
            .any(|m| m.starts_with("physics.fluid.obstacles[1]: overlaps obstacles[0]")),
        "{e:?}"
    );
    assert!(
        e.iter()
            .any(|m| m.starts_with("physics.fluid.obstacles[2].min: must have 3 coordinates")),
        "{e:?}"
    );
    let e =
        tank(&|f| f["fluid_region"] = serde_json::json!({"min": [0.0, 0.0], "max": [0.5, 0.5]}));
    assert!(
        e.iter()
            .any(|m| m.starts_with("physics.fluid.fluid_region.min: must have 3 coordinates")),
        "{e:?}"
    );
    let e = tank(&|f| {
        f["fluid_region"] = serde_json::json!({"min": [0.0, 0.6, 0.0], "max": [0.5, 0.5, 0.5]})
    });
    assert!(
        e.iter().any(|m| m
            .starts_with("physics.fluid.fluid_region.max[1]: must exceed min[1] = 0.6, got 0.5")),
        "{e:?}"
    );
    // The cube's reference on the tank (lid missing, z_max free).
    let e = tank(&|f| f["reference"] = "albensoeder2005_re1000".into());
    assert!(
        e.iter().any(|m| m
            .starts_with("physics.fluid.reference: albensoeder2005_re1000 is the lid-driven cube")),
        "{e:?}"
    );
    let e = tank(&|f| f["reference"] = "duct_poiseuille".into());
    assert!(
        e.iter()
            .any(|m| m.starts_with("physics.fluid.reference: duct_poiseuille is a 3D duct")),
        "{e:?}"
    );
    assert!(
        e.iter()
            .any(|m| m.starts_with("physics.fluid.gravity: duct_poiseuille is driven")),
        "{e:?}"
    );
    // A z face on a 2D fluid case.
    let mut flat: serde_json::Value =
        serde_json::from_str(include_str!("../cases/hydrostatic_tank.json")).unwrap();
    flat["physics"]["fluid"]["edges"]["z_min"] = "wall".into();
    let e = errors(&flat.to_string());
    assert!(
        e[0].starts_with("physics.fluid.edges.z_min: is a face of a 3D domain"),
        "{e:?}"
    );
}
