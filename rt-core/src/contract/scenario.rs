//! Scenario files (TOML): what a run does. Documented with an annotated example in
//! `supervisor/scenarios/README.md`; the built-in scenarios are embedded in the `eha` binary.
//!
//! A scenario names a flight condition (constant or a profile), a set-point profile (steps, ramps, sines,
//! chirps), faults (time, kind, magnitude, optional duration), parameter overrides for the plant and,
//! separately, for the controller's nominal model, timing, a seed, and the expectations the run is checked
//! against. Loading is: TOML syntax -> shape (`deny_unknown_fields`, types) -> values (finite, in range),
//! each error naming the field by its path (`setpoint.segments[1].target_deg`) and the valid range.
//! Every time in a scenario rounds to the nearest tick.

use serde::{Deserialize, Serialize};

use super::params::{fmt_num, EhaParams, ParamError};

/// Why a scenario was refused. The message names the field and the valid range; the caller adds the file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScenarioError {
    #[error("not a UTF-8 text file")]
    NotText,
    #[error("empty file (a scenario needs at least `name` and `duration_s`)")]
    Empty,
    #[error("line {line}: {message}")]
    Syntax { line: usize, message: String },
    #[error("`{path}`: {message}")]
    Field { path: String, message: String },
    /// A value of the wrong type or an unknown key, found while reading the file's shape.
    #[error("line {line}: `{path}`: {message}")]
    Shape {
        line: usize,
        path: String,
        message: String,
    },
    #[error("`params.{section}`: {source}")]
    Params {
        section: &'static str,
        source: ParamError,
    },
}

/// A scenario as written in its file, every optional part filled with its default on load.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name: letters, digits, `-` and `_` (it names the run directory).
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// Simulated time, s.
    pub duration_s: f64,
    /// Seed of every random draw (sensor noise, Monte Carlo); same seed, same run.
    #[serde(default = "default_seed")]
    pub seed: u64,
    #[serde(default)]
    pub flight: Flight,
    #[serde(default)]
    pub setpoint: Setpoint,
    #[serde(default)]
    pub faults: Vec<FaultSpec>,
    #[serde(default)]
    pub params: ParamOverrides,
    #[serde(default)]
    pub control: ControlOptions,
    #[serde(default)]
    pub timing: Timing,
    #[serde(default)]
    pub realtime: Realtime,
    #[serde(default)]
    pub expect: Expect,
    /// The interlock policy (thresholds per layer, grace period, re-arm, scenario resets).
    #[serde(default)]
    pub interlock: super::interlock::InterlockPolicy,
}

fn default_seed() -> u64 {
    1
}

/// The flight condition: constant, or a piecewise-linear profile over time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Flight {
    #[serde(default = "default_altitude")]
    pub altitude_m: f64,
    #[serde(default = "default_airspeed")]
    pub airspeed_kmh: f64,
    /// Points (t_s, altitude_m, airspeed_kmh), linear in between, held after the last; the first point's
    /// time must be 0 when given. Empty: constant.
    #[serde(default)]
    pub profile: Vec<FlightPoint>,
}

fn default_altitude() -> f64 {
    5000.0
}
fn default_airspeed() -> f64 {
    500.0
}

impl Default for Flight {
    fn default() -> Self {
        Flight {
            altitude_m: default_altitude(),
            airspeed_kmh: default_airspeed(),
            profile: Vec::new(),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlightPoint {
    pub t_s: f64,
    pub altitude_m: f64,
    pub airspeed_kmh: f64,
}

/// The elevator set point: a trimmed initial value and a sequence of segments.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Setpoint {
    /// The deflection the plant is trimmed at and the set point until the first segment, deg.
    #[serde(default = "default_initial")]
    pub initial_deg: f64,
    #[serde(default)]
    pub segments: Vec<Segment>,
}

fn default_initial() -> f64 {
    4.0
}

impl Default for Setpoint {
    fn default() -> Self {
        Setpoint {
            initial_deg: default_initial(),
            segments: Vec::new(),
        }
    }
}

/// One set-point segment, starting at `t_s`. Segments are in time order; each holds until the next.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Segment {
    /// Jump to `target_deg` at `t_s`.
    Step { t_s: f64, target_deg: f64 },
    /// Move linearly from the value at `t_s` to `target_deg` over `duration_s`, then hold.
    Ramp {
        t_s: f64,
        duration_s: f64,
        target_deg: f64,
    },
    /// `centre_deg + amplitude_deg sin(2 pi f (t - t_s))` for `duration_s`, then hold the centre.
    Sine {
        t_s: f64,
        duration_s: f64,
        centre_deg: f64,
        amplitude_deg: f64,
        frequency_hz: f64,
    },
    /// A linear chirp from `f0_hz` to `f1_hz` over `duration_s` around `centre_deg`, then hold the centre.
    Chirp {
        t_s: f64,
        duration_s: f64,
        centre_deg: f64,
        amplitude_deg: f64,
        f0_hz: f64,
        f1_hz: f64,
    },
}

impl Segment {
    pub fn t_s(&self) -> f64 {
        match self {
            Segment::Step { t_s, .. }
            | Segment::Ramp { t_s, .. }
            | Segment::Sine { t_s, .. }
            | Segment::Chirp { t_s, .. } => *t_s,
        }
    }
    /// The value the segment settles at (steps and ramps: the target; sines and chirps: the centre).
    pub fn final_deg(&self) -> f64 {
        match self {
            Segment::Step { target_deg, .. } | Segment::Ramp { target_deg, .. } => *target_deg,
            Segment::Sine { centre_deg, .. } | Segment::Chirp { centre_deg, .. } => *centre_deg,
        }
    }
    /// The segment's kind as written in files.
    pub fn kind(&self) -> &'static str {
        match self {
            Segment::Step { .. } => "step",
            Segment::Ramp { .. } => "ramp",
            Segment::Sine { .. } => "sine",
            Segment::Chirp { .. } => "chirp",
        }
    }
}

