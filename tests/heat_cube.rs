//! The first 3D scene: steady conduction in the unit cube, the face z = 0 at 100 °C and the other
//! five at 0 °C, against the double Fourier series (`cases::reference::heat_cube`). The same
//! conduction operator as the 2D plate (Cleary & Monaghan 1999 with antisymmetric mirror ghosts)
//! on the dimension-generic kernel and cell grid, solved directly by the run loop's conjugate
//! gradient (`HeatProblem::steady_solve`).

use tait::cases::build::heat_cube_setup;
use tait::cases::reference::heat_cube::CubeReference;
use tait::sph::heat::HeatProblem;
use tait::sph::kernel::KernelKind;
use tait::sph::observer::Status;
use tait::sph::runner::{self, Control};

/// Aluminium, as the 2D plate: ρ = 2700 kg/m³, c = 897 J/(kg·K), k = 237 W/(m·K).
const ALUMINIUM: [f64; 3] = [2700.0, 897.0, 237.0];

/// Solves the n³ cube (cubic spline, h = 1.3 dx, as the plate) and returns the RMS error over
/// the scored inner particles (°C), how many were scored, and the CG iterations.
fn cube_rms(n: usize) -> (f64, usize, u64) {
    let setup = heat_cube_setup(n, 1.0, KernelKind::CubicSpline, 1.3, ALUMINIUM, 100.0, 0.0);
    let (x, y, z) = (setup.x.clone(), setup.y.clone(), setup.z.clone());
    let mut p = HeatProblem::new(setup, 0.9).expect("the cube assembles");
    assert!(
        p.is_symmetric(),
        "one material: the energy-weighted operator is symmetric"
    );
    let term = runner::run_quiet(
        &mut p.steady_solve(),
        &Control {
            steady_tolerance: Some(1e-9),
            max_steps: 100_000,
            ..Control::default()
        },
    );
    assert_eq!(term.status, Status::Converged, "{:?}", term.reason);
    let exact = CubeReference {
        a: 1.0,
        t_hot: 100.0,
        t_cold: 0.0,
    };
    let t = p.temperatures();
    let (mut s2, mut e2, mut count) = (0.0, 0.0, 0);
    for i in 0..t.len() {
        if exact.scored(x[i], y[i], z[i]) {
            let te = exact.steady(x[i], y[i], z[i]);
            s2 += (t[i] - te).powi(2);
            e2 += te * te;
            count += 1;
        }
    }
    // Not a trivial field: the scored temperatures span tens of degrees (RMS ≈ 20 °C).
    let scale = (e2 / count as f64).sqrt();
    assert!(scale > 5.0, "RMS of the exact field {scale} °C");
    ((s2 / count as f64).sqrt(), count, term.steps)
}

/// 20³ within 0.05 °C RMS away from the hot face's edges, and second order from 10³ to 20³ —
/// the 2D plate's figures (issue #14's targets for the cube). Measured: 10³ 0.037 °C, 20³
/// 0.0052 °C (order 2.85), 24 and 49 CG iterations.
#[test]
#[cfg_attr(debug_assertions, ignore)]
fn heat_cube_is_second_order_and_within_five_hundredths_at_20_cubed() {
    let (e10, n10, it10) = cube_rms(10);
    let (e20, n20, it20) = cube_rms(20);
    let order = (e10 / e20).log2();
    eprintln!(
        "heat cube: 10³ RMS {e10:.4} °C ({n10} scored, {it10} CG iterations); 20³ RMS {e20:.4} °C ({n20} scored, {it20} iterations); order {order:.2}"
    );
    assert!(n20 > 4000, "most of the cube is scored: {n20}");
    assert!(e20 < 0.05, "20³ RMS {e20} °C");
    assert!(order >= 1.8, "observed order {order}");
}
