//! The whole cascade on the small test plant of `common`, with the LET exchange (the command computed from
//! sample k is applied over [t_{k+1}, t_{k+2})): the paper's case (trimmed at 4 deg, 5000 m, 500 km/h, a step
//! to 13.5 deg at 0.2 s, a step to 8 deg at 1.6 s).

mod common;

use common::{Plant, PlantParams, Row, DEG};
use control_proc::{Controller, ControllerConfig, FaultCode, NominalModel, PositionFeedback};

/// Runs `ticks` ticks from a plant and controller trimmed at `theta0`, the set point from `setpoint(t)`.
fn run(
    prm: PlantParams,
    cfg: &ControllerConfig,
    nominal: &NominalModel,
    theta0: f64,
    ticks: u64,
    setpoint: impl Fn(f64) -> f64,
) -> (Vec<Row>, Controller) {
    let mut plant = Plant::trimmed(prm, theta0);
    let mut ctrl = Controller::trimmed(nominal, cfg, &plant.operating_point()).unwrap();
    let mut rows = Vec::with_capacity(ticks as usize);
    let mut u_prev = None;
    for k in 0..ticks {
        let t = k as f64 * prm.period;
        let sp = setpoint(t);
        let s = plant.sample(k, sp);
        let u = ctrl.tick(k, &s);
        rows.push(Row {
            tick: k,
            setpoint: sp,
            theta_s: plant.theta_s,
            theta_jack: nominal.elevator_angle_rad(s.x_jack_m),
            omega: plant.omega,
            out: u,
            iq: plant.iq,
            id: plant.id,
        });
        // LET: this tick the plant applies the previous command (at tick 0, the trimmed one).
        plant.advance(&u_prev.unwrap_or(u));
        u_prev = Some(u);
    }
    (rows, ctrl)
}

/// Step metrics on the controlled angle between ticks [k0, k1): overshoot (fraction of the step), mean error
/// over the last 50 ms (deg), settling time (s) to within 2 % of the step, rise time 10-90 % (s).
struct Metrics {
    overshoot: f64,
    sse_deg: f64,
    settling_s: f64,
    rise_s: f64,
}

fn metrics(rows: &[Row], k0: usize, k1: usize, from: f64, to: f64) -> Metrics {
    let seg = &rows[k0..k1];
    let step = to - from;
    let frac = |th: f64| (th - from) / step;
    let overshoot = seg
        .iter()
        .map(|r| frac(r.theta_jack))
        .fold(f64::MIN, f64::max)
        - 1.0;
    let last = &seg[seg.len() - 500..];
    let sse_deg = last.iter().map(|r| (r.theta_jack - to) / DEG).sum::<f64>() / last.len() as f64;
    let settled_from = seg
        .iter()
        .rposition(|r| (r.theta_jack - to).abs() > 0.02 * step.abs())
        .map_or(0, |i| i + 1);
    let t10 = seg
        .iter()
        .position(|r| frac(r.theta_jack) >= 0.1)
        .unwrap_or(0);
    let t90 = seg
        .iter()
        .position(|r| frac(r.theta_jack) >= 0.9)
        .unwrap_or(0);
    Metrics {
        overshoot,
        sse_deg,
        settling_s: settled_from as f64 * 1e-4,
        rise_s: (t90 - t10) as f64 * 1e-4,
    }
}

fn paper_case(cfg: &ControllerConfig) -> (Vec<Row>, Controller) {
    let n = NominalModel::default();
    run(PlantParams::default(), cfg, &n, 4.0 * DEG, 30_000, |t| {
        if t < 0.2 {
            4.0 * DEG
        } else if t < 1.6 {
            13.5 * DEG
        } else {
            8.0 * DEG
        }
    })
}

