//! The column dictionary of a run's trace: what every column of `trace.csv` holds (unit, meaning, the process
//! that produces it, how the CSV prints it), the run's [`trace_schema`] built from it, and
//! `trace.columns.json` ([`write_dictionary`]), written next to every `trace.csv` so that the file reads
//! on its own. See docs/DESIGN.md for the timing rule (LET) the plant and controller columns follow.

use std::path::Path;

use control_proc::side::CONTROL_COLUMNS;
use plant_proc::side::PLANT_COLUMNS;
use serde::Serialize;

use super::schema::{Column, CsvKind, TraceSchema, TICK_COLUMN, TIME_COLUMN};
use super::writer::TraceOptions;
use crate::error::CliError;

/// The process that computes a column.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Process {
    /// The plant / load emulator (`eha-plant`, or its side in `eha sim`).
    Plant,
    /// The controller (`eha-control`, or its side in `eha sim`).
    Control,
    /// The supervisor (`eha`): the run's clock, the merged row.
    Supervisor,
}

/// One column of the dictionary.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ColumnDoc {
    pub name: &'static str,
    /// SI unit, or `1` (dimensionless), `tick`, `flag` (0 or 1), `code`, `bit mask`.
    pub unit: &'static str,
    pub meaning: &'static str,
    pub process: Process,
    pub kind: CsvKind,
}

const fn doc(
    name: &'static str,
    unit: &'static str,
    process: Process,
    kind: CsvKind,
    meaning: &'static str,
) -> ColumnDoc {
    ColumnDoc {
        name,
        unit,
        meaning,
        process,
        kind,
    }
}

use CsvKind::{Float as F, Integer as I, TickTime};
use Process::{Control as C, Plant as P, Supervisor as S};