/// A fault injected at `t_s` with `magnitude` (its meaning depends on the kind: see the fault catalogue),
/// optionally cleared after `duration_s`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultSpec {
    pub t_s: f64,
    pub kind: String,
    #[serde(default = "default_magnitude")]
    pub magnitude: f64,
    #[serde(default)]
    pub duration_s: Option<f64>,
}

fn default_magnitude() -> f64 {
    1.0
}

/// Parameter overrides: partial tables in the parameter file's key tree (`eha params` prints it).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParamOverrides {
    /// The plant's true parameters.
    #[serde(default)]
    pub plant: toml::Table,
    /// The controller's nominal model (gains are designed from it); by default the plant's.
    #[serde(default)]
    pub controller: toml::Table,
}

/// Which sensor the position loop closes on.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PositionFeedback {
    /// The jack position sensor (rod relative to body), as on the paper's bench.
    #[default]
    Jack,
    /// The surface angle sensor.
    Surface,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControlOptions {
    #[serde(default)]
    pub position_feedback: PositionFeedback,
}

/// Timing; each field left out takes the parameter file's value (`integrator.tick_period_ns`,
/// `control.outer_loop_divider`) or the design default (re-anchor).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Timing {
    /// Base period, e.g. "100us".
    #[serde(default)]
    pub period: Option<String>,
    /// Base ticks per outer-loop (speed and position) tick.
    #[serde(default)]
    pub outer_loop_divider: Option<u32>,
    /// No longer used: the controller is released by the plant's sample, not by a timer phase. Read so
    /// that run directories written before stay readable (`eha replay`); a scenario that sets it is refused.
    #[serde(default, skip_serializing)]
    pub controller_phase: Option<String>,
    /// The plant's stall policy in real time: "re-anchor" or "catch-up".
    #[serde(default)]
    pub plant_stall_policy: Option<String>,
}

/// How a real-time run treats the host (`eha run`, `eha soak`; lockstep and `eha sim` ignore it). A
/// command-line flag overrides each key.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Realtime {
    /// Hold the PM QoS request `/dev/cpu_dma_latency` = 0 us while the run goes (left out: true). Costs power:
    /// idle CPUs poll instead of halting. `--no-pm-qos` turns it off whatever this says.
    #[serde(default)]
    pub pm_qos: Option<bool>,
}

/// Whether the interlock must trip.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InterlockExpectation {
    /// No trip (the default): a trip fails the run.
    #[default]
    None,
    /// A trip must happen (by `trip_layer`, within `trip_within_ticks` of the fault).
    Trip,
    /// Either is fine (exploratory runs).
    Any,
}

/// What the run must show. Every bound is optional; a bound left out is not checked.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Expect {
    /// Per step: |steady-state error| of the controlled variable, deg.
    #[serde(default)]
    pub steady_state_error_max_deg: Option<f64>,
    /// Per step: settling time (2 % band), s.
    #[serde(default)]
    pub settling_time_max_s: Option<f64>,
    /// Per step: overshoot, % of the step.
    #[serde(default)]
    pub overshoot_max_pct: Option<f64>,
    /// Over each segment's last 50 ms and the trimmed segment: |error| of the controlled variable, deg.
    #[serde(default)]
    pub hold_error_max_deg: Option<f64>,
    /// Ramps, sines, chirps: RMS error bound, deg.
    #[serde(default)]
    pub tracking_rms_max_deg: Option<f64>,
    #[serde(default)]
    pub interlock: InterlockExpectation,
    /// The layer that must detect first: "plant", "controller" or "supervisor".
    #[serde(default)]
    pub trip_layer: Option<String>,
    /// Detection latency bound (trip tick - fault tick), in ticks of 100 us: a run at another period checks
    /// the same time in its own ticks (`interlock::scaled_ticks`).
    #[serde(default)]
    pub trip_within_ticks: Option<u64>,
    /// After a tolerated fault: max |error| of the controlled variable, deg.
    #[serde(default)]
    pub tolerated_error_max_deg: Option<f64>,
}

