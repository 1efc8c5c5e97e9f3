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
use rt_core::contract::interlock::{
    DEFAULT_DISAGREEMENT_MAX_DEG, DEFAULT_FLOW_GAP_MAX_M3_S, DEFAULT_FLOW_LEAK_FACTOR_MAX,
};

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
    /// The surface angle the jack sensor predicts (through the lever kinematics, less the static deflection
    /// of the linkage and anchorage under the measured pressure difference) and the surface-angle sensor
    /// disagree: a disconnection, or one of the two sensors failed (a drift or a bias).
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
    /// The high-pressure chamber's volume balance does not close: the pump delivers more than the jack's
    /// motion, the oil's compression and the nominal leakages take (a relief valve stuck open, a burst
    /// leak).
    HydraulicFlow = 20,
}

/// Number of fault conditions (codes other than `None`).
pub const CONDITION_COUNT: usize = 20;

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
        FaultCode::HydraulicFlow,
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
            FaultCode::HydraulicFlow => "hydraulic_flow",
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
    (FaultCode::HydraulicFlow, Decision::Trip),
];

/// One row of the controller's decision table as documentation: the code, its threshold and reason in
/// words, and the catalogue's fault kinds it is the first to detect (docs/FAULTS.md "Who detects what" is
/// rendered from it: [`monitor_table_markdown`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MonitorDoc {
    pub code: FaultCode,
    pub threshold: &'static str,
    pub reason: &'static str,
    /// Fault kinds (plant and process) this monitor detects in the catalogue campaign.
    pub covers: &'static [&'static str],
}