/// Every column of the run trace, in row order: the two lead columns, the plant's half
/// ([`PLANT_COLUMNS`]), the controller's half ([`CONTROL_COLUMNS`]).
#[rustfmt::skip]
pub const COLUMN_DOCS: &[ColumnDoc] = &[
    doc(TIME_COLUMN, "s", S, TickTime,
        "Time of tick k, t_k = k x period. The CSV prints the exact decimal of k x period_ns; the recorded (hashed) value is the f64 product k x period_ns x 1e-9, which can differ in the last digit (0.9900000000000001)."),
    doc(TICK_COLUMN, "tick", S, I,
        "Tick index k of the base period, from 0. Plant columns of row k are the state at t_k and what acts over [t_k, t_k+1); controller columns are its answer u_k to the sample y_k."),
    // The plant's half.
    doc("setpoint_deg", "deg", P, F,
        "Elevator angle set point of the scenario's profile at t_k (what the controller is asked to follow)."),
    doc("elevator_angle_deg", "deg", P, F,
        "True elevator deflection at t_k (the integrated state, not a sensor reading)."),
    doc("elevator_rate_deg_s", "deg/s", P, F,
        "True elevator angular rate at t_k."),
    doc("x_jack_m", "m", P, F,
        "True jack position at t_k: rod relative to body, 0 at mid-stroke, positive extending (what the jack position sensor measures, before sensor faults and noise)."),
    doc("x_rod_m", "m", P, F,
        "Jack rod (piston) position, absolute, at t_k."),
    doc("x_body_m", "m", P, F,
        "Jack body (envelope) position on its compliant anchorage, at t_k."),
    doc("omega_motor_rad_s", "rad/s", P, F,
        "True motor-pump shaft speed (mechanical) at t_k."),
    doc("isd_a", "A", P, F,
        "True PMSM d-axis stator current (power-invariant Park transform) at t_k."),
    doc("isq_a", "A", P, F,
        "True PMSM q-axis stator current (power-invariant Park transform) at t_k."),
    doc("i_a_a", "A", P, F,
        "Inverter output (phase a) current at t_k: an instantaneous sample, not filtered or averaged over the row interval."),
    doc("i_b_a", "A", P, F,
        "Inverter output (phase b) current at t_k: an instantaneous sample, not filtered."),
    doc("i_c_a", "A", P, F,
        "Inverter output (phase c) current at t_k: an instantaneous sample, not filtered."),
    doc("vsd_v", "V", P, F,
        "d-axis voltage at the motor terminals at t_k, from the applied switching functions and the DC bus."),
    doc("vsq_v", "V", P, F,
        "q-axis voltage at the motor terminals at t_k."),
    doc("ka_applied", "1", P, F,
        "Switching function (duty, 0 to 1) of inverter leg a that the plant applies over [t_k, t_k+1): normally the controller's ka of tick k-1 (LET), or an older one held when that command is late."),
    doc("kb_applied", "1", P, F,
        "Switching function of leg b applied over [t_k, t_k+1) (see ka_applied)."),
    doc("kc_applied", "1", P, F,
        "Switching function of leg c applied over [t_k, t_k+1) (see ka_applied)."),
    doc("drive_enabled", "flag", P, I,
        "1 when the applied command enables the inverter over [t_k, t_k+1); 0 = inverter off, motor free-wheeling."),
    doc("cem_nm", "N m", P, F,
        "Electromagnetic torque of the motor, Cem (the seed paper's eq. 3), at t_k under the applied command."),
    doc("pump_torque_nm", "N m", P, F,
        "Load torque of the pump on the shaft, Cr, at t_k."),
    doc("aero_torque_nm", "N m", P, F,
        "Aerodynamic hinge torque on the elevator (the seed paper's eq. 19) at t_k, without the gust."),
    doc("gust_torque_nm", "N m", P, F,
        "Gust torque on the elevator at t_k: the gust fault's extra hinge torque, on top of aero_torque_nm, positive towards positive deflection (0 without a gust)."),
    doc("link_force_n", "N", P, F,
        "Force in the transmission between jack and elevator at t_k; positive pushes the surface towards positive deflection."),
    doc("p1_pa", "Pa", P, F,
        "Chamber 1 pressure, absolute (chamber 1 extends the jack), at t_k."),
    doc("p2_pa", "Pa", P, F,
        "Chamber 2 pressure, absolute, at t_k."),
    doc("p_acc_pa", "Pa", P, F,
        "Low-pressure accumulator pressure, absolute, at t_k."),
    doc("v_bus_v", "V", P, F,
        "DC-link capacitor voltage at t_k."),
    doc("mode_valve_position", "1", P, F,
        "Mode valve spool position at t_k: 1 = active (pump drives the jack), 0 = damping (the fail-safe); in between while it moves."),
    doc("altitude_m", "m", P, F,
        "Altitude of the scenario's flight condition at t_k."),
    doc("airspeed_kmh", "km/h", P, F,
        "Airspeed of the scenario's flight condition at t_k."),
    doc("command_tick_applied", "tick", P, I,
        "Tick j of the sample whose answer u_j the plant applies over [t_k, t_k+1): k-1 on time, older when late; -1 before the controller's first answer (the trim command)."),
    doc("late_command", "flag", P, I,
        "1 when u_k-1 had not arrived at tick k and the plant held an older command (zero-order hold)."),
    doc("x_jack_meas_m", "m", P, F,
        "Jack position as the sensor reports it in y_k (after sensor faults and noise)."),
    doc("elevator_angle_meas_deg", "deg", P, F,
        "Elevator angle as the surface sensor reports it in y_k (after sensor faults and noise)."),
    doc("omega_motor_meas_rad_s", "rad/s", P, F,
        "Motor speed as the sensor reports it in y_k (after sensor faults and noise)."),
    doc("plant_fault_mask", "bit mask", P, I,
        "Active plant faults at tick k: bit n set while the plant fault of index n (docs/FAULTS.md) acts; 0 = none."),
    doc("safe_state", "flag", P, I,
        "1 while the plant is in the safe state (inverter off, mode valve to damping): its own latch, the supervisor's interlock, or a diverged state."),
    doc("watchdog_late_run", "tick", P, I,
        "Consecutive late commands counted by the plant's command watchdog at tick k (it trips at the policy's watchdog_ticks)."),
    doc("plant_latch_reason", "code", P, I,
        "Reason code of the plant layer's latched trip (1 plant-watchdog, 10 supervisor-lost, 11 plant-diverged, ...; the interlock reason codes); 0 when not latched."),
    doc("plant_trip_now", "code", P, I,
        "Reason code of a plant-layer trip recorded at this tick; 0 at every other tick."),
    doc("interlock_external", "flag", P, I,
        "1 while the supervisor's interlock holds at the plant."),
    doc("plant_latch_applied", "flag", P, I,
        "1 at the tick the supervisor's latch was applied at the plant."),
    doc("plant_reset", "flag", P, I,
        "1 at the tick an interlock reset took effect at the plant."),
    // The controller's half: its answer u_k to y_k; NaN at a tick it did not answer.
    doc("theta_ref_deg", "deg", C, F,
        "Elevator angle set point the controller uses for u_k."),
    doc("theta_controlled_deg", "deg", C, F,
        "The angle the position loop controls, from the sensor it closes on (jack position through the kinematics, or the surface sensor)."),
    doc("x_jack_ref_m", "m", C, F,
        "Jack position set point: the angle set point through the kinematics."),
    doc("omega_ref_rad_s", "rad/s", C, F,
        "Motor speed set point (mechanical), the position loop's output."),
    doc("cem_ref_nm", "N m", C, F,
        "Electromagnetic torque set point, the speed loop's output."),
    doc("isd_ref_a", "A", C, F,
        "d-axis current set point."),
    doc("isq_ref_a", "A", C, F,
        "q-axis current set point (from the torque set point)."),
    doc("i_a_ref_a", "A", C, F,
        "Phase a current set point: the inverse Park and Clarke transforms of the dq set points at the measured rotor angle."),
    doc("i_b_ref_a", "A", C, F,
        "Phase b current set point (see i_a_ref_a)."),
    doc("i_c_ref_a", "A", C, F,
        "Phase c current set point (see i_a_ref_a)."),
    doc("isd_meas_a", "A", C, F,
        "Measured d-axis current: Park transform of the measured phase currents at the measured rotor angle."),
    doc("isq_meas_a", "A", C, F,
        "Measured q-axis current (see isd_meas_a)."),
    doc("vsd_ref_v", "V", C, F,
        "d-axis voltage command after decoupling and the voltage limit."),
    doc("vsq_ref_v", "V", C, F,
        "q-axis voltage command after decoupling and the voltage limit."),
    doc("ka", "1", C, F,
        "Switching function (duty, 0 to 1) of inverter leg a in the controller's answer u_k; the plant applies it from tick k+1 (ka_applied of the next row, LET)."),
    doc("kb", "1", C, F,
        "Switching function of leg b in u_k (see ka)."),
    doc("kc", "1", C, F,
        "Switching function of leg c in u_k (see ka)."),
    doc("drive_enable", "flag", C, I,
        "Inverter enable in u_k (1 = on); the plant applies it from tick k+1 (drive_enabled)."),
    doc("mode_valve_cmd", "flag", C, I,
        "Mode valve command in u_k: 1 = active (energised), 0 = damping (the fail-safe)."),
    doc("interlock_seen", "flag", C, I,
        "1 when the controller's step at this tick ran in standby because it saw the interlock."),
    doc("supervisor_latch_applied", "flag", C, I,
        "1 on the first row the controller records after the supervisor's latch reached it."),
    doc("reset_applied", "flag", C, I,
        "1 on the first row the controller records after an interlock reset took effect in it."),
    doc("controller_fault", "code", C, I,
        "Fault code the controller's monitors latched (0 none, 1 stale_sample, 2 jack_position_range, ... 14 position_disagreement, 15 overcurrent, ... 20 hydraulic_flow; the decision table: docs/FAULTS.md, Who detects what)."),
];

