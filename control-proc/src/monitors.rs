//! The controller's monitors (docs/DESIGN.md section 4, controller layer): sensor range and rate plausibility,
//! staleness, overcurrent, overspeed, and a few cross-checks, each answered by a latched [`FaultCode`].
//!
//! Policy is data: every condition is evaluated into a fixed table `(FaultCode, violated)`, and the
//! [`Policy`] maps each code to a [`Decision`]: [`Decision::Trip`] latches the fault and commands the safe
//! state (drive disabled, mode valve to damping: [`Decision::action`]), [`Decision::Report`] only counts it.
//! The default policy ([`DEFAULT_POLICY`]) trips on everything; a study may relax one code. The first code
//! (in code order) that trips in a tick is the one latched; it stays latched until [`Monitors::clear`].

use crate::nominal::NominalModel;
use crate::signals::SensorInput;
use crate::transforms::wrap_pi;

/// Fault codes, with stable numbers and names (records and reports use them; never renumber).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, PartialOrd, Ord)]
#[repr(u16)]
pub enum FaultCode {
    /// No fault.
    #[default]
    None = 0,
    /// The sensor sample did not advance (or is too old) for `stale_ticks` ticks.
    StaleSample = 1,
    JackPositionRange = 2,
    JackPositionRate = 3,
    MotorSpeedRange = 4,
    MotorSpeedRate = 5,
    /// The resolver angle is not a finite number.
    RotorAngleInvalid = 6,
    /// The resolver angle moved in a way the measured speed does not explain.
    RotorAngleRate = 7,
    PhaseCurrentRange = 8,
    BusVoltageRange = 9,
    P1Range = 10,
    P2Range = 11,
    ElevatorAngleRange = 12,
    ElevatorAngleRate = 13,
    /// Jack position (through the kinematics) and surface angle disagree by more than the compliance allows:
    /// a disconnection, or one of the two sensors failed.
    PositionDisagreement = 14,
    /// |Idq| above the overcurrent threshold.
    Overcurrent = 15,
    /// |Omega| above the overspeed threshold.
    Overspeed = 16,
    /// The elevator set point is not finite or outside the mechanical travel (loss of command).
    SetpointInvalid = 17,
    /// The mode valve reads damping while commanded active for longer than its switching time allows.
    ModeValveMismatch = 18,
    /// The plant raised a status flag in the monitors' mask.
    PlantFlag = 19,
}

/// Number of fault conditions (codes other than `None`).
pub const CONDITION_COUNT: usize = 19;

impl FaultCode {
    /// Every condition, in code order.
    pub const CONDITIONS: [FaultCode; CONDITION_COUNT] = [
        FaultCode::StaleSample,
        FaultCode::JackPositionRange,
        FaultCode::JackPositionRate,
        FaultCode::MotorSpeedRange,
        FaultCode::MotorSpeedRate,
        FaultCode::RotorAngleInvalid,
        FaultCode::RotorAngleRate,
        FaultCode::PhaseCurrentRange,
        FaultCode::BusVoltageRange,
        FaultCode::P1Range,
        FaultCode::P2Range,
        FaultCode::ElevatorAngleRange,
        FaultCode::ElevatorAngleRate,
        FaultCode::PositionDisagreement,
        FaultCode::Overcurrent,
        FaultCode::Overspeed,
        FaultCode::SetpointInvalid,
        FaultCode::ModeValveMismatch,
        FaultCode::PlantFlag,
    ];

    /// Stable numeric code.
    pub fn code(self) -> u16 {
        self as u16
    }