/// The interlock layers.
pub const LAYERS: [&str; 3] = ["plant", "controller", "supervisor"];

/// The limits a scenario is checked against: taken from the parameter set, plus the fault kinds known to
/// the build (the plant's catalogue, and the process and timing faults of the supervisor).
pub struct Limits<'a> {
    pub altitude_max_m: f64,
    pub airspeed_max_kmh: f64,
    pub travel_min_deg: f64,
    pub travel_max_deg: f64,
    pub fault_kinds: &'a [&'a str],
    /// The magnitude check of the kinds this crate does not know (the plant's): `None` for a kind it does
    /// not own, else whether `magnitude` is valid, the error naming the valid range.
    pub plant_magnitude:
        fn(kind: &str, magnitude: f64) -> Option<Result<(), super::process_faults::MagnitudeError>>,
}

impl<'a> Limits<'a> {
    pub fn from_params(p: &EhaParams, fault_kinds: &'a [&'a str]) -> Self {
        Limits {
            altitude_max_m: p.aero.altitude_max_m,
            airspeed_max_kmh: p.aero.airspeed_max_kmh,
            travel_min_deg: p.elevator.travel_min_deg,
            travel_max_deg: p.elevator.travel_max_deg,
            fault_kinds,
            plant_magnitude: |_, _| None,
        }
    }
}

/// Longest scenario: one day of simulated time.
pub const DURATION_MAX_S: f64 = 86_400.0;

impl Scenario {
    /// Parses and validates a scenario file's bytes.
    pub fn from_bytes(bytes: &[u8], limits: &Limits<'_>) -> Result<Scenario, ScenarioError> {
        let text = std::str::from_utf8(bytes).map_err(|_| ScenarioError::NotText)?;
        if text.contains('\0') {
            return Err(ScenarioError::NotText);
        }
        Self::from_toml(text, limits)
    }

    /// Parses and validates a scenario's text: syntax (the line), shape (the field's path, its type and
    /// its valid range or form), then values ([`Scenario::validate`]).
    pub fn from_toml(text: &str, limits: &Limits<'_>) -> Result<Scenario, ScenarioError> {
        if text.trim().is_empty() {
            return Err(ScenarioError::Empty);
        }
        let de = toml::Deserializer::parse(text).map_err(|e| syntax_error(text, &e))?;
        let sc: Scenario = serde_path_to_error::deserialize(de)
            .map_err(|e| super::scenario_check::shape_error(text, &e, limits))?;
        super::scenario_check::refuse_conflicts(text)?;
        sc.validate(limits)?;
        Ok(sc)
    }

    /// Parses a resolved scenario that the supervisor validated and wrote (the processes' copy): the syntax
    /// and the shape are checked, the values are not checked again.
    pub fn from_resolved_toml(text: &str) -> Result<Scenario, ScenarioError> {
        toml::from_str(text).map_err(|e| syntax_error(text, &e))
    }

    /// The resolved scenario (every default filled in) as TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }

    /// The plant's parameters: `base` with the scenario's plant overrides.
    pub fn plant_params(&self, base: &EhaParams) -> Result<EhaParams, ScenarioError> {
        overrides(base, &self.params.plant, "plant")
    }

    /// The controller's nominal parameters: `base` with the scenario's controller overrides. The plant
    /// overrides do not reach it: the controller is designed for its nominal model, so a scenario that makes
    /// the plant differ (a robustness study) says so in `params.plant` only.
    pub fn controller_params(&self, base: &EhaParams) -> Result<EhaParams, ScenarioError> {
        overrides(base, &self.params.controller, "controller")
    }