/// The documentation of column `name`, if it has any.
pub fn column_doc(name: &str) -> Option<&'static ColumnDoc> {
    COLUMN_DOCS.iter().find(|d| d.name == name)
}

/// The trace schema of every mode: the lead columns `t_s` and `tick`, the plant's half, the controller's
/// half, each printed as its dictionary entry says.
pub fn trace_schema() -> Result<TraceSchema, CliError> {
    let names = [TIME_COLUMN, TICK_COLUMN]
        .into_iter()
        .chain(PLANT_COLUMNS.iter().copied())
        .chain(CONTROL_COLUMNS.iter().copied());
    let mut cols = Vec::with_capacity(COLUMN_DOCS.len());
    for name in names {
        let d = column_doc(name).ok_or_else(|| {
            CliError::infra(format!(
                "trace schema: column {name:?} has no dictionary entry"
            ))
        })?;
        cols.push(Column::of_kind(name, d.kind));
    }
    TraceSchema::new(cols)
}

/// `trace.columns.json`.
#[derive(Debug, Serialize)]
struct Dictionary<'a> {
    /// The CSV this dictionary describes (file name).
    file: String,
    tick_period_ns: Option<u64>,
    /// One CSV row every `decimate` ticks, from tick 0.
    decimate: u32,
    row_period_ns: Option<u64>,
    row_rate_hz: Option<f64>,
    notes: Vec<String>,
    columns: Vec<Entry<'a>>,
}