    /// Stable snake_case name.
    pub fn name(self) -> &'static str {
        match self {
            FaultCode::None => "none",
            FaultCode::StaleSample => "stale_sample",
            FaultCode::JackPositionRange => "jack_position_range",
            FaultCode::JackPositionRate => "jack_position_rate",
            FaultCode::MotorSpeedRange => "motor_speed_range",
            FaultCode::MotorSpeedRate => "motor_speed_rate",
            FaultCode::RotorAngleInvalid => "rotor_angle_invalid",
            FaultCode::RotorAngleRate => "rotor_angle_rate",
            FaultCode::PhaseCurrentRange => "phase_current_range",
            FaultCode::BusVoltageRange => "bus_voltage_range",
            FaultCode::P1Range => "p1_range",
            FaultCode::P2Range => "p2_range",
            FaultCode::ElevatorAngleRange => "elevator_angle_range",
            FaultCode::ElevatorAngleRate => "elevator_angle_rate",
            FaultCode::PositionDisagreement => "position_disagreement",
            FaultCode::Overcurrent => "overcurrent",
            FaultCode::Overspeed => "overspeed",
            FaultCode::SetpointInvalid => "setpoint_invalid",
            FaultCode::ModeValveMismatch => "mode_valve_mismatch",
            FaultCode::PlantFlag => "plant_flag",
        }
    }

    /// The code with this number.
    pub fn from_code(code: u16) -> Option<Self> {
        if code == 0 {
            return Some(FaultCode::None);
        }
        FaultCode::CONDITIONS.into_iter().find(|c| c.code() == code)
    }

    /// The code with this name.
    pub fn from_name(name: &str) -> Option<Self> {
        if name == "none" {
            return Some(FaultCode::None);
        }
        FaultCode::CONDITIONS.into_iter().find(|c| c.name() == name)
    }

    fn index(self) -> Option<usize> {
        (self.code() as usize).checked_sub(1)
    }
}

/// What a violated condition leads to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Decision {
    /// Latch the fault and command the safe state.
    Trip,
    /// Count it, carry on.
    Report,
}

/// The commands a decision imposes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Action {
    pub drive_enable: bool,
    pub mode_valve_active: bool,
}

impl Decision {
    /// Trip: drive disabled, mode valve de-energised to damping (the EHA's fail-safe). Report: no change.
    pub const fn action(self) -> Action {
        match self {
            Decision::Trip => Action {
                drive_enable: false,
                mode_valve_active: false,
            },
            Decision::Report => Action {
                drive_enable: true,
                mode_valve_active: true,
            },
        }
    }
}

/// The default policy, as a table: every detected failure goes to the safe state, latched.
pub const DEFAULT_POLICY: [(FaultCode, Decision); CONDITION_COUNT] = [
    (FaultCode::StaleSample, Decision::Trip),
    (FaultCode::JackPositionRange, Decision::Trip),
    (FaultCode::JackPositionRate, Decision::Trip),
    (FaultCode::MotorSpeedRange, Decision::Trip),
    (FaultCode::MotorSpeedRate, Decision::Trip),
    (FaultCode::RotorAngleInvalid, Decision::Trip),
    (FaultCode::RotorAngleRate, Decision::Trip),
    (FaultCode::PhaseCurrentRange, Decision::Trip),
    (FaultCode::BusVoltageRange, Decision::Trip),
    (FaultCode::P1Range, Decision::Trip),
    (FaultCode::P2Range, Decision::Trip),
    (FaultCode::ElevatorAngleRange, Decision::Trip),
    (FaultCode::ElevatorAngleRate, Decision::Trip),
    (FaultCode::PositionDisagreement, Decision::Trip),
    (FaultCode::Overcurrent, Decision::Trip),
    (FaultCode::Overspeed, Decision::Trip),
    (FaultCode::SetpointInvalid, Decision::Trip),
    (FaultCode::ModeValveMismatch, Decision::Trip),
    (FaultCode::PlantFlag, Decision::Trip),
];

/// The decision for each condition.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Policy {
    decisions: [Decision; CONDITION_COUNT],
}

impl Default for Policy {
    fn default() -> Self {
        let mut decisions = [Decision::Trip; CONDITION_COUNT];
        for (code, d) in DEFAULT_POLICY {
            if let Some(i) = code.index() {
                decisions[i] = d;
            }
        }
        Self { decisions }
    }
}

impl Policy {
    /// The decision for `code` (`None` is never violated; it reports).
    pub fn decide(&self, code: FaultCode) -> Decision {
        code.index().map_or(Decision::Report, |i| self.decisions[i])
    }

