//! The cases shipped with Tait (the files under `cases/`), compiled in so the CLI and the service
//! offer them wherever they run.

/// `(name, JSON text)` of every shipped case, in listing order.
pub const SHIPPED: &[(&str, &str)] = &[
    ("heat_plate", include_str!("../../cases/heat_plate.json")),
    ("heat_cube", include_str!("../../cases/heat_cube.json")),
    (
        "heat_plate_seed",
        include_str!("../../cases/heat_plate_seed.json"),
    ),
    (
        "lid_driven_cavity",
        include_str!("../../cases/lid_driven_cavity.json"),
    ),
    (
        "lid_driven_cavity_re1000",
        include_str!("../../cases/lid_driven_cavity_re1000.json"),
    ),
    (
        "lid_driven_cavity_seed",
        include_str!("../../cases/lid_driven_cavity_seed.json"),
    ),
    ("poiseuille", include_str!("../../cases/poiseuille.json")),
    ("couette", include_str!("../../cases/couette.json")),
    (
        "taylor_green",
        include_str!("../../cases/taylor_green.json"),
    ),
    (
        "hydrostatic_tank",
        include_str!("../../cases/hydrostatic_tank.json"),
    ),
    ("dam_break", include_str!("../../cases/dam_break.json")),
    ("beltrami", include_str!("../../cases/beltrami.json")),
    (
        "dam_break_column_3d",
        include_str!("../../cases/dam_break_column_3d.json"),
    ),
    (
        "duct_poiseuille",
        include_str!("../../cases/duct_poiseuille.json"),
    ),
    (
        "taylor_green_3d",
        include_str!("../../cases/taylor_green_3d.json"),
    ),
    (
        "hydrostatic_tank_3d",
        include_str!("../../cases/hydrostatic_tank_3d.json"),
    ),
    (
        "lid_driven_cube_re1000",
        include_str!("../../cases/lid_driven_cube_re1000.json"),
    ),
    (
        "bench_dam_break",
        include_str!("../../cases/bench_dam_break.json"),
    ),
    (
        "bench_dam_break_3d",
        include_str!("../../cases/bench_dam_break_3d.json"),
    ),
];

/// The JSON text of the shipped case `name`.
pub fn shipped(name: &str) -> Option<&'static str> {
    SHIPPED.iter().find(|(n, _)| *n == name).map(|(_, j)| *j)
}
