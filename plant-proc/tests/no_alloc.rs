//! The tick allocates nothing (it will run inside a 10 kHz real-time loop): a counting allocator watches
//! this thread while the plant ticks through every electrical mode and a fault injection.

use plant_proc::{Inputs, Plant, PlantFault};
use rt_core::contract::params::EhaParams;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    static WATCHING: Cell<bool> = const { Cell::new(false) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if WATCHING.with(|w| w.get()) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn ticking_allocates_nothing() {
    // The counter sees this thread's allocations.
    WATCHING.with(|w| w.set(true));
    let probe = std::hint::black_box(vec![1u8; 16]);
    WATCHING.with(|w| w.set(false));
    assert!(ALLOCATIONS.swap(0, Ordering::Relaxed) >= 1);
    drop(probe);
    let noisy = EhaParams::nominal()
        .with_overrides(
            "[sensors.motor_speed]\nnoise_std = 0.1\n[inverter]\nswitching_model = true\n",
        )
        .unwrap();
    for params in [EhaParams::nominal(), noisy] {
        let mut plant = Plant::trimmed(&params, 13.5, 5000.0, 500.0).unwrap();
        let hold = plant.trim_inputs().unwrap();
        let off = Inputs {
            drive_enable: false,
            mode_valve_active: false,
            ..hold
        };
        WATCHING.with(|w| w.set(true));
        for k in 0..300 {
            let u = if k < 100 {
                plant.trim_inputs().unwrap_or(hold)
            } else {
                off
            };
            plant.tick(&u);
            let _ = plant.sensors();
            if k == 150 {
                // Injection happens between ticks; the ticks after it must not allocate either.
                WATCHING.with(|w| w.set(false));
                plant.inject(PlantFault::MotorPhaseOpen, 1.0).unwrap();
                WATCHING.with(|w| w.set(true));
            }
        }
        WATCHING.with(|w| w.set(false));
    }
    assert_eq!(ALLOCATIONS.load(Ordering::Relaxed), 0);
}
