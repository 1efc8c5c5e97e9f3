//! Cost of one plant tick (100 us of physics, every substep) and of its parts, against the goal of 1 % of the
//! period (docs/DESIGN.md section 8). `cargo bench -p plant-proc`.
//!
//! - `tick/*`: one `Plant::tick` at the default step (2 RK4 substeps = 8 rate evaluations + the sensor
//!   sample), holding 13.5 deg in the paper's case (5000 m, 500 km/h) or slewing at 10000 rpm;
//! - `tick_substeps/N`: the same with N substeps, to show how the step sets the cost;
//! - `rates`: one evaluation of the rate function alone;
//! - `sensors_noisy`: the tick with Gaussian noise on every sensor;
//! - `tick_switching`: the optional switching model of the inverter (20 kHz edges resolved exactly);
//! - `parts/*`: pieces of one rate evaluation (libm sincos, the hinge-torque law).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use plant_proc::{Inputs, Plant};
use rt_core::contract::params::EhaParams;
use std::hint::black_box;

fn paper_hold(params: &EhaParams) -> (Plant, Inputs) {
    let plant = Plant::trimmed(params, 13.5, 5000.0, 500.0).expect("trim");
    let u = plant.trim_inputs().expect("trim inputs");
    (plant, u)
}

fn bench(c: &mut Criterion) {
    let p = EhaParams::nominal();

    let (mut plant, u) = paper_hold(&p);
    c.bench_function("tick/hold_13.5deg", |b| {
        b.iter(|| {
            plant.tick(black_box(&u));
        })
    });

    let (mut plant, mut u) = paper_hold(&p);
    u.drive_enable = false;
    u.motor_speed_override_rad_s = Some(1047.2);
    c.bench_function("tick/slew_10000rpm", |b| {
        b.iter(|| {
            plant.tick(black_box(&u));
            // Keep inside the travel: back to the trim every 0.1 s of simulated time.
            if plant.tick_count() % 1000 == 0 {
                plant = paper_hold(&p).0;
            }
        })
    });

    let mut group = c.benchmark_group("tick_substeps");
    for n in [1u32, 2, 4, 8] {
        let mut q = p;
        q.integrator.substeps_per_tick = n;
        let (mut plant, u) = paper_hold(&q);
        group.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| plant.tick(black_box(&u)))
        });
    }
    group.finish();

    let (plant, _) = paper_hold(&p);
    c.bench_function("rates", |b| b.iter(|| black_box(&plant).rates()));

    let noisy = p
        .with_overrides(
            "[sensors.jack_position]\nnoise_std = 1e-6\n[sensors.motor_speed]\nnoise_std = 0.1\n\
             [sensors.rotor_angle]\nnoise_std = 1e-4\n[sensors.phase_current]\nnoise_std = 0.1\n\
             [sensors.dc_bus_voltage]\nnoise_std = 0.1\n[sensors.chamber_pressure]\nnoise_std = 1e3\n\
             [sensors.elevator_angle]\nnoise_std = 1e-5\n",
        )
        .expect("overrides");
    let (mut plant, u) = paper_hold(&noisy);
    c.bench_function("sensors_noisy/tick", |b| {
        b.iter(|| plant.tick(black_box(&u)))
    });

    // Parts of one rate evaluation: its two libm sincos (rotor angle for Park, lever angle) and the aero law.
    c.bench_function("parts/libm_sincos", |b| {
        b.iter(|| libm::sincos(black_box(1.234)))
    });
    let law = plant_proc::aero::HingeTorqueLaw::new(&p.aero, 7089.0);
    c.bench_function("parts/hinge_torque", |b| {
        b.iter(|| law.torque_nm(black_box(0.2356)))
    });

    let sw = p
        .with_overrides("[inverter]\nswitching_model = true\n")
        .expect("overrides");
    let (mut plant, u) = paper_hold(&sw);
    c.bench_function("tick_switching", |b| b.iter(|| plant.tick(black_box(&u))));
}

criterion_group!(benches, bench);
criterion_main!(benches);