    /// Changes the decision for `code` (ignored for `None`).
    pub fn set(&mut self, code: FaultCode, decision: Decision) {
        if let Some(i) = code.index() {
            self.decisions[i] = decision;
        }
    }

    /// The table, in code order.
    pub fn table(&self) -> [(FaultCode, Decision); CONDITION_COUNT] {
        let mut t = DEFAULT_POLICY;
        for (entry, code) in t.iter_mut().zip(FaultCode::CONDITIONS) {
            *entry = (code, self.decide(code));
        }
        t
    }
}

/// A closed interval of plausible values; a value outside it, or not finite, violates it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Band {
    pub min: f64,
    pub max: f64,
}

impl Band {
    pub const fn new(min: f64, max: f64) -> Self {
        Self { min, max }
    }

    pub fn contains(&self, v: f64) -> bool {
        v.is_finite() && v >= self.min && v <= self.max
    }
}

/// Thresholds of the monitors. Rates are in SI units per second and scaled by the time between the two
/// samples compared (skipped ticks widen the allowance).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MonitorConfig {
    /// Trip when the sample has not advanced (or is this many ticks older than the controller's tick) for
    /// this many consecutive ticks. Default 1 ms in ticks of the base period (10 at 10 kHz, 50 at 50 kHz),
    /// like the plant's watchdog.
    pub stale_ticks: u32,
    pub jack_position_m: Band,
    pub jack_rate_max_m_s: f64,
    pub motor_speed_rad_s: Band,
    pub motor_accel_max_rad_s2: f64,
    /// Largest accumulated mismatch between the resolver's angle increments and those the measured speed
    /// gives, rad (electrical). The mismatch is summed with a leak of time constant
    /// `rotor_angle_window_s`, so a stuck or jumping resolver (or a wrong speed) trips within a few ticks at
    /// speed, while uncorrelated rounding never adds up.
    pub rotor_angle_tolerance_rad: f64,
    /// Leak time constant of the accumulated angle mismatch, s.
    pub rotor_angle_window_s: f64,
    pub phase_current_a: Band,
    pub bus_voltage_v: Band,
    /// Chamber pressures (absolute), Pa.
    pub pressure_pa: Band,
    pub elevator_angle_rad: Band,
    pub elevator_rate_max_rad_s: f64,
    /// Largest |angle from the jack sensor - surface angle|, rad. `f64::INFINITY` disables the check.
    pub position_disagreement_max_rad: f64,
    /// Overcurrent threshold on |Idq|, A.
    pub overcurrent_a: f64,
    /// Overspeed threshold on |Omega|, rad/s.
    pub overspeed_rad_s: f64,
    /// Accepted elevator set points, rad.
    pub setpoint_rad: Band,
    /// Ticks the mode valve may read damping while commanded active (its switching time plus margin).
    pub mode_valve_mismatch_ticks: u32,
    /// Plant status flags that trip (0: none; the plant defines the bits).
    pub plant_flag_mask: u32,
    pub policy: Policy,
}