#[test]
fn paper_case_reaches_both_set_points() {
    let (rows, ctrl) = paper_case(&ControllerConfig::default());
    assert!(ctrl.fault().is_none(), "{:?}", ctrl.fault());
    assert!(rows
        .iter()
        .all(|r| r.out.fault == FaultCode::None && r.out.drive_enable));

    // Trimmed: nothing moves before the first step.
    let before = rows[..2000]
        .iter()
        .map(|r| (r.theta_jack - 4.0 * DEG).abs())
        .fold(0.0, f64::max);
    assert!(
        before < 0.002 * DEG,
        "moved {} deg while trimmed",
        before / DEG
    );

    for (k0, k1, from, to) in [(2000, 16_000, 4.0, 13.5), (16_000, 30_000, 13.5, 8.0)] {
        let m = metrics(&rows, k0, k1, from * DEG, to * DEG);
        eprintln!(
            "{from} -> {to} deg: overshoot {:.2} %, sse {:.5} deg, settling {:.3} s, rise {:.3} s",
            100.0 * m.overshoot,
            m.sse_deg,
            m.settling_s,
            m.rise_s
        );
        assert!(m.overshoot < 0.05, "overshoot {}", m.overshoot);
        assert!(m.sse_deg.abs() <= 0.02, "sse {} deg", m.sse_deg);
        assert!(m.settling_s <= 0.5, "settling {} s", m.settling_s);
    }

    // Rate-limited slew near 50 deg/s: the 9.5 deg step takes at least 9.5 / 55 s from 10 % to 90 %.
    let m = metrics(&rows, 2000, 16_000, 4.0 * DEG, 13.5 * DEG);
    let slew_deg_s = 0.8 * 9.5 / m.rise_s;
    assert!(
        slew_deg_s > 40.0 && slew_deg_s < 55.0,
        "slew {slew_deg_s} deg/s"
    );

    // Speed saturated at the maximum, no overspeed; currents within the limit.
    let n = NominalModel::default();
    let w_max = rows.iter().map(|r| r.omega.abs()).fold(0.0, f64::max);
    assert!(
        w_max > 0.95 * n.omega_max_rad_s() && w_max < 1.05 * n.omega_max_rad_s(),
        "{w_max}"
    );
    let i_max = rows
        .iter()
        .map(|r| libm::sqrt(r.id * r.id + r.iq * r.iq))
        .fold(0.0, f64::max);
    assert!(i_max < 1.1 * n.i_max_a, "{i_max}");
    // isd held near 0 throughout (isd_ref = 0, decoupled).
    let id_max = rows.iter().map(|r| r.id.abs()).fold(0.0, f64::max);
    assert!(id_max < 5.0, "isd reached {id_max} A");
}

#[test]
fn position_integral_does_not_wind_up_in_the_saturated_slew() {
    let (rows, _) = paper_case(&ControllerConfig::default());
    // During the slew (speed set point saturated) the position integrator does not move; compare the
    // integrator just before the step with its value while saturated. We read it through the speed set point:
    // once the error is inside the band the speed set point carries it. Here: re-run and probe directly.
    let n = NominalModel::default();
    let prm = PlantParams::default();
    let mut plant = Plant::trimmed(prm, 4.0 * DEG);
    let mut ctrl =
        Controller::trimmed(&n, &ControllerConfig::default(), &plant.operating_point()).unwrap();
    let mut u_prev = None;
    let mut integ_before = 0.0;
    let mut max_dev: f64 = 0.0;
    for k in 0..6000u64 {
        let sp = if k < 2000 { 4.0 * DEG } else { 13.5 * DEG };
        let s = plant.sample(k, sp);
        let u = ctrl.tick(k, &s);
        let (_, _, integ) = ctrl.integrators();
        if k == 1999 {
            integ_before = integ;
        }
        if k >= 2000 && (u.omega_ref_rad_s.abs() >= n.omega_max_rad_s() - 1e-9) {
            max_dev = max_dev.max((integ - integ_before).abs());
        }
        plant.advance(&u_prev.unwrap_or(u));
        u_prev = Some(u);
    }
    assert_eq!(
        max_dev, 0.0,
        "integrator moved by {max_dev} rad/s during the saturated slew"
    );
    // And the overshoot stays bounded (the step metrics of the first test).
    let m = metrics(&rows, 2000, 16_000, 4.0 * DEG, 13.5 * DEG);
    assert!(m.overshoot < 0.05);
}