/// The controller's decision table, one row per code, in code order (every code trips by default).
pub const MONITOR_TABLE: [MonitorDoc; CONDITION_COUNT] = [
    MonitorDoc {
        code: FaultCode::StaleSample,
        threshold: "`interlock.stale_sample_ticks` (10 at 10 kHz, 1 ms) without a fresh sample",
        reason: "a silent or stopped plant: the loops would run on an old state",
        covers: &["plant_kill", "sample_loss"],
    },
    MonitorDoc {
        code: FaultCode::JackPositionRange,
        threshold: "half stroke + 5 mm",
        reason: "beyond the stroke the sensor is wrong",
        covers: &["position_sensor_loss"],
    },
    MonitorDoc {
        code: FaultCode::JackPositionRate,
        threshold: "3 x the no-load rod speed (0.41 m/s)",
        reason: "a jump the pump cannot drive",
        covers: &["position_sensor_bias", "position_sensor_noise", "disconnection"],
    },
    MonitorDoc {
        code: FaultCode::MotorSpeedRange,
        threshold: "+-2 x the maximum speed",
        reason: "the speed sensor's range",
        covers: &["resolver_fault"],
    },
    MonitorDoc {
        code: FaultCode::MotorSpeedRate,
        threshold: "4 x the maximum torque / J",
        reason: "an acceleration no torque explains",
        covers: &[],
    },
    MonitorDoc {
        code: FaultCode::RotorAngleInvalid,
        threshold: "not finite",
        reason: "no angle, no field orientation",
        covers: &[],
    },
    MonitorDoc {
        code: FaultCode::RotorAngleRate,
        threshold: "0.5 rad (electrical) of accumulated mismatch, 5 ms leak",
        reason: "resolver increments the measured speed does not explain",
        covers: &[],
    },
    MonitorDoc {
        code: FaultCode::PhaseCurrentRange,
        threshold: "+-500 A",
        reason: "the current sensors' range",
        covers: &[],
    },
    MonitorDoc {
        code: FaultCode::BusVoltageRange,
        threshold: "0.5 to 1.3 x the nominal bus",
        reason: "the drive cannot hold torque below, the chopper failed above",
        covers: &["dc_bus_loss"],
    },
    MonitorDoc {
        code: FaultCode::P1Range,
        threshold: "-1 bar to 450 bar absolute",
        reason: "beyond the relief's full flow the sensor is wrong",
        covers: &[],
    },
    MonitorDoc {
        code: FaultCode::P2Range,
        threshold: "-1 bar to 450 bar absolute",
        reason: "beyond the relief's full flow the sensor is wrong",
        covers: &[],
    },
    MonitorDoc {
        code: FaultCode::ElevatorAngleRange,
        threshold: "the travel +- 3 deg",
        reason: "beyond the stops the sensor is wrong",
        covers: &[],
    },
    MonitorDoc {
        code: FaultCode::ElevatorAngleRate,
        threshold: "3 x the maximum surface rate",
        reason: "a jump the surface cannot make",
        covers: &[],
    },
    MonitorDoc {
        code: FaultCode::PositionDisagreement,
        threshold: "`interlock.position_disagreement_max_deg` (0.2 deg) between the surface sensor and the jack sensor through the kinematics less A dp / k_s",
        reason: "a drifting, biased or stuck jack sensor (once the surface has moved 0.2 deg from it), or a broken link: two sensors cannot vote, so the EHA goes to its fail-safe (damping)",
        covers: &["position_sensor_drift", "position_sensor_stuck"],
    },
    MonitorDoc {
        code: FaultCode::Overcurrent,
        threshold: "1.25 x the current limit on |Idq|",
        reason: "the current loop lost control of the current",
        covers: &["motor_phase_to_phase_short"],
    },
    MonitorDoc {
        code: FaultCode::Overspeed,
        threshold: "1.15 x the maximum speed",
        reason: "the speed loop lost control of the speed",
        covers: &[],
    },
    MonitorDoc {
        code: FaultCode::SetpointInvalid,
        threshold: "not finite, or outside the travel",
        reason: "loss of command",
        covers: &["loss_of_command"],
    },
    MonitorDoc {
        code: FaultCode::ModeValveMismatch,
        threshold: "damping read for 50 ms while commanded active (30 ms travel + 20 ms)",
        reason: "the valve does not follow its command",
        covers: &["mode_valve_stuck_damping"],
    },
    MonitorDoc {
        code: FaultCode::PlantFlag,
        threshold: "status flag BRIDGE_TRIPPED",
        reason: "the inverter's own protection tripped: the drive is lost",
        covers: &["inverter_shoot_through"],
    },
    MonitorDoc {
        code: FaultCode::HydraulicFlow,
        threshold: "low-passed (10 ms) HP-chamber volume-balance residual above `interlock.flow_gap_max_m3_s` (3e-5 m3/s) + `interlock.flow_leak_factor_max` (20) x G_nom x abs(dp); inhibited with the mode valve not fully active, above 0.9 x the relief crack, within 1 mm of an end stop, and for 50 ms after start, a latch, a reset or a gap of `stale_sample_ticks` between fresh samples",
        reason: "oil leaves the high-pressure chamber that neither the motion, the compression nor the nominal leakages take: a relief valve stuck open or cracking below the working pressure, a check valve stuck open, a burst leak",
        covers: &[
            "relief_valve_stuck_open",
            "check_valve_stuck_open",
            "relief_valve_low_crack",
        ],
    },
];