impl MonitorConfig {
    /// Thresholds derived from the nominal model (margins documented per field).
    pub fn for_nominal(n: &NominalModel) -> Self {
        let deg = crate::nominal::DEG;
        let omega_max = n.omega_max_rad_s();
        let rod_rate_max = omega_max / n.pump_rad_per_m(); // no-load rod speed at max speed, 0.136 m/s
        let surface_rate_max = rod_rate_max / n.lever_arm_m; // about 50 deg/s
        let ticks_per_s = 1e9 / n.base_period_ns as f64;
        Self {
            stale_ticks: rt_core::contract::interlock::scaled_ticks(10, n.base_period_ns) as u32,
            // Stroke plus 5 mm: beyond it the sensor is wrong.
            jack_position_m: Band::new(-n.jack_half_stroke_m - 0.005, n.jack_half_stroke_m + 0.005),
            // Three times the no-load rod speed.
            jack_rate_max_m_s: 3.0 * rod_rate_max,
            // The overspeed monitor acts first; the sensor's range is twice the maximum speed.
            motor_speed_rad_s: Band::new(-2.0 * omega_max, 2.0 * omega_max),
            // Twice the motor torque plus an equal pump torque driving the inertia.
            motor_accel_max_rad_s2: 4.0 * n.torque_max_nm / n.j_kg_m2,
            rotor_angle_tolerance_rad: 0.5,
            rotor_angle_window_s: 5e-3,
            // Current sensors: about 2.4 x the phase peak at the current limit.
            phase_current_a: Band::new(-500.0, 500.0),
            // Half to 1.3 x the nominal bus (the brake chopper holds it under 300 V).
            bus_voltage_v: Band::new(0.5 * n.e_bus_v, 1.3 * n.e_bus_v),
            // Below -1 bar gauge-equivalent or above 450 bar (relief full flow at 400 bar).
            pressure_pa: Band::new(-1e5, 450e5),
            // Travel plus 3 deg.
            elevator_angle_rad: Band::new(
                n.travel_min_rad - 3.0 * deg,
                n.travel_max_rad + 3.0 * deg,
            ),
            // Three times the maximum surface rate.
            elevator_rate_max_rad_s: 3.0 * surface_rate_max,
            // Static compliance at the worst load is under 1 deg; 3 deg is a broken link or sensor.
            position_disagreement_max_rad: 3.0 * deg,
            overcurrent_a: 1.25 * n.i_max_a,
            overspeed_rad_s: 1.15 * omega_max,
            setpoint_rad: Band::new(n.travel_min_rad, n.travel_max_rad),
            // 30 ms switching time + 20 ms.
            mode_valve_mismatch_ticks: (0.050 * ticks_per_s) as u32,
            // The inverter bridge tripped (shoot-through protection): the drive is lost, the surface is
            // no longer held; the EHA's answer is its fail-safe. (Bit 0 of the sensors' status flags,
            // `rt_core::contract::payloads::plant_flags::BRIDGE_TRIPPED`.)
            plant_flag_mask: 1,
            policy: Policy::default(),
        }
    }
}

/// A latched fault: its code and the controller tick at which it was detected (the trip tick).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Latched {
    pub code: FaultCode,
    pub tick: u64,
}

/// The monitors' answer for one sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Verdict {
    /// The sample is newer than the previous one (the loops may run on it).
    pub fresh: bool,
    /// The latched fault, if any (this tick's or an earlier one).
    pub latched: Option<Latched>,
}

/// `v` beyond `limit`, or not a number (a NaN never passes a check).
fn exceeds(v: f64, limit: f64) -> bool {
    v.is_nan() || v > limit
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Previous {
    tick: u64,
    x_jack_m: f64,
    omega_rad_s: f64,
    theta_e_rad: f64,
    elevator_rad: f64,
}

/// The monitors with their memory (previous sample, counters, latch).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Monitors {
    cfg: MonitorConfig,
    nominal: NominalModel,
    period_s: f64,
    prev: Option<Previous>,
    stale_count: u32,
    valve_count: u32,
    angle_mismatch_rad: f64,
    latched: Option<Latched>,
    reported: [u64; CONDITION_COUNT],
}

impl Monitors {
    pub fn new(cfg: &MonitorConfig, nominal: &NominalModel) -> Self {
        Self {
            cfg: *cfg,
            nominal: *nominal,
            period_s: nominal.base_period_s(),
            prev: None,
            stale_count: 0,
            valve_count: 0,
            angle_mismatch_rad: 0.0,
            latched: None,
            reported: [0; CONDITION_COUNT],
        }
    }

    pub fn config(&self) -> &MonitorConfig {
        &self.cfg
    }

    /// The latched fault.
    pub fn latched(&self) -> Option<Latched> {
        self.latched
    }

    /// How many times a condition with decision [`Decision::Report`] was seen.
    pub fn reported(&self, code: FaultCode) -> u64 {
        code.index().map_or(0, |i| self.reported[i])
    }