#[derive(Debug, Serialize)]
struct Entry<'a> {
    name: &'a str,
    unit: &'a str,
    meaning: &'a str,
    process: Process,
    /// `float`, `integer` or `tick-time` (see the notes).
    csv: &'static str,
}

fn csv_name(kind: CsvKind) -> &'static str {
    match kind {
        CsvKind::Float => "float",
        CsvKind::Integer => "integer",
        CsvKind::TickTime => "tick-time",
    }
}

fn notes(decimate: u32, row_period_ns: Option<u64>) -> Vec<String> {
    let rate = match row_period_ns {
        Some(ns) => format!("one row every {decimate} ticks ({} Hz)", 1e9 / ns as f64),
        None => format!("one row every {decimate} ticks"),
    };
    vec![
        format!(
            "Rows: {rate}, from tick 0. The trace hash and records.bin cover every tick at full rate."
        ),
        "Every signal is sampled at its tick, not filtered or averaged over the row interval: the phase \
         currents (i_a_a, i_b_a, i_c_a and their set points) recorded at the row rate are samples of an \
         electrical waveform and alias when its frequency exceeds half the row rate."
            .into(),
        "Timing (LET, docs/DESIGN.md): row k holds the plant's state at t_k and the command it applies over \
         [t_k, t_k+1) (normally u_k-1), and the controller's answer u_k to the sample y_k, which the plant \
         applies from tick k+1: ka of row k is ka_applied of row k+1 when the command is on time."
            .into(),
        "Controller columns are NaN at a tick the controller did not answer (killed, hung, or the sample \
         never came)."
            .into(),
        "Numbers: float columns print the shortest decimal that parses back to the recorded f64; integer \
         columns print as integers (NaN stays NaN); t_s (tick-time) prints the exact decimal of tick x \
         tick_period_ns, and the recorded f64 is that number of nanoseconds times 1e-9."
            .into(),
        "Pressures are absolute. Columns named wall_... would hold wall-clock data and stay out of the hash."
            .into(),
    ]
}

/// Writes the dictionary of `schema`'s columns, for the CSV `csv`, to `path`. Every column must have a
/// dictionary entry.
pub fn write_dictionary(
    path: &Path,
    csv: &Path,
    schema: &TraceSchema,
    opts: &TraceOptions,
) -> Result<(), CliError> {
    let mut columns = Vec::with_capacity(schema.len());
    for c in schema.columns() {
        let d = column_doc(c.name()).ok_or_else(|| {
            CliError::infra(format!(
                "{}: column {:?} has no dictionary entry",
                path.display(),
                c.name()
            ))
        })?;
        columns.push(Entry {
            name: d.name,
            unit: d.unit,
            meaning: d.meaning,
            process: d.process,
            csv: csv_name(c.kind()),
        });
    }
    let row_period_ns = opts
        .tick_period_ns
        .and_then(|p| p.checked_mul(u64::from(opts.decimate)));
    let dict = Dictionary {
        file: csv
            .file_name()
            .map_or_else(String::new, |f| f.to_string_lossy().into_owned()),
        tick_period_ns: opts.tick_period_ns,
        decimate: opts.decimate,
        row_period_ns,
        row_rate_hz: row_period_ns.map(|ns| 1e9 / ns as f64),
        notes: notes(opts.decimate, row_period_ns),
        columns,
    };
    let text = serde_json::to_string_pretty(&dict)
        .map_err(|e| CliError::infra(format!("{}: {e}", path.display())))?;
    std::fs::write(path, text + "\n")
        .map_err(|e| CliError::infra(format!("{}: cannot write: {e}", path.display())))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_column_of_the_run_trace_is_documented_once_in_row_order() {
        let schema = trace_schema().unwrap();
        let names: Vec<&str> = schema.names().collect();
        let documented: Vec<&str> = COLUMN_DOCS.iter().map(|d| d.name).collect();
        assert_eq!(names, documented);
        for d in COLUMN_DOCS {
            assert!(!d.unit.is_empty() && d.meaning.len() > 20, "{}", d.name);
            let expect = match d.name {
                TICK_COLUMN | TIME_COLUMN => Process::Supervisor,
                n if PLANT_COLUMNS.contains(&n) => Process::Plant,
                _ => Process::Control,
            };
            assert_eq!(d.process, expect, "{}", d.name);
        }
    }
}