/// The catalogue's fault kinds no controller monitor is expected to catch, and why: tolerated by design
/// (the loops absorb them within the catalogue's bound) or caught by another layer.
pub const NOT_MONITORED: &[(&str, &str)] = &[
    (
        "motor_phase_open",
        "tolerated by design: the remaining phases hold the surface",
    ),
    (
        "motor_inter_turn_short",
        "tolerated by design at the catalogue's magnitude",
    ),
    (
        "inverter_switch_open",
        "tolerated by design: the remaining legs hold the surface",
    ),
    (
        "dc_bus_sag",
        "tolerated by design: the drive holds torque at the lower bus",
    ),
    (
        "brake_chopper_failed",
        "tolerated by design: harmless unless the motor regenerates hard",
    ),
    (
        "current_sensor_offset",
        "tolerated by design: the current loop integrates it out",
    ),
    (
        "current_sensor_gain",
        "tolerated by design: the speed loop absorbs the torque error",
    ),
    (
        "resolver_angle_offset",
        "tolerated by design at the catalogue's magnitude: a torque loss",
    ),
    (
        "pump_leakage_growth",
        "tolerated by design: the pump makes it up (under the flow threshold)",
    ),
    (
        "jack_seal_wear",
        "tolerated by design: the pump makes it up (under the flow threshold)",
    ),
    (
        "accumulator_gas_loss",
        "tolerated by design: the low side stays fed",
    ),
    (
        "accumulator_external_leak",
        "tolerated by design within a run",
    ),
    (
        "check_valve_stuck_closed",
        "tolerated by design: the other side's valve feeds the circuit",
    ),
    (
        "mode_valve_stuck_active",
        "tolerated by design: it matters only at the next trip",
    ),
    (
        "mechanical_jam",
        "tolerated by design while holding: the surface is held where it was",
    ),
    (
        "gust",
        "tolerated by design: a disturbance the loops reject",
    ),
    ("controller_kill", "the plant layer: command watchdog"),
    ("controller_hang", "the plant layer: command watchdog"),
    ("supervisor_kill", "the plant layer: supervisor watch"),
    ("overrun_storm", "the supervisor layer: overrun policy"),
    ("sample_delay", "the plant layer: command watchdog"),
];