#[test]
fn p_only_loop_leaves_the_leakage_error_the_design_removes() {
    // docs/PARAMETERS.md: a P-only loop leaves about 0.02 deg at 70 bar. Without feed-forward and integral the
    // error shows; with the defaults it is gone (first test).
    let mut cfg = ControllerConfig {
        leakage_feedforward: false,
        ..ControllerConfig::default()
    };
    cfg.targets.position_integral_ratio = 0.0;
    let (rows, _) = paper_case(&cfg);
    let m = metrics(&rows, 2000, 16_000, 4.0 * DEG, 13.5 * DEG);
    eprintln!("P only: sse {:.4} deg", m.sse_deg);
    assert!(m.sse_deg < -0.012, "{}", m.sse_deg);
}

#[test]
fn surface_angle_feedback_also_tracks() {
    let cfg = ControllerConfig {
        position_feedback: PositionFeedback::SurfaceAngle,
        ..ControllerConfig::default()
    };
    let (rows, ctrl) = paper_case(&cfg);
    assert!(ctrl.fault().is_none());
    let m = metrics(&rows, 2000, 16_000, 4.0 * DEG, 13.5 * DEG);
    assert!(
        m.sse_deg.abs() <= 0.02 && m.overshoot < 0.05,
        "{} {}",
        m.sse_deg,
        m.overshoot
    );
}

#[test]
fn worst_corner_sea_level_800_kmh_holds_13_5_deg() {
    // 800 km/h at sea level: 27 kN m hinge torque, ~300 bar. Trimmed at 13.5 deg, held for 1 s.
    let rho = 1.225;
    let v: f64 = 800.0 / 3.6;
    let prm = PlantParams {
        q_dyn: 0.5 * rho * v * v,
        ..PlantParams::default()
    };
    // This test plant is rigid between the jack and the surface (no linkage or anchorage compliance): its
    // nominal model says so, or the disagreement monitor would take 300 bar's 0.5 deg of deflection it
    // expects, and does not see, for a sensor fault.
    let n = NominalModel {
        linkage_stiffness_n_m: 1e15,
        anchorage_stiffness_n_m: 1e15,
        ..NominalModel::default()
    };
    let (rows, ctrl) = run(
        prm,
        &ControllerConfig::default(),
        &n,
        13.5 * DEG,
        10_000,
        |_| 13.5 * DEG,
    );
    assert!(ctrl.fault().is_none(), "{:?}", ctrl.fault());
    let worst = rows
        .iter()
        .map(|r| (r.theta_jack - 13.5 * DEG).abs() / DEG)
        .fold(0.0, f64::max);
    assert!(worst < 0.05, "{worst} deg");
    assert!(rows.last().map(|r| r.out.isq_ref_a).unwrap_or(0.0) > 150.0);
}

#[test]
fn a_robustness_case_with_a_mismatched_nominal_model_still_tracks() {
    // The controller believes R, L and J 30 % off and leakage half of the truth.
    let n = NominalModel {
        ra_ohm: 0.06 * 1.3,
        ld_h: 0.25e-3 * 0.7,
        lq_h: 0.25e-3 * 0.7,
        j_kg_m2: 1.2e-3 * 1.3,
        pump_internal_leak_m3_per_s_pa: 0.5e-12,
        ..NominalModel::default()
    };
    let cfg = ControllerConfig::for_nominal(&n);
    let (rows, ctrl) = run(PlantParams::default(), &cfg, &n, 4.0 * DEG, 16_000, |t| {
        if t < 0.2 {
            4.0 * DEG
        } else {
            13.5 * DEG
        }
    });
    assert!(ctrl.fault().is_none());
    let m = metrics(&rows, 2000, 16_000, 4.0 * DEG, 13.5 * DEG);
    assert!(
        m.sse_deg.abs() <= 0.02 && m.overshoot < 0.05,
        "{} {}",
        m.sse_deg,
        m.overshoot
    );
}
