//! Trim: the plant in equilibrium at a given deflection and flight condition, so a run starts without a
//! transient.
//!
//! Worked backwards from the surface, with every smoothed law evaluated exactly as the rate function does:
//! 1. surface at rest: the link's moment balances the hinge torque, `F r_eff = -C_aero(theta)` (the smoothed
//!    Coulomb friction is zero at rest);
//! 2. transmission spring: `x_rod = x_lever + F / k`; rod: `A (p1 - p2) = F`; body on its anchorage:
//!    `x_body = -F / k_a`;
//! 3. mode valve active, accumulator at its nominal pressure: the chambers' common level is where the
//!    anti-cavitation feed equals the pump's external leakage (one monotone equation, solved by bisection);
//! 4. the pump turns just fast enough to make up the leakage (internal, external, cross-piston);
//! 5. the motor carries the pump torque plus friction with `isd = 0`, the dq voltage follows from eq. 1-2,
//!    and the bus sits at the source voltage less the drop of the current it supplies.

use crate::aero::{dynamic_pressure_pa, HingeTorqueLaw, KMH_TO_M_S};
use crate::atmosphere::density_kg_m3;
use crate::hydraulic_block::{self as hb, Accumulator, CheckValveState};
use crate::linkage::Linkage;
use crate::plant::{Inputs, Plant, PlantError};
use crate::pmsm::Motor;
use crate::pump::Pump;
use crate::state::ContinuousState;
use rt_core::contract::params::EhaParams;

/// The equilibrium found by [`Plant::trimmed`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrimPoint {
    pub deflection_rad: f64,
    pub altitude_m: f64,
    pub airspeed_kmh: f64,
    /// Hinge torque at the trim, N m.
    pub hinge_torque_nm: f64,
    /// Chamber pressure difference p1 - p2, Pa.
    pub dp_pa: f64,
    /// Pump speed that makes up the leakage, rad/s.
    pub omega_m_rad_s: f64,
    /// q current holding the pump torque, A.
    pub isq_a: f64,
    /// dq voltage holding the currents, V.
    pub vsd_v: f64,
    pub vsq_v: f64,
}

fn err(msg: String) -> PlantError {
    PlantError::Trim(msg)
}

impl Plant {
    /// A plant in equilibrium at `deflection_deg`, altitude `altitude_m` and airspeed `airspeed_kmh`, with the
    /// mode valve active and the drive enabled (see [`Plant::trim_inputs`] for the inputs that hold it).
    pub fn trimmed(
        params: &EhaParams,
        deflection_deg: f64,
        altitude_m: f64,
        airspeed_kmh: f64,
    ) -> Result<Plant, PlantError> {
        params.validate()?;
        let (x, point) = solve(params, deflection_deg, altitude_m, airspeed_kmh)?;
        let mut plant = Plant::with_state(params, x);
        plant.trim_point = Some(point);
        // Take the first sample under the holding inputs.
        let inputs = plant.trim_inputs().unwrap_or_default();
        plant.set_drive(&inputs);
        Ok(plant)
    }

    /// The equilibrium the plant was trimmed at, if any.
    pub fn trim_point(&self) -> Option<&TrimPoint> {
        self.trim_point.as_ref()
    }

    /// The open-loop inputs that hold the trim at the present state: drive enabled, valve active, the trim's
    /// flight condition, and the switching functions of the trim's dq voltage at the present rotor angle.
    pub fn trim_inputs(&self) -> Option<Inputs> {
        let t = self.trim_point.as_ref()?;
        let [ka, kb, kc] = self.duties_for_dq_voltage(t.vsd_v, t.vsq_v);
        Some(Inputs {
            ka,
            kb,
            kc,
            drive_enable: true,
            mode_valve_active: true,
            altitude_m: t.altitude_m,
            airspeed_kmh: t.airspeed_kmh,
            gust_nm: 0.0,
            motor_speed_override_rad_s: None,
        })
    }
}

