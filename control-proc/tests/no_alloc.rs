//! The controller's tick allocates nothing (docs/DESIGN.md section 8): a counting global allocator over the
//! system one counts the allocations made on this thread while the closed loop runs.

mod common;

use common::{Plant, PlantParams, DEG};
use control_proc::{Controller, ControllerConfig, NominalModel};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    // Only the measuring thread counts, into its own counter (the test harness runs other tests on other
    // threads at the same time: a shared counter would add their allocations).
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

fn add_one() {
    let _ = ALLOCATIONS.try_with(|a| a.set(a.get() + 1));
}

fn counting() -> bool {
    COUNTING.try_with(|c| c.get()).unwrap_or(false)
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if counting() {
            add_one();
        }
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        if counting() {
            add_one();
        }
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if counting() {
            add_one();
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn count_during(f: impl FnOnce()) -> u64 {
    let before = ALLOCATIONS.with(|a| a.get());
    COUNTING.with(|c| c.set(true));
    f();
    COUNTING.with(|c| c.set(false));
    ALLOCATIONS.with(|a| a.get()) - before
}

#[test]
fn the_counter_counts() {
    // The allocator really counts (or the test below could never fail).
    let n = count_during(|| {
        let v: Vec<u64> = Vec::with_capacity(16);
        std::hint::black_box(&v);
    });
    assert_eq!(n, 1);
}

#[test]
fn tick_does_not_allocate() {
    let nominal = NominalModel::default();
    let cfg = ControllerConfig::default();
    let mut plant = Plant::trimmed(PlantParams::default(), 4.0 * DEG);
    let mut ctrl = Controller::trimmed(&nominal, &cfg, &plant.operating_point()).unwrap();
    let mut u_prev = ctrl.tick(0, &plant.sample(0, 4.0 * DEG));
    // A step, the slow loops, saturations, then a fault and the safe state: every path of the tick.
    let n = count_during(|| {
        for k in 1..8000u64 {
            let sp = if k < 1000 { 4.0 * DEG } else { 13.5 * DEG };
            let mut s = plant.sample(k, sp);
            if k >= 7000 {
                s.e_bus_v = 50.0; // bus loss: trips
            }
            let u = ctrl.tick(k, &s);
            plant.advance(&u_prev);
            u_prev = u;
        }
        // A repeated sample (held command) too.
        let s = plant.sample(7999, 13.5 * DEG);
        std::hint::black_box(ctrl.tick(8000, &s));
    });
    assert!(ctrl.fault().is_some());
    assert_eq!(n, 0, "{n} allocations in the tick loop");
}

#[test]
fn control_side_interlock_paths_do_not_allocate() {
    use control_proc::side::ControlSide;
    use rt_core::contract::params::EhaParams;
    use rt_core::contract::scenario::{FaultSpec, Scenario};
    let mut scenario =
        Scenario::from_resolved_toml("name = \"alloc\"\nduration_s = 1.0\n").unwrap();
    scenario.faults.push(FaultSpec {
        t_s: 0.2,
        kind: "loss_of_command".into(),
        magnitude: 1.0,
        duration_s: Some(0.01),
    });
    scenario.interlock.resets_s = vec![0.3, 0.5];
    let mut plant = Plant::trimmed(PlantParams::default(), 4.0 * DEG);
    let mut side = ControlSide::new(
        &EhaParams::default(),
        &scenario,
        100_000,
        10,
        &plant.operating_point(),
    )
    .unwrap();
    let mut row = [0.0; control_proc::side::CONTROL_COLUMNS.len()];
    let mut u_prev = side.step(0, &plant.sample(0, 4.0 * DEG));
    // Loss of command and a scenario reset, an external interlock and its reset, skipped ticks to a
    // stale-sample trip and a reset: every interlock path of the side.
    let n = count_during(|| {
        for k in 1..6000u64 {
            if k == 3500 {
                side.set_interlock(k, true);
            }
            if k == 4500 {
                side.reset(k);
                side.set_interlock(k, false);
            }
            if (5000..5020).contains(&k) {
                side.skip(k);
                continue;
            }
            if k == 5500 {
                side.reset(k);
            }
            let s = plant.sample(k, 4.0 * DEG);
            let u = side.step(k, &s);
            side.record(k, &s, &u, &mut row);
            plant.advance(&u_prev);
            u_prev = u;
        }
        std::hint::black_box(side.trip());
    });
    assert_eq!(n, 0, "{n} allocations in the side's loop");
}
