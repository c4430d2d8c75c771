//! Issue 5, "no allocation inside a step": once warm, the shared run loop (`sph::runner::run`)
//! driving a fluid scene — the step itself, the residual sampling every `residual_every` steps
//! and the report handed to the observer — allocates nothing. Counted by a global allocator
//! over every thread of the process; this file holds one test so that no other test allocates
//! beside it.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};
use tait::cases::parse_case;
use tait::cases::shipped::shipped;
use tait::run::fluid::build_sim;
use tait::sph::observer::{CancelToken, Observer, RunInfo, StepReport};
use tait::sph::runner::{run, Control};

struct Counting;

static ALLOCS: AtomicU64 = AtomicU64::new(0);

// SAFETY: forwards every call to the system allocator unchanged; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: the caller's contract is passed on.
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        // SAFETY: as above.
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn alloc_zeroed(&self, l: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: as above.
        unsafe { System.alloc_zeroed(l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, new: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: as above.
        unsafe { System.realloc(p, l, new) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Reads the counter at two steps; everything between them is counted.
struct Window {
    from: u64,
    to: u64,
    at_from: Option<u64>,
    at_to: Option<u64>,
    records: u64,
}

impl Observer for Window {
    fn on_step(&mut self, r: &StepReport) {
        if r.step == self.from {
            self.at_from = Some(ALLOCS.load(Ordering::Relaxed));
        }
        if r.step > self.from && r.step <= self.to && r.record {
            self.records += 1;
        }
        if r.step == self.to {
            self.at_to = Some(ALLOCS.load(Ordering::Relaxed));
        }
    }
}

#[test]
#[cfg_attr(debug_assertions, ignore)]
fn warm_fluid_steps_allocate_nothing() {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .expect("pool");
    // The shipped cavity (continuity + δ-SPH + shifting, walls, moving lid) at 50² — above the
    // parallel threshold, so the rayon passes and the half-list sweeps run — and the periodic
    // Taylor–Green box (no walls).
    for (name, n) in [("lid_driven_cavity", 50), ("taylor_green", 50)] {
        let mut c = parse_case(shipped(name).expect("shipped")).expect("parses");
        c.resolution.nx = Some(n);
        let mut sim = build_sim(&c).expect("builds");
        sim.configure_residuals(10, 1.0);
        let info = RunInfo {
            case: name.into(),
            fluid_particles: sim.fluid_count(),
            boundary_particles: sim.boundary_count(),
            method: String::new(),
            t_end: None,
            max_steps: 400,
            residual_names: Vec::new(),
        };
        let ctl = Control {
            max_steps: 400,
            snapshot_every: 0,
            residual_every: 10,
            ..Control::default()
        };
        // Warm for 100 steps (buffers reach their size, neighbour lists rebuilt several times),
        // then count 300.
        let mut w = Window {
            from: 100,
            to: 400,
            at_from: None,
            at_to: None,
            records: 0,
        };
        let (term, _) = pool.install(|| run(&mut sim, &info, &ctl, &mut w, &CancelToken::new()));
        assert_eq!(term.steps, 400, "{name}: {:?}", term.reason);
        let (a, b) = (w.at_from.expect("step 100"), w.at_to.expect("step 400"));
        // Residuals were sampled inside the window (30 records), so their path is covered.
        assert_eq!(w.records, 30, "{name}");
        assert_eq!(b - a, 0, "{name}: {} allocations in 300 warm steps", b - a);
    }
}