/// Finds the equilibrium state.
pub fn solve(
    p: &EhaParams,
    deflection_deg: f64,
    altitude_m: f64,
    airspeed_kmh: f64,
) -> Result<(ContinuousState, TrimPoint), PlantError> {
    let e = &p.elevator;
    if !(deflection_deg.is_finite()
        && deflection_deg >= e.travel_min_deg
        && deflection_deg <= e.travel_max_deg)
    {
        return Err(err(format!(
            "deflection {deflection_deg} deg is outside the travel {} ..= {} deg",
            e.travel_min_deg, e.travel_max_deg
        )));
    }
    let z0 = p.aero.density_law_altitude_m;
    if !(altitude_m.is_finite() && altitude_m > -z0 && altitude_m < z0) {
        return Err(err(format!(
            "altitude {altitude_m} m is outside -{z0} < altitude < {z0} m"
        )));
    }
    if !(airspeed_kmh.is_finite() && airspeed_kmh >= 0.0) {
        return Err(err(format!(
            "airspeed {airspeed_kmh} km/h must be finite and >= 0"
        )));
    }
    let theta = deflection_deg.to_radians();
    let q = dynamic_pressure_pa(
        density_kg_m3(&p.aero, altitude_m),
        airspeed_kmh * KMH_TO_M_S,
    );
    let hinge = HingeTorqueLaw::new(&p.aero, q).torque_nm(theta);

    // 1-2: forces and positions.
    let linkage = Linkage::new(&p.linkage, true);
    let lever = linkage.lever(theta);
    let f_link = -hinge / lever.r_eff_m;
    let x_rod = lever.x_m + f_link / p.linkage.stiffness_n_m;
    let area = p.jack.area_m2();
    let dp = f_link / area;
    let x_body = -f_link / p.jack.anchorage_stiffness_n_m;
    if (x_rod - x_body).abs() >= p.jack.half_stroke_m {
        return Err(err(format!(
            "the jack position {:.4} m is outside the stroke",
            x_rod - x_body
        )));
    }
    let h = &p.hydraulic;
    if dp.abs() >= h.relief_crack_pa {
        return Err(err(format!(
            "holding {hinge:.0} N m needs {:.1} bar, above the relief crack {:.1} bar",
            dp / 1e5,
            h.relief_crack_pa / 1e5
        )));
    }

    // 3: the chambers' common level.
    let pump = Pump::new(&p.pump, 1.0);
    let p_acc = h.accumulator_nominal_pa;
    let g_ext = pump.external_leakage_m3_s_pa;
    let feed = |pm: f64| {
        let (p1, p2) = (pm + 0.5 * dp, pm - 0.5 * dp);
        hb::check_valve_flow_m3_s(h, p_acc - p1, CheckValveState::Normal)
            + hb::check_valve_flow_m3_s(h, p_acc - p2, CheckValveState::Normal)
            - g_ext * (p1 + p2 - 2.0 * p_acc)
    };
    let (mut lo, mut hi) = (
        h.cavitation_floor_pa + 0.5 * dp.abs(),
        p_acc + dp.abs() + 1e5,
    );
    if !(feed(lo) > 0.0 && feed(hi) < 0.0) {
        return Err(err(
            "no chamber pressure level balances the anti-cavitation feed".into(),
        ));
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if feed(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let pm = 0.5 * (lo + hi);
    let (p1, p2) = (pm + 0.5 * dp, pm - 0.5 * dp);

    // 4: leakage make-up, from chamber 1's balance with the jack at rest.
    let q_cv1 = hb::check_valve_flow_m3_s(h, p_acc - p1, CheckValveState::Normal);
    let band = h.relief_full_flow_pa - h.relief_crack_pa;
    let q_relief = hb::relief_flow_m3_s(dp, h.relief_crack_pa, band, h.relief_full_flow_m3_s)
        - hb::relief_flow_m3_s(-dp, h.relief_crack_pa, band, h.relief_full_flow_m3_s);
    let q_cp = p.jack.cross_piston_leakage_m3_s_pa * dp;
    let q_geo = pump.internal_leakage_m3_s_pa * dp + g_ext * (p1 - p_acc) + q_cp + q_relief - q_cv1;
    let omega = q_geo / pump.d_per_rad_m3;

    // 5: motor and bus.
    let motor = Motor::new(&p.pmsm);
    let t_pump = pump.flows(omega, p1, p2, p_acc).torque_nm;
    let isq = (t_pump + motor.friction_nm(omega)) / motor.torque_nm(0.0, 1.0);
    let we = motor.p * omega;
    let vsd = -we * motor.lq_h * isq;
    let vsq = motor.ra_ohm * isq + we * motor.km_wb;
    let power = vsq * isq;
    let (es, rs) = (p.dc_bus.source_voltage_v, p.dc_bus.source_resistance_ohm);
    let disc = es * es - 4.0 * rs * power;
    if disc < 0.0 {
        return Err(err(format!(
            "the source cannot deliver the {power:.0} W the trim needs"
        )));
    }
    let v_dc = 0.5 * (es + libm::sqrt(disc));

    let (gas_p, gas_v) = Accumulator::gas_state_at(h, p_acc);
    let x = ContinuousState {
        isd_a: 0.0,
        isq_a: isq,
        omega_m_rad_s: omega,
        theta_m_rad: 0.0,
        v_dc_v: v_dc,
        p1_pa: p1,
        p2_pa: p2,
        acc_gas_abs_pa: gas_p,
        acc_gas_volume_m3: gas_v,
        mode_valve_position: 1.0,
        x_body_m: x_body,
        v_body_m_s: 0.0,
        x_rod_m: x_rod,
        v_rod_m_s: 0.0,
        theta_el_rad: theta,
        omega_el_rad_s: 0.0,
        i_f_a: 0.0,
    };
    let point = TrimPoint {
        deflection_rad: theta,
        altitude_m,
        airspeed_kmh,
        hinge_torque_nm: hinge,
        dp_pa: dp,
        omega_m_rad_s: omega,
        isq_a: isq,
        vsd_v: vsd,
        vsq_v: vsq,
    };
    Ok((x, point))
}