    /// The set point at time `t_s`, deg (deterministic: libm's sin).
    pub fn setpoint_deg(&self, t_s: f64) -> f64 {
        let mut value = self.setpoint.initial_deg;
        for s in &self.setpoint.segments {
            if t_s < s.t_s() {
                break;
            }
            let dt = t_s - s.t_s();
            value = match *s {
                Segment::Step { target_deg, .. } => target_deg,
                Segment::Ramp {
                    duration_s,
                    target_deg,
                    ..
                } => {
                    if dt >= duration_s {
                        target_deg
                    } else {
                        value + (target_deg - value) * dt / duration_s
                    }
                }
                Segment::Sine {
                    duration_s,
                    centre_deg,
                    amplitude_deg,
                    frequency_hz,
                    ..
                } => {
                    if dt >= duration_s {
                        centre_deg
                    } else {
                        centre_deg
                            + amplitude_deg
                                * libm::sin(2.0 * std::f64::consts::PI * frequency_hz * dt)
                    }
                }
                Segment::Chirp {
                    duration_s,
                    centre_deg,
                    amplitude_deg,
                    f0_hz,
                    f1_hz,
                    ..
                } => {
                    if dt >= duration_s {
                        centre_deg
                    } else {
                        let k = (f1_hz - f0_hz) / duration_s;
                        let phase = 2.0 * std::f64::consts::PI * (f0_hz * dt + 0.5 * k * dt * dt);
                        centre_deg + amplitude_deg * libm::sin(phase)
                    }
                }
            };
        }
        value
    }

    /// Altitude (m) and airspeed (km/h) at time `t_s`.
    pub fn flight_at(&self, t_s: f64) -> (f64, f64) {
        let p = &self.flight.profile;
        if p.is_empty() {
            return (self.flight.altitude_m, self.flight.airspeed_kmh);
        }
        for w in p.windows(2) {
            if t_s < w[1].t_s {
                let a = ((t_s - w[0].t_s) / (w[1].t_s - w[0].t_s)).clamp(0.0, 1.0);
                return (
                    w[0].altitude_m + a * (w[1].altitude_m - w[0].altitude_m),
                    w[0].airspeed_kmh + a * (w[1].airspeed_kmh - w[0].airspeed_kmh),
                );
            }
        }
        let last = p[p.len() - 1];
        (last.altitude_m, last.airspeed_kmh)
    }

    /// The flight condition the plant is trimmed at (t = 0).
    pub fn initial_flight(&self) -> (f64, f64) {
        self.flight_at(0.0)
    }
}

/// A TOML error as one line with the line it is on.
fn syntax_error(text: &str, e: &toml::de::Error) -> ScenarioError {
    ScenarioError::Syntax {
        line: line_of(text, e.span()),
        message: e.message().replace('\n', " "),
    }
}

/// The 1-based line of a span's start (0: no span).
pub(super) fn line_of(text: &str, span: Option<std::ops::Range<usize>>) -> usize {
    span.map_or(0, |s| {
        text.get(..s.start).unwrap_or(text).matches('\n').count() + 1
    })
}

/// The tick nearest to `t_s` at period `period_ns` (scenario times round to the nearest tick).
pub fn tick_of(t_s: f64, period_ns: u64) -> u64 {
    let ticks = t_s * 1e9 / period_ns as f64;
    if ticks <= 0.0 {
        0
    } else {
        libm::round(ticks) as u64
    }
}

fn overrides(
    base: &EhaParams,
    table: &toml::Table,
    section: &'static str,
) -> Result<EhaParams, ScenarioError> {
    if table.is_empty() {
        return Ok(*base);
    }
    let text = toml::to_string(table).map_err(|e| ScenarioError::Params {
        section,
        source: ParamError::Syntax(e.to_string()),
    })?;
    base.with_overrides(&text).map_err(|source| match source {
        ParamError::WrongType {
            path,
            expected,
            found,
        } => {
            let valid = EhaParams::range_text(&path).unwrap_or_else(|| expected.to_string());
            ScenarioError::Field {
                path: format!("params.{section}.{path}"),
                message: format!("wrong type: expected {expected}, found {found} (valid: {valid})"),
            }
        }
        ParamError::NotFinite { path, value, range } => ScenarioError::Field {
            path: format!("params.{section}.{path}"),
            message: format!("{} is not a finite number (valid: {range})", fmt_num(value)),
        },
        ParamError::OutOfRange { path, value, range } => ScenarioError::Field {
            path: format!("params.{section}.{path}"),
            message: format!("{} is out of range (valid: {range})", fmt_num(value)),
        },
        source => ScenarioError::Params { section, source },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_realtime_section_is_optional_and_checked() {
        let base = "name = \"x\"\nduration_s = 1.0\n";
        let s = Scenario::from_resolved_toml(base).unwrap();
        assert_eq!(
            s.realtime.pm_qos, None,
            "left out: the default (on) applies"
        );
        let off =
            Scenario::from_resolved_toml(&format!("{base}[realtime]\npm_qos = false\n")).unwrap();
        assert_eq!(off.realtime.pm_qos, Some(false));
        // The resolved file writes it back.
        assert_eq!(
            Scenario::from_resolved_toml(&off.to_toml())
                .unwrap()
                .realtime,
            off.realtime
        );
        assert!(
            Scenario::from_resolved_toml(&format!("{base}[realtime]\npm_qoss = false\n")).is_err()
        );
    }
}