/// [`MONITOR_TABLE`] as the Markdown table docs/FAULTS.md shows ("Who detects what").
pub fn monitor_table_markdown() -> String {
    let mut out =
        String::from("| code | name | threshold | reason | detects |\n|---|---|---|---|---|\n");
    for m in MONITOR_TABLE {
        let covers: Vec<String> = m.covers.iter().map(|k| format!("`{k}`")).collect();
        let covers = if covers.is_empty() {
            "-".to_string()
        } else {
            covers.join(", ")
        };
        out.push_str(&format!(
            "| {} | `{}` | {} | {} | {} |\n",
            m.code.code(),
            m.code.name(),
            m.threshold,
            m.reason,
            covers
        ));
    }
    out
}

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

    /// Every condition only reported: counted, no command change, no latch (a monitors-off run).
    pub fn report_all() -> Self {
        Self {
            decisions: [Decision::Report; CONDITION_COUNT],
        }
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
    /// Largest |compliance-compensated angle from the jack sensor - surface angle|, rad
    /// ([`NominalModel::compliant_elevator_angle_rad`]). `f64::INFINITY` disables the check.
    pub position_disagreement_max_rad: f64,
    /// Hydraulic flow plausibility: the low-passed residual of the high-pressure chamber's volume balance
    /// trips beyond `flow_gap_max_m3_s + flow_leak_factor_max x G_nom x |dp|` (G_nom: the nominal total
    /// leakage conductance), m3/s. `f64::INFINITY` disables the check.
    pub flow_gap_max_m3_s: f64,
    /// See `flow_gap_max_m3_s`: the leakage conductance allowed above nominal, in multiples of G_nom.
    pub flow_leak_factor_max: f64,
    /// Time constant of the residual's first-order low-pass, s.
    pub flow_filter_s: f64,
    /// Fresh samples the flow check waits after an inhibit (the mode valve not fully active, near the
    /// relief's crack or an end stop, start-up, a latch or a reset, `stale_ticks` or more between two fresh
    /// samples). A sample that did not advance is not checked; the next fresh one balances the gap.
    pub flow_inhibit_ticks: u32,
    /// The flow check is inhibited with the jack this close to an end stop, m.
    pub flow_end_stop_margin_m: f64,
    /// The flow check is inhibited above this fraction of the relief's crack pressure.
    pub flow_relief_fraction: f64,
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
            // docs/FAULTS.md "How each threshold was set": twice the largest compensated residual of the
            // nominal tuning campaign, and a floor.
            position_disagreement_max_rad: DEFAULT_DISAGREEMENT_MAX_DEG * deg,
            flow_gap_max_m3_s: DEFAULT_FLOW_GAP_MAX_M3_S,
            flow_leak_factor_max: DEFAULT_FLOW_LEAK_FACTOR_MAX,
            // 10 ms: the oil column's mode (about 1.4 kHz) and the differencing noise filtered out.
            flow_filter_s: 0.010,
            // 50 ms: the valve's 30 ms travel, then the filter's settling (5 time constants).
            flow_inhibit_ticks: (0.050 * ticks_per_s) as u32,
            flow_end_stop_margin_m: 0.001,
            flow_relief_fraction: 0.9,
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

/// The largest residuals the cross-checks saw over the ticks they checked (not counting inhibited ones).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Peaks {
    /// Max |compensated angle from the jack - surface angle|, rad.
    pub disagreement_rad: f64,
    /// Max |low-passed flow residual| of the high-pressure chamber, m3/s.
    pub flow_residual_m3_s: f64,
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
    p1_pa: f64,
    p2_pa: f64,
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
    /// Low-passed flow residual, m3/s, and the fresh samples left before the flow check resumes.
    flow_filtered_m3_s: f64,
    flow_hold: u32,
    peaks: Peaks,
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
            flow_filtered_m3_s: 0.0,
            flow_hold: cfg.flow_inhibit_ticks,
            peaks: Peaks::default(),
            latched: None,
            reported: [0; CONDITION_COUNT],
        }
    }

    /// Replaces the policy (the thresholds and memory stay).
    pub fn set_policy(&mut self, policy: Policy) {
        self.cfg.policy = policy;
    }

    /// The largest residuals seen so far.
    pub fn peaks(&self) -> Peaks {
        self.peaks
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
        self.flow_filtered_m3_s = 0.0;
        self.flow_hold = self.cfg.flow_inhibit_ticks;
        self.latched = None;
    }

    /// The high-pressure chamber's unexplained outflow between the previous fresh sample `p` and `s`, m3/s
    /// (positive: more oil leaves than the model's leakages take). Chamber 1 is the high side when
    /// dp = p1 - p2 >= 0: `D omega / 2 pi - (G_int + G_cp) dp - G_ext (p1 - p_acc) - A xdot - V1 / beta
    /// p1dot`; chamber 2 mirrors it. The high side's check valve is shut, so the low side's make-up flow,
    /// which the controller cannot see, stays out of it.
    fn flow_residual_m3_s(&self, p: &Previous, s: &SensorInput, dt: f64) -> f64 {
        let n = &self.nominal;
        let q_geo = n.pump_displacement_m3_per_rev * 0.5 * (s.omega_motor_rad_s + p.omega_rad_s)
            / std::f64::consts::TAU;
        let x = 0.5 * (s.x_jack_m + p.x_jack_m);
        let v = (s.x_jack_m - p.x_jack_m) / dt;
        let dp = 0.5 * ((s.p1_pa - s.p2_pa) + (p.p1_pa - p.p2_pa));
        let (v1, v2) = n.chamber_volumes_m3(x);
        let g_cross = n.pump_internal_leak_m3_per_s_pa + n.jack_cross_leak_m3_per_s_pa;
        let g_ext = n.pump_external_leak_m3_per_s_pa;
        let a = n.jack_area_m2;
        if dp >= 0.0 {
            let p1 = 0.5 * (s.p1_pa + p.p1_pa);
            q_geo
                - g_cross * dp
                - g_ext * (p1 - n.accumulator_abs_pa)
                - a * v
                - v1 / n.bulk_modulus_pa * (s.p1_pa - p.p1_pa) / dt
        } else {
            let p2 = 0.5 * (s.p2_pa + p.p2_pa);
            -q_geo + g_cross * dp - g_ext * (p2 - n.accumulator_abs_pa) + a * v
                - v2 / n.bulk_modulus_pa * (s.p2_pa - p.p2_pa) / dt
        }
    }

    /// Updates the flow residual's filter with a fresh sample and answers whether it trips (false while
    /// inhibited).
    fn flow_check(
        &mut self,
        p: Option<Previous>,
        s: &SensorInput,
        dt: f64,
        valve_commanded_active: bool,
    ) -> bool {
        let c = &self.cfg;
        let n = &self.nominal;
        let dp = s.p1_pa - s.p2_pa;
        let p_high = s.p1_pa.max(s.p2_pa);
        // Written so that a NaN reading inhibits (every comparison with it is false).
        let checkable = valve_commanded_active
            && s.mode_valve_position >= 0.99
            && dp.abs() <= c.flow_relief_fraction * n.relief_crack_pa
            && s.x_jack_m.abs() <= n.jack_half_stroke_m - c.flow_end_stop_margin_m
            && p_high >= n.accumulator_abs_pa;
        let Some(p) = p.filter(|_| checkable) else {
            self.flow_filtered_m3_s = 0.0;
            self.flow_hold = c.flow_inhibit_ticks;
            return false;
        };
        let r = self.flow_residual_m3_s(&p, s, dt);
        let alpha = dt / (c.flow_filter_s + dt);
        self.flow_filtered_m3_s += alpha * (r - self.flow_filtered_m3_s);
        if self.flow_hold > 0 {
            self.flow_hold -= 1;
            return false;
        }
        let f = self.flow_filtered_m3_s.abs();
        self.peaks.flow_residual_m3_s = self.peaks.flow_residual_m3_s.max(f);
        exceeds(
            f,
            c.flow_gap_max_m3_s + c.flow_leak_factor_max * n.total_leak_m3_per_s_pa() * dp.abs(),
        )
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
        let mut flow = false;
        // A sample that did not advance is not checked (nothing new to balance); the next fresh one
        // balances the whole gap, unless the gap reached the stale-sample count: then the check restarts.
        if fresh {
            let gap = self.prev.map_or(u64::MAX, |p| s.tick - p.tick);
            let prev = self.prev.filter(|_| gap < u64::from(self.cfg.stale_ticks));
            let dt = gap.min(u64::from(self.cfg.stale_ticks)) as f64 * self.period_s;
            flow = self.flow_check(prev, s, dt, valve_commanded_active);
        }
        let c = &self.cfg;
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
            let from_jack = self
                .nominal
                .compliant_elevator_angle_rad(s.x_jack_m, s.p1_pa - s.p2_pa);
            let e = (from_jack - s.elevator_angle_rad).abs();
            if e.is_finite() {
                self.peaks.disagreement_rad = self.peaks.disagreement_rad.max(e);
            }
            exceeds(e, c.position_disagreement_max_rad)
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
            (FaultCode::HydraulicFlow, flow),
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
                p1_pa: s.p1_pa,
                p2_pa: s.p2_pa,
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
            mode_valve_position: 1.0,
            status_flags: 0,
            setpoint_elevator_rad: 4.0 * DEG,
        }
    }

    fn monitors() -> Monitors {
        let n = NominalModel::default();
        let mut cfg = MonitorConfig::for_nominal(&n);
        cfg.plant_flag_mask = 0b100;
        // The healthy samples spin the pump with no flow to take it: the flow check has its own tests.
        cfg.flow_gap_max_m3_s = f64::INFINITY;
        Monitors::new(&cfg, &n)
    }

    /// A hydraulically consistent sample at tick k: the jack at `v` m/s from 4 deg, chamber 1 high at
    /// `dp(k)` (chamber 2 at the accumulator), the pump speed that delivers the motion, the compression and
    /// the nominal leakages plus `extra_m3_s`; the surface where the compliance puts it.
    fn hydraulic(k: u64, v: f64, dp: impl Fn(u64) -> f64, extra_m3_s: f64) -> SensorInput {
        let n = NominalModel::default();
        let t = 1e-4;
        let x0 = n.jack_position_m(4.0 * DEG);
        let x = x0 + v * k as f64 * t;
        let p2 = n.accumulator_abs_pa;
        let p1 = p2 + dp(k);
        let dp1 = (dp(k) - dp(k.saturating_sub(1))) / t;
        let (v1, _) = n.chamber_volumes_m3(x);
        let g = n.pump_internal_leak_m3_per_s_pa + n.jack_cross_leak_m3_per_s_pa;
        let q = n.jack_area_m2 * v
            + v1 / n.bulk_modulus_pa * dp1
            + g * dp(k)
            + n.pump_external_leak_m3_per_s_pa * (p1 - n.accumulator_abs_pa)
            + extra_m3_s;
        let omega = q * std::f64::consts::TAU / n.pump_displacement_m3_per_rev;
        let theta = n.compliant_elevator_angle_rad(x, p1 - p2);
        SensorInput {
            x_jack_m: x,
            omega_motor_rad_s: omega,
            p1_pa: p1,
            p2_pa: p2,
            elevator_angle_rad: theta,
            setpoint_elevator_rad: theta,
            rotor_angle_rad: 0.0,
            ..healthy(k)
        }
    }

    /// Runs `n` ticks of `sample(k)` through the default monitors (rotor angle check off: the speed
    /// varies) and answers the first latch.
    fn first_latch(n: u64, sample: impl Fn(u64) -> SensorInput) -> Option<Latched> {
        let nm = NominalModel::default();
        let mut cfg = MonitorConfig::for_nominal(&nm);
        cfg.rotor_angle_tolerance_rad = f64::INFINITY;
        let mut m = Monitors::new(&cfg, &nm);
        (0..n).find_map(|k| run(&mut m, k, &sample(k), 14.0).latched)
    }

    #[test]
    fn flow_check_passes_a_consistent_slew_and_load_step() {
        // A 0.1 m/s slew under 40 bar.
        assert_eq!(
            first_latch(5000, |k| hydraulic(k, 0.1, |_| 40e5, 0.0)),
            None
        );
        // A load step while holding: 40 to 300 bar, a raised cosine over 100 ms.
        let ramp = |k: u64| {
            let u = (k.saturating_sub(1000) as f64 / 1000.0).min(1.0);
            40e5 + 130e5 * (1.0 - (std::f64::consts::PI * u).cos())
        };
        assert_eq!(first_latch(5000, |k| hydraulic(k, 0.0, ramp, 0.0)), None);
        // Mirrored: chamber 2 high, retracting.
        let mirrored = |k: u64| {
            let mut s = hydraulic(k, -0.05, |_| 40e5, 0.0);
            std::mem::swap(&mut s.p1_pa, &mut s.p2_pa);
            s.omega_motor_rad_s = -s.omega_motor_rad_s;
            s.elevator_angle_rad =
                NominalModel::default().compliant_elevator_angle_rad(s.x_jack_m, s.p1_pa - s.p2_pa);
            s
        };
        // The mirrored flow balance: chamber 2 gets -A v = 0.05 A, the pump turns backwards.
        let nm = NominalModel::default();
        let mut cfg = MonitorConfig::for_nominal(&nm);
        cfg.rotor_angle_tolerance_rad = f64::INFINITY;
        let mut m = Monitors::new(&cfg, &nm);
        for k in 0..5000 {
            let mut s = mirrored(k);
            // hydraulic() delivered A v + leaks with v < 0; the mirror needs |A v| + leaks.
            let g = nm.total_leak_m3_per_s_pa() * 40e5;
            s.omega_motor_rad_s = -(nm.jack_area_m2 * 0.05 + g) * std::f64::consts::TAU
                / nm.pump_displacement_m3_per_rev;
            assert_eq!(run(&mut m, k, &s, 14.0).latched, None, "at {k}");
        }
        assert!(m.peaks().flow_residual_m3_s < 1e-6, "{:?}", m.peaks());
    }

    #[test]
    fn flow_check_trips_on_a_stuck_open_relief_and_is_inhibited_in_damping() {
        // 40 bar: the threshold is 3e-5 + 20 x 1.45e-12 x 4e6 = 1.46e-4 m3/s.
        let l = first_latch(5000, |k| hydraulic(k, 0.0, |_| 40e5, 2e-4)).expect("trips");
        assert_eq!(l.code, FaultCode::HydraulicFlow);
        // Not before the start-up inhibit (50 ms) is over.
        assert!(l.tick >= 500, "{l:?}");
        assert_eq!(
            first_latch(5000, |k| hydraulic(k, 0.0, |_| 40e5, 1.2e-4)),
            None
        );
        // The mode valve not fully active: inhibited.
        let damping = |k| SensorInput {
            mode_valve_position: 0.5,
            ..hydraulic(k, 0.0, |_| 40e5, 2e-4)
        };
        assert_eq!(first_latch(5000, damping), None);
        // Near the relief's crack: inhibited.
        assert_eq!(
            first_latch(5000, |k| hydraulic(k, 0.0, |_| 350e5, 2e-4)),
            None
        );
        // Every third sample repeated (real-time jitter): the check balances the gaps, still trips.
        let jittery =
            |extra| move |k: u64| hydraulic(k - u64::from(k % 3 == 2), 0.1, |_| 40e5, extra);
        assert_eq!(first_latch(5000, jittery(0.0)), None);
        let l = first_latch(5000, jittery(2e-4)).expect("trips");
        assert_eq!(l.code, FaultCode::HydraulicFlow);
    }

    #[test]
    fn disagreement_compensates_the_static_compliance() {
        // 150 bar holding: the linkage and anchorage give A dp / k_s = 0.74 mm, 0.27 deg uncompensated.
        let n = NominalModel::default();
        let dx = n.jack_area_m2 * 150e5 / n.series_stiffness_n_m();
        assert!((dx - 0.736e-3).abs() < 1e-5, "{dx}");
        let loaded = |k| hydraulic(k, 0.0, |_| 150e5, 0.0);
        assert_eq!(first_latch(2000, loaded), None);
        let s = loaded(0);
        let raw = (n.elevator_angle_rad(s.x_jack_m) - s.elevator_angle_rad).abs();
        assert!(raw > 0.25 * DEG, "{}", raw / DEG);
        // A jack sensor drifting at 0.01 m/s: 0.2 deg of disagreement after about 54 ms.
        let drifting = |k: u64| SensorInput {
            x_jack_m: loaded(k).x_jack_m + 0.01 * k as f64 * 1e-4,
            ..loaded(k)
        };
        let l = first_latch(2000, drifting).expect("trips");
        assert_eq!(l.code, FaultCode::PositionDisagreement);
        assert!((500..600).contains(&l.tick), "{l:?}");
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
    fn the_monitor_table_has_one_row_per_code_in_order() {
        for (row, code) in MONITOR_TABLE.iter().zip(FaultCode::CONDITIONS) {
            assert_eq!(row.code, code);
            assert!(!row.threshold.is_empty() && !row.reason.is_empty());
        }
        let md = monitor_table_markdown();
        assert_eq!(md.lines().count(), CONDITION_COUNT + 2);
        assert!(md.contains("| 20 | `hydraulic_flow` |"));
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
        assert_eq!(FaultCode::HydraulicFlow.code(), 20);
        assert_eq!(FaultCode::HydraulicFlow.name(), "hydraulic_flow");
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