    /// A condition found outside [`Monitors::check`] (the controller's side counts the ticks that brought
    /// no sample at all: [`FaultCode::StaleSample`]), decided by the same policy: latched at `tick` when it
    /// trips and nothing is latched yet (true), counted when it only reports.
    pub fn latch(&mut self, code: FaultCode, tick: u64) -> bool {
        if self.latched.is_some() || code == FaultCode::None {
            return false;
        }
        match self.cfg.policy.decide(code) {
            Decision::Trip => {
                self.latched = Some(Latched { code, tick });
                true
            }
            Decision::Report => {
                if let Some(i) = code.index() {
                    self.reported[i] = self.reported[i].saturating_add(1);
                }
                false
            }
        }
    }

    /// Clears the latch and the memory (a reset): rate checks restart from the next sample.
    pub fn clear(&mut self) {
        self.prev = None;
        self.stale_count = 0;
        self.valve_count = 0;
        self.angle_mismatch_rad = 0.0;
        self.latched = None;
    }

    /// Checks one sample. `theta_e_rad` is the electrical angle the controller derived from the resolver,
    /// `idq_a` the measured |Idq|, `valve_commanded_active` the mode valve command in force.
    pub fn check(
        &mut self,
        tick_index: u64,
        s: &SensorInput,
        theta_e_rad: f64,
        idq_a: f64,
        valve_commanded_active: bool,
    ) -> Verdict {
        let fresh = self.prev.is_none_or(|p| s.tick > p.tick);
        if let Some(l) = self.latched {
            return Verdict {
                fresh,
                latched: Some(l),
            };
        }
        let c = &self.cfg;
        self.stale_count = if fresh {
            0
        } else {
            self.stale_count.saturating_add(1)
        };
        let too_old = tick_index.saturating_sub(s.tick) >= u64::from(c.stale_ticks);
        if fresh {
            let mismatch = valve_commanded_active && !s.mode_valve_active;
            self.valve_count = if mismatch {
                self.valve_count.saturating_add(1)
            } else {
                0
            };
        }

        // Rate checks against the previous fresh sample.
        let (mut jack_rate, mut speed_rate, mut angle_rate, mut elev_rate) =
            (false, false, false, false);
        if let (true, Some(p)) = (fresh, self.prev) {
            let dt = (s.tick - p.tick) as f64 * self.period_s;
            jack_rate = exceeds((s.x_jack_m - p.x_jack_m).abs(), c.jack_rate_max_m_s * dt);
            speed_rate = exceeds(
                (s.omega_motor_rad_s - p.omega_rad_s).abs(),
                c.motor_accel_max_rad_s2 * dt,
            );
            elev_rate = exceeds(
                (s.elevator_angle_rad - p.elevator_rad).abs(),
                c.elevator_rate_max_rad_s * dt,
            );
            let pp = f64::from(self.nominal.pole_pairs);
            // Only while the increment cannot be ambiguous (less than half a turn at the overspeed limit).
            if pp * c.overspeed_rad_s * dt < std::f64::consts::FRAC_PI_2 {
                let expected = pp * 0.5 * (s.omega_motor_rad_s + p.omega_rad_s) * dt;
                let moved = wrap_pi(theta_e_rad - p.theta_e_rad);
                let keep = (1.0 - dt / c.rotor_angle_window_s).max(0.0);
                self.angle_mismatch_rad =
                    self.angle_mismatch_rad * keep + wrap_pi(moved - expected);
                angle_rate = exceeds(self.angle_mismatch_rad.abs(), c.rotor_angle_tolerance_rad);
            } else {
                self.angle_mismatch_rad = 0.0;
            }
        }
        let disagreement = {
            let from_jack = self.nominal.elevator_angle_rad(s.x_jack_m);
            exceeds(
                (from_jack - s.elevator_angle_rad).abs(),
                c.position_disagreement_max_rad,
            )
        };

        let table: [(FaultCode, bool); CONDITION_COUNT] = [
            (
                FaultCode::StaleSample,
                self.stale_count >= c.stale_ticks || too_old,
            ),
            (
                FaultCode::JackPositionRange,
                !c.jack_position_m.contains(s.x_jack_m),
            ),
            (FaultCode::JackPositionRate, jack_rate),
            (
                FaultCode::MotorSpeedRange,
                !c.motor_speed_rad_s.contains(s.omega_motor_rad_s),
            ),
            (FaultCode::MotorSpeedRate, speed_rate),
            (FaultCode::RotorAngleInvalid, !theta_e_rad.is_finite()),
            (FaultCode::RotorAngleRate, angle_rate),
            (
                FaultCode::PhaseCurrentRange,
                !(c.phase_current_a.contains(s.i_a_a) && c.phase_current_a.contains(s.i_b_a)),
            ),
            (
                FaultCode::BusVoltageRange,
                !c.bus_voltage_v.contains(s.e_bus_v),
            ),
            (FaultCode::P1Range, !c.pressure_pa.contains(s.p1_pa)),
            (FaultCode::P2Range, !c.pressure_pa.contains(s.p2_pa)),
            (
                FaultCode::ElevatorAngleRange,
                !c.elevator_angle_rad.contains(s.elevator_angle_rad),
            ),
            (FaultCode::ElevatorAngleRate, elev_rate),
            (FaultCode::PositionDisagreement, disagreement),
            (FaultCode::Overcurrent, exceeds(idq_a, c.overcurrent_a)),
            (
                FaultCode::Overspeed,
                exceeds(s.omega_motor_rad_s.abs(), c.overspeed_rad_s),
            ),
            (
                FaultCode::SetpointInvalid,
                !c.setpoint_rad.contains(s.setpoint_elevator_rad),
            ),
            (
                FaultCode::ModeValveMismatch,
                self.valve_count > c.mode_valve_mismatch_ticks,
            ),
            (
                FaultCode::PlantFlag,
                s.status_flags & c.plant_flag_mask != 0,
            ),
        ];
        for (code, violated) in table {
            if !violated {
                continue;
            }
            match c.policy.decide(code) {
                Decision::Trip => {
                    self.latched = Some(Latched {
                        code,
                        tick: tick_index,
                    });
                    break;
                }
                Decision::Report => {
                    if let Some(i) = code.index() {
                        self.reported[i] = self.reported[i].saturating_add(1);
                    }
                }
            }
        }
        if fresh {
            self.prev = Some(Previous {
                tick: s.tick,
                x_jack_m: s.x_jack_m,
                omega_rad_s: s.omega_motor_rad_s,
                theta_e_rad,
                elevator_rad: s.elevator_angle_rad,
            });
        }
        Verdict {
            fresh,
            latched: self.latched,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nominal::DEG;

    fn healthy(tick: u64) -> SensorInput {
        let n = NominalModel::default();
        let omega = 100.0;
        SensorInput {
            tick,
            x_jack_m: n.jack_position_m(4.0 * DEG),
            omega_motor_rad_s: omega,
            rotor_angle_rad: wrap_pi(4.0 * omega * tick as f64 * 1e-4),
            i_a_a: 10.0,
            i_b_a: -5.0,
            e_bus_v: 270.0,
            p1_pa: 30e5,
            p2_pa: 10e5,
            elevator_angle_rad: 4.0 * DEG,
            mode_valve_active: true,
            status_flags: 0,
            setpoint_elevator_rad: 4.0 * DEG,
        }
    }

    fn monitors() -> Monitors {
        let n = NominalModel::default();
        let mut cfg = MonitorConfig::for_nominal(&n);
        cfg.plant_flag_mask = 0b100;
        Monitors::new(&cfg, &n)
    }

    fn run(m: &mut Monitors, k: u64, s: &SensorInput, idq: f64) -> Verdict {
        m.check(k, s, s.rotor_angle_rad, idq, true)
    }

    /// A sequence of samples, healthy except from tick 5 where `corrupt` applies; `idq` from tick 5.
    fn trips_on(code: FaultCode, corrupt: impl Fn(&mut SensorInput, u64), idq: f64) {
        let mut m = monitors();
        for k in 0..5 {
            let v = run(&mut m, k, &healthy(k), 14.0);
            assert_eq!(
                v.latched, None,
                "{code:?} tripped early at {k}: {:?}",
                v.latched
            );
        }
        let mut tripped_at = None;
        for k in 5..1000 {
            let mut s = healthy(k);
            corrupt(&mut s, k);
            let v = run(&mut m, k, &s, idq);
            if let Some(l) = v.latched {
                tripped_at.get_or_insert(l);
                assert_eq!(l.code, code, "wrong code at {k}");
            }
        }
        let l = tripped_at.unwrap_or_else(|| panic!("{code:?} never tripped"));
        // Latched: a healthy sample afterwards keeps it.
        let v = run(&mut m, 2000, &healthy(2000), 14.0);
        assert_eq!(v.latched, Some(l));
        assert_eq!(l.code.name(), code.name());
    }

    #[test]
    fn healthy_samples_do_not_trip() {
        let mut m = monitors();
        for k in 0..20_000 {
            let v = run(&mut m, k, &healthy(k), 14.0);
            assert!(v.fresh);
            assert_eq!(v.latched, None, "at {k}");
        }
    }

    #[test]
    fn each_condition_trips_and_latches() {
        use FaultCode as F;
        trips_on(F::JackPositionRange, |s, _| s.x_jack_m = 0.09, 14.0);
        trips_on(F::JackPositionRange, |s, _| s.x_jack_m = f64::NAN, 14.0);
        trips_on(
            F::JackPositionRate,
            |s, k| s.x_jack_m += if k % 2 == 0 { 1e-3 } else { 0.0 },
            14.0,
        );
        trips_on(
            F::MotorSpeedRange,
            |s, _| s.omega_motor_rad_s = f64::INFINITY,
            14.0,
        );
        trips_on(
            F::MotorSpeedRate,
            |s, k| s.omega_motor_rad_s += if k % 2 == 0 { 40.0 } else { 0.0 },
            14.0,
        );
        trips_on(
            F::RotorAngleInvalid,
            |s, _| s.rotor_angle_rad = f64::NAN,
            14.0,
        );
        trips_on(F::RotorAngleRate, |s, _| s.rotor_angle_rad = 1.0, 14.0); // stuck resolver at speed
        trips_on(F::PhaseCurrentRange, |s, _| s.i_b_a = 900.0, 14.0);
        trips_on(F::BusVoltageRange, |s, _| s.e_bus_v = 100.0, 14.0);
        trips_on(F::P1Range, |s, _| s.p1_pa = 500e5, 14.0);
        trips_on(F::P2Range, |s, _| s.p2_pa = -3e5, 14.0);
        trips_on(
            F::ElevatorAngleRange,
            |s, _| s.elevator_angle_rad = 40.0 * DEG,
            14.0,
        );
        trips_on(
            F::ElevatorAngleRate,
            |s, k| s.elevator_angle_rad += if k % 2 == 0 { 0.1 * DEG } else { 0.0 },
            14.0,
        );
        // The surface drifts away from the jack at a plausible 100 deg/s.
        trips_on(
            F::PositionDisagreement,
            |s, k| s.elevator_angle_rad += (k - 4) as f64 * 0.01 * DEG,
            14.0,
        );
        trips_on(F::Overcurrent, |_, _| (), 300.0);
        // Overspeed: a plausible ramp (2 rad/s per tick) from 100 rad/s, resolver consistent with it.
        trips_on(
            F::Overspeed,
            |s, k| {
                let n = (k - 5) as f64;
                s.omega_motor_rad_s = 100.0 + 2.0 * n;
                s.rotor_angle_rad = wrap_pi(4e-4 * (100.0 * k as f64 + n * n));
            },
            14.0,
        );
        trips_on(
            F::SetpointInvalid,
            |s, _| s.setpoint_elevator_rad = f64::NAN,
            14.0,
        );
        trips_on(
            F::SetpointInvalid,
            |s, _| s.setpoint_elevator_rad = 35.0 * DEG,
            14.0,
        );
        trips_on(
            F::ModeValveMismatch,
            |s, _| s.mode_valve_active = false,
            14.0,
        );
        trips_on(F::PlantFlag, |s, _| s.status_flags = 0b101, 14.0);
        trips_on(F::StaleSample, |s, _| s.tick = 4, 14.0);
    }

    #[test]
    fn the_jump_in_overspeed_is_not_taken_for_a_rate_fault_when_gradual() {
        // Sanity of the thresholds: a speed ramp at the largest plausible acceleration passes.
        let mut m = monitors();
        let mut theta = 0.0;
        let mut omega: f64 = 0.0;
        for k in 0..400 {
            let mut s = healthy(k);
            let omega_next = omega + 2.4e4 * 1e-4;
            theta += 4.0 * 0.5 * (omega + omega_next) * 1e-4;
            omega = omega_next;
            s.omega_motor_rad_s = omega;
            s.rotor_angle_rad = wrap_pi(theta);
            assert_eq!(run(&mut m, k, &s, 14.0).latched, None, "at {k}");
        }
    }

    #[test]
    fn stale_trips_after_exactly_n_ticks_and_holds_before() {
        let mut m = monitors();
        run(&mut m, 0, &healthy(0), 14.0);
        let s = healthy(0);
        for k in 1..10 {
            let v = run(&mut m, k, &s, 14.0);
            assert!(!v.fresh);
            assert_eq!(v.latched, None, "at {k}");
        }
        let v = run(&mut m, 10, &s, 14.0);
        assert_eq!(
            v.latched.map(|l| (l.code, l.tick)),
            Some((FaultCode::StaleSample, 10))
        );
    }

    #[test]
    fn skipped_ticks_widen_the_rate_allowance() {
        let mut m = monitors();
        let mut s = healthy(0);
        run(&mut m, 0, &s, 14.0);
        // 8 ticks later, the jack moved 8 ticks' worth at 0.3 m/s: plausible.
        s = SensorInput {
            tick: 8,
            x_jack_m: s.x_jack_m + 0.3 * 8e-4,
            rotor_angle_rad: healthy(8).rotor_angle_rad,
            ..s
        };
        assert_eq!(run(&mut m, 8, &s, 14.0).latched, None);
    }

    #[test]
    fn policy_is_a_table_and_report_does_not_latch() {
        let p = Policy::default();
        let t = p.table();
        assert_eq!(t.len(), FaultCode::CONDITIONS.len());
        for ((code, d), c) in t.iter().zip(FaultCode::CONDITIONS) {
            assert_eq!(*code, c);
            assert_eq!(*d, Decision::Trip);
            assert_eq!(
                d.action(),
                Action {
                    drive_enable: false,
                    mode_valve_active: false
                }
            );
        }
        let n = NominalModel::default();
        let mut cfg = MonitorConfig::for_nominal(&n);
        cfg.policy.set(FaultCode::Overcurrent, Decision::Report);
        let mut m = Monitors::new(&cfg, &n);
        for k in 0..10 {
            assert_eq!(run(&mut m, k, &healthy(k), 300.0).latched, None);
        }
        assert_eq!(m.reported(FaultCode::Overcurrent), 10);
        assert_eq!(
            Decision::Report.action(),
            Action {
                drive_enable: true,
                mode_valve_active: true
            }
        );
    }

    #[test]
    fn codes_and_names_are_stable_and_unique() {
        let names: Vec<&str> = FaultCode::CONDITIONS.iter().map(|c| c.name()).collect();
        let mut sorted = names.clone();
        sorted.sort();
        sorted.dedup();
        assert_eq!(sorted.len(), CONDITION_COUNT);
        for (i, c) in FaultCode::CONDITIONS.iter().enumerate() {
            assert_eq!(c.code() as usize, i + 1);
            assert_eq!(FaultCode::from_code(c.code()), Some(*c));
            assert_eq!(FaultCode::from_name(c.name()), Some(*c));
        }
        assert_eq!(FaultCode::from_code(0), Some(FaultCode::None));
        assert_eq!(FaultCode::from_code(999), None);
        assert_eq!(FaultCode::Overspeed.name(), "overspeed");
        assert_eq!(FaultCode::Overspeed.code(), 16);
        assert_eq!(FaultCode::StaleSample.code(), 1);
    }

    #[test]
    fn clear_unlatches() {
        let mut m = monitors();
        run(&mut m, 0, &healthy(0), 300.0);
        assert!(m.latched().is_some());
        m.clear();
        assert_eq!(run(&mut m, 1, &healthy(1), 14.0).latched, None);
    }
}
