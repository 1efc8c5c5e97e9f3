//! Determinism: the same inputs give the same state bytes, tick by tick, noise and faults included; and the
//! switching model of the inverter agrees with the averaged one on the mean while showing the ripple.

use plant_proc::{Inputs, Plant, PlantFault};
use rt_core::contract::params::EhaParams;

fn noisy() -> EhaParams {
    EhaParams::nominal()
        .with_overrides(
            "[sensors]\nseed = 42\n\
             [sensors.jack_position]\nnoise_std = 1e-5\nquantum = 1e-6\nbias = 0.0\n\
             [sensors.motor_speed]\nnoise_std = 0.5\nquantum = 0.0\nbias = 0.0\n\
             [sensors.phase_current]\nnoise_std = 0.2\nquantum = 0.01\nbias = 0.0\n",
        )
        .unwrap()
}

/// A scripted run: a speed-command-like open-loop voltage, a fault injected and cleared on the way.
fn scripted(params: &EhaParams, ka_nudge: f64) -> (Vec<Vec<u8>>, Vec<[u64; 4]>) {
    let mut plant = Plant::trimmed(params, 8.75, 5000.0, 500.0).unwrap();
    let (mut bytes, mut samples) = (Vec::new(), Vec::new());
    for k in 0..600u32 {
        if k == 200 {
            plant.inject(PlantFault::PumpLeakageGrowth, 4.0).unwrap();
            plant.inject(PlantFault::PositionSensorNoise, 2e-5).unwrap();
        }
        if k == 400 {
            plant.clear(PlantFault::PumpLeakageGrowth);
        }
        let vq = 4.0 + 20.0 * f64::from(k % 100) / 100.0;
        let [ka, kb, kc] = plant.duties_for_dq_voltage(-0.3, vq);
        let u = Inputs {
            ka: ka + ka_nudge,
            kb,
            kc,
            ..plant.trim_inputs().unwrap()
        };
        plant.tick(&u);
        bytes.push(plant.state_bytes());
        let s = plant.sensors();
        samples.push([
            s.jack_position_m.to_bits(),
            s.motor_speed_rad_s.to_bits(),
            s.phase_current_a_a.to_bits(),
            s.rotor_angle_rad.to_bits(),
        ]);
    }
    (bytes, samples)
}

#[test]
fn same_inputs_same_state_bytes() {
    let p = noisy();
    let (a, sa) = scripted(&p, 0.0);
    let (b, sb) = scripted(&p, 0.0);
    assert_eq!(a, b);
    assert_eq!(sa, sb);
    // The check can fail: a 1e-12 change of one duty changes the bytes.
    let (c, _) = scripted(&p, 1e-12);
    assert_ne!(a.last(), c.last());
    // And the noise really is there.
    let speeds: std::collections::BTreeSet<u64> = sa.iter().map(|s| s[1]).collect();
    assert!(speeds.len() > 500);
}

#[test]
fn another_seed_gives_other_noise_but_the_same_physics() {
    let p = noisy();
    let q = p.with_overrides("[sensors]\nseed = 43\n").unwrap();
    let (a, sa) = scripted(&p, 0.0);
    let (b, sb) = scripted(&q, 0.0);
    assert_ne!(sa, sb);
    // The continuous state (the first 16 f64) does not depend on the sensor noise.
    assert_eq!(a.last().unwrap()[..16 * 8], b.last().unwrap()[..16 * 8]);
}

fn hold_run(params: &EhaParams, n: usize) -> (Plant, Vec<f64>) {
    let mut plant = Plant::trimmed(params, 13.5, 5000.0, 500.0).unwrap();
    let mut isq = Vec::with_capacity(n);
    for _ in 0..n {
        let u = plant.trim_inputs().unwrap();
        plant.tick(&u);
        isq.push(plant.state().x.isq_a);
    }
    (plant, isq)
}

#[test]
fn switching_model_matches_the_averaged_mean_and_shows_ripple() {
    // A 13 kHz carrier against the 10 kHz tick: the samples fall at changing carrier phases (at 20 kHz they
    // would always fall on the carrier's peak or valley, the centre of a zero vector, where the ripple
    // crosses its mean).
    let avg = EhaParams::nominal()
        .with_overrides("[inverter]\npwm_frequency_hz = 13000.0\n")
        .unwrap();
    let sw = avg
        .with_overrides("[inverter]\nswitching_model = true\n")
        .unwrap();
    let (a, ia) = hold_run(&avg, 300);
    let (s, is) = hold_run(&sw, 300);
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let std = |v: &[f64]| {
        let m = mean(v);
        (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64).sqrt()
    };
    assert!(
        (mean(&is) - mean(&ia)).abs() / mean(&ia) < 0.03,
        "{} vs {}",
        mean(&is),
        mean(&ia)
    );
    assert!(std(&ia) < 0.05, "averaged model: no ripple ({})", std(&ia));
    assert!(std(&is) > 0.05, "switching model: ripple ({})", std(&is));
    let (ta, ts) = (
        a.state().x.theta_el_rad.to_degrees(),
        s.state().x.theta_el_rad.to_degrees(),
    );
    assert!((ta - ts).abs() < 0.01, "{ta} vs {ts}");
    // Deterministic too.
    let (s2, _) = hold_run(&sw, 300);
    assert_eq!(s.state_bytes(), s2.state_bytes());
}

/// A tick begun (its start's rates and diagnostics evaluated once, for the record) and finished is the tick
/// `Plant::tick` runs, bit for bit: nominal, with an imposed motor speed, after a fault injected between begin
/// and finish, and after the state was changed between them.
#[test]
fn begun_and_finished_ticks_equal_plain_ticks() {
    let params = noisy();
    let mut a = Plant::trimmed(&params, 8.75, 5000.0, 500.0).unwrap();
    let mut b = a.clone();
    for k in 0..300u32 {
        let vq = 4.0 + 20.0 * f64::from(k % 50) / 50.0;
        let [ka, kb, kc] = a.duties_for_dq_voltage(-0.3, vq);
        let mut u = Inputs {
            ka,
            kb,
            kc,
            altitude_m: 5000.0 + f64::from(k / 100),
            ..a.trim_inputs().unwrap()
        };
        if (100..110).contains(&k) {
            u.motor_speed_override_rad_s = Some(50.0);
        }
        let begun = b.begin_tick(&u);
        assert_eq!(begun.diagnostics, a.diagnostics_with(&u), "tick {k}");
        if k == 150 {
            a.inject(PlantFault::PumpLeakageGrowth, 4.0).unwrap();
            b.inject(PlantFault::PumpLeakageGrowth, 4.0).unwrap();
        }
        if k == 200 {
            a.continuous_mut().omega_m_rad_s += 1.0;
            b.continuous_mut().omega_m_rad_s += 1.0;
        }
        a.tick(&u);
        b.finish_tick(&begun);
        assert_eq!(a.state_bytes(), b.state_bytes(), "tick {k}");
        assert_eq!(a.diagnostics(), b.diagnostics(), "tick {k}");
    }
}
