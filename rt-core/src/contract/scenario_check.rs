//! The one check of a scenario's values, and the valid range or form of every field that its errors quote.
//!
//! Every command that takes a scenario (`eha check`, `sim`, `run`, `soak`, campaigns) reaches
//! [`Scenario::validate`] through [`Scenario::from_toml`]; a type error of the TOML layer names the same
//! field path and the same range as a value error does, from the same table ([`range_of`], [`form_of`]).

use super::interlock::{BOUNDS, FLOAT_BOUNDS};
use super::params::{check, fmt_num, ParamError, Range};
use super::process_faults::ProcessFaultKind;
use super::scenario::{line_of, Limits, Scenario, ScenarioError, Segment, DURATION_MAX_S, LAYERS};
use crate::units::{parse_duration_ns, DurationError};

/// The shortest and the longest base period a run accepts, ns.
pub const PERIOD_MIN_NS: u64 = 10_000;
pub const PERIOD_MAX_NS: u64 = 10_000_000;
/// The largest outer-loop divider (base ticks per speed and position tick).
pub const DIVIDER_MAX: u32 = 1000;

const PERIOD_FORM: &str = "a duration with its unit, 10us to 10ms, e.g. \"100us\"";

fn field(path: impl Into<String>, message: impl Into<String>) -> ScenarioError {
    ScenarioError::Field {
        path: path.into(),
        message: message.into(),
    }
}

/// A field's key: its path with the indices dropped (`faults[2].t_s` -> `faults[].t_s`).
pub fn key_of(path: &str) -> String {
    let mut out = String::with_capacity(path.len());
    let mut in_index = false;
    for c in path.chars() {
        match c {
            '[' => {
                in_index = true;
                out.push_str("[]");
            }
            ']' => in_index = false,
            _ if in_index => {}
            _ => out.push(c),
        }
    }
    out
}

/// Times inside the run: `0 <= t <= duration_s`.
fn is_time(key: &str) -> bool {
    matches!(
        key,
        "flight.profile[].t_s" | "setpoint.segments[].t_s" | "faults[].t_s"
    )
}

/// The valid range of a numeric field (`duration_s`: the run's, for the times inside it); `None` for a
/// field that is not a number checked against a range.
fn range_of(key: &str, lim: &Limits<'_>, duration_s: f64) -> Option<Range> {
    let travel = Range::within(lim.travel_min_deg, lim.travel_max_deg);
    let length = Range::above(0.0, DURATION_MAX_S);
    let error_deg = Range::above(0.0, 90.0);
    let frequency = Range::above(0.0, 1000.0);
    if is_time(key) {
        return Some(Range::within(0.0, duration_s));
    }
    Some(match key {
        "duration_s"
        | "setpoint.segments[].duration_s"
        | "faults[].duration_s"
        | "expect.settling_time_max_s" => length,
        "flight.altitude_m" | "flight.profile[].altitude_m" => {
            Range::within(0.0, lim.altitude_max_m)
        }
        "flight.airspeed_kmh" | "flight.profile[].airspeed_kmh" => {
            Range::within(0.0, lim.airspeed_max_kmh)
        }
        "setpoint.initial_deg"
        | "setpoint.segments[].target_deg"
        | "setpoint.segments[].centre_deg" => travel,
        "setpoint.segments[].frequency_hz"
        | "setpoint.segments[].f0_hz"
        | "setpoint.segments[].f1_hz" => frequency,
        "setpoint.segments[].amplitude_deg"
        | "expect.steady_state_error_max_deg"
        | "expect.hold_error_max_deg"
        | "expect.tracking_rms_max_deg"
        | "expect.tolerated_error_max_deg" => error_deg,
        "expect.overshoot_max_pct" => Range::within(0.0, 1000.0),
        // Any finite number first; each kind's own range is checked after.
        "faults[].magnitude" => Range::within(-1e12, 1e12),
        _ => return None,
    })
}

/// What a field accepts, as its errors say it.
pub fn form_of(key: &str, lim: &Limits<'_>) -> String {
    let leaf = key.rsplit('.').next().unwrap_or(key);
    if is_time(key) {
        return format!("0 <= {leaf} <= duration_s, s");
    }
    if key == "faults[].magnitude" {
        return "a number in the kind's range (the fault catalogue: `eha scenarios`, supervisor/scenarios/README.md)"
            .into();
    }
    if let Some(r) = range_of(key, lim, DURATION_MAX_S) {
        return r.describe(key);
    }
    if let Some(name) = key.strip_prefix("interlock.") {
        if let Some((_, lo, hi)) = BOUNDS.iter().find(|b| b.0 == name) {
            return format!("{lo} <= {key} <= {hi} (integer)");
        }
        if let Some((_, lo, hi)) = FLOAT_BOUNDS.iter().find(|b| b.0 == name) {
            return format!("{lo} < {key} <= {hi}");
        }
    }
    match key {
        "name" => "1 to 64 letters, digits, '-' or '_'".into(),
        "description" => "a string".into(),
        "seed" => "an integer 0 to 18446744073709551615".into(),
        "flight" => "a table: altitude_m, airspeed_kmh, or profile".into(),
        "flight.profile" | "flight.profile[]" => {
            "an array of { t_s, altitude_m, airspeed_kmh } tables".into()
        }
        "setpoint" => "a table: initial_deg, segments".into(),
        "setpoint.segments" | "setpoint.segments[]" => {
            "an array of segments, each with kind = step, ramp, sine or chirp".into()
        }
        "faults" | "faults[]" => {
            "an array of { t_s, kind, magnitude, duration_s } tables ([[faults]])".into()
        }
        "faults[].kind" => format!("one of {}", lim.fault_kinds.join(", ")),
        "params" => "a table with `plant` and `controller` parameter tables".into(),
        "params.plant" | "params.controller" => {
            "a table in the parameter file's key tree (`eha params`)".into()
        }
        "setpoint.segments[].kind" => "step, ramp, sine or chirp".into(),
        "control.position_feedback" => "jack or surface".into(),
        "timing.period" => PERIOD_FORM.into(),
        "timing.outer_loop_divider" => {
            format!("1 <= timing.outer_loop_divider <= {DIVIDER_MAX} (integer)")
        }
        "timing.plant_stall_policy" => "re-anchor or catch-up".into(),
        "realtime.pm_qos" | "interlock.rearm" => "true or false".into(),
        "expect.interlock" => "none, trip or any".into(),
        "expect.trip_layer" => format!("one of {}", LAYERS.join(", ")),
        "expect.trip_within_ticks" => "an integer number of ticks, 0 or more".into(),
        "interlock.resets_s" => "an array of increasing times, 0 to duration_s".into(),
        _ => "see the annotated example in supervisor/scenarios/README.md".into(),
    }
}

/// A type error or an unknown key from the TOML layer, with the field's path, its line and what it
/// accepts.
pub(super) fn shape_error(
    text: &str,
    e: &serde_path_to_error::Error<toml::de::Error>,
    lim: &Limits<'_>,
) -> ScenarioError {
    let inner = e.inner();
    let line = line_of(text, inner.span());
    let mut path = e.path().to_string();
    let message = friendly(inner.message());
    // An unknown key: serde stops at the table that holds it.
    if let Some(name) = unknown_field(inner.message()) {
        if path == "." || path.is_empty() {
            path = name;
        } else if !path.ends_with(&name) {
            path = format!("{path}.{name}");
        }
        let valid = message
            .split_once("expected ")
            .map(|(_, v)| v.trim_start_matches("one of ").replace('`', ""))
            .unwrap_or_default();
        return ScenarioError::Shape {
            line,
            path,
            message: format!("unknown key (valid: {valid})"),
        };
    }
    if path == "." || path.is_empty() {
        return ScenarioError::Syntax { line, message };
    }
    let form = form_of(&key_of(&path), lim);
    ScenarioError::Shape {
        line,
        path,
        message: format!("{message} (valid: {form})"),
    }
}

/// The name in serde's "unknown field `x`, expected ...".
fn unknown_field(message: &str) -> Option<String> {
    let rest = message.strip_prefix("unknown field `")?;
    Some(rest.split('`').next()?.to_string())
}

/// serde's message in the file's words: numbers, not Rust types; one line.
fn friendly(message: &str) -> String {
    let mut m = message.replace('\n', " ");
    for (rust, words) in [
        ("expected f64", "expected a number"),
        ("expected u64", "expected an integer"),
        ("expected u32", "expected an integer"),
        // A key that only old run directories may hold is not offered.
        (", `controller_phase`", ""),
        ("expected a boolean", "expected true or false"),
        ("expected a string", "expected a string in quotes"),
    ] {
        m = m.replace(rust, words);
    }
    m
}

/// Keys that cannot be given together (one would be silently ignored).
pub(super) fn refuse_conflicts(text: &str) -> Result<(), ScenarioError> {
    let Ok(raw) = toml::from_str::<toml::Table>(text) else {
        return Ok(());
    };
    if let Some(flight) = raw.get("flight").and_then(|f| f.as_table()) {
        let profile = flight
            .get("profile")
            .and_then(|p| p.as_array())
            .is_some_and(|p| !p.is_empty());
        for key in ["altitude_m", "airspeed_kmh"] {
            if profile && flight.contains_key(key) {
                return Err(field(
                    format!("flight.{key}"),
                    "cannot be given with `flight.profile` (valid: a constant flight condition, or a profile whose points set it)",
                ));
            }
        }
    }
    Ok(())
}

/// Why a scenario's `timing.period` was refused; each message ends with the valid form.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PeriodError {
    /// A bare number: the period's unit is not guessed.
    #[error("'{0}' has no unit: write {0}us (valid: {form})", form = PERIOD_FORM)]
    NoUnit(String),
    /// Not a duration.
    #[error("{0} (valid: {form})", form = PERIOD_FORM)]
    Duration(DurationError),
    /// A duration outside 10us ..= 10ms (the text as given, trimmed).
    #[error("'{0}' is out of range (valid: {form})", form = PERIOD_FORM)]
    OutOfRange(String),
}

/// A scenario's `timing.period` in ns, checked: a duration with its unit, 10us to 10ms.
pub fn period_ns(text: &str) -> Result<u64, PeriodError> {
    let ns = parse_duration_ns(text).map_err(|e| match e {
        DurationError::NoUnit(n) => PeriodError::NoUnit(n),
        other => PeriodError::Duration(other),
    })?;
    if !(PERIOD_MIN_NS..=PERIOD_MAX_NS).contains(&ns) {
        return Err(PeriodError::OutOfRange(text.trim().to_string()));
    }
    Ok(ns)
}

/// The checks of one scenario: the limits and the run's length for the times inside it.
struct Fields<'a, 'b> {
    lim: &'a Limits<'b>,
    duration_s: f64,
}

impl Fields<'_, '_> {
    /// `value` at `path` against the range of its key.
    fn num(&self, path: &str, value: f64) -> Result<(), ScenarioError> {
        let key = key_of(path);
        let Some(range) = range_of(&key, self.lim, self.duration_s) else {
            return Err(field(
                path,
                "has no declared range (a bug: please report it)",
            ));
        };
        check(path, value, range).map_err(|e| match e {
            ParamError::NotFinite { value, .. } => field(
                path,
                format!(
                    "{} is not a finite number (valid: {})",
                    fmt_num(value),
                    form_of(&key, self.lim)
                ),
            ),
            ParamError::OutOfRange { value, range, .. } => field(
                path,
                format!("{} is out of range (valid: {range})", fmt_num(value)),
            ),
            other => field(path, other.to_string()),
        })
    }

    fn opt(&self, path: &str, value: Option<f64>) -> Result<(), ScenarioError> {
        value.map_or(Ok(()), |v| self.num(path, v))
    }

    /// A sine's or a chirp's centre and amplitude: the whole swing inside the travel.
    fn swing(
        &self,
        at: &dyn Fn(&str) -> String,
        centre: f64,
        amplitude: f64,
    ) -> Result<(), ScenarioError> {
        self.num(&at("centre_deg"), centre)?;
        self.num(&at("amplitude_deg"), amplitude)?;
        let (lo, hi) = (self.lim.travel_min_deg, self.lim.travel_max_deg);
        if centre - amplitude < lo || centre + amplitude > hi {
            return Err(field(
                at("amplitude_deg"),
                format!(
                    "centre {centre} +- {amplitude} deg leaves the travel (valid: {lo} to {hi} deg)"
                ),
            ));
        }
        Ok(())
    }
}

impl Scenario {
    /// Checks every value; the first failure names the field by its path and the valid range. This is
    /// the whole check of a scenario's own fields: what passes here runs (the parameter overrides are
    /// checked by the parameter file's rules when they are applied).
    pub fn validate(&self, lim: &Limits<'_>) -> Result<(), ScenarioError> {
        if self.name.is_empty()
            || self.name.len() > 64
            || !self
                .name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
        {
            return Err(field(
                "name",
                format!("'{}' (valid: {})", self.name, form_of("name", lim)),
            ));
        }
        let f = Fields {
            lim,
            duration_s: DURATION_MAX_S,
        };
        f.num("duration_s", self.duration_s)?;
        let f = Fields {
            lim,
            duration_s: self.duration_s,
        };
        self.validate_flight(&f)?;
        self.validate_setpoint(&f)?;
        self.validate_faults(&f)?;
        self.validate_timing()?;
        let e = &self.expect;
        f.opt(
            "expect.steady_state_error_max_deg",
            e.steady_state_error_max_deg,
        )?;
        f.opt("expect.settling_time_max_s", e.settling_time_max_s)?;
        f.opt("expect.overshoot_max_pct", e.overshoot_max_pct)?;
        f.opt("expect.hold_error_max_deg", e.hold_error_max_deg)?;
        f.opt("expect.tracking_rms_max_deg", e.tracking_rms_max_deg)?;
        f.opt("expect.tolerated_error_max_deg", e.tolerated_error_max_deg)?;
        if let Some(l) = &e.trip_layer {
            if !LAYERS.contains(&l.as_str()) {
                return Err(field(
                    "expect.trip_layer",
                    format!("'{l}' (valid: {})", form_of("expect.trip_layer", lim)),
                ));
            }
        }
        self.interlock.validate(self.duration_s).map_err(|e| {
            field(
                format!("interlock.{}", e.field),
                format!(
                    "{} is out of range (valid: {})",
                    e.value,
                    form_of(&format!("interlock.{}", e.field), lim)
                ),
            )
        })?;
        Ok(())
    }

    fn validate_flight(&self, f: &Fields<'_, '_>) -> Result<(), ScenarioError> {
        f.num("flight.altitude_m", self.flight.altitude_m)?;
        f.num("flight.airspeed_kmh", self.flight.airspeed_kmh)?;
        let mut prev_t = -1.0;
        for (i, p) in self.flight.profile.iter().enumerate() {
            let at = |x: &str| format!("flight.profile[{i}].{x}");
            f.num(&at("t_s"), p.t_s)?;
            if i == 0 && p.t_s != 0.0 {
                return Err(field(
                    at("t_s"),
                    "the first profile point must be at t_s = 0",
                ));
            }
            if p.t_s <= prev_t {
                return Err(field(
                    at("t_s"),
                    "profile points must be in increasing time",
                ));
            }
            prev_t = p.t_s;
            f.num(&at("altitude_m"), p.altitude_m)?;
            f.num(&at("airspeed_kmh"), p.airspeed_kmh)?;
        }
        Ok(())
    }

    fn validate_setpoint(&self, f: &Fields<'_, '_>) -> Result<(), ScenarioError> {
        f.num("setpoint.initial_deg", self.setpoint.initial_deg)?;
        let mut prev_end = 0.0;
        for (i, s) in self.setpoint.segments.iter().enumerate() {
            let at = |x: &str| format!("setpoint.segments[{i}].{x}");
            f.num(&at("t_s"), s.t_s())?;
            if s.t_s() < prev_end {
                return Err(field(
                    at("t_s"),
                    format!(
                        "{} starts before the previous segment ends ({prev_end} s): segments are in time order",
                        s.t_s()
                    ),
                ));
            }
            prev_end = match *s {
                Segment::Step { target_deg, .. } => {
                    f.num(&at("target_deg"), target_deg)?;
                    s.t_s()
                }
                Segment::Ramp {
                    duration_s,
                    target_deg,
                    ..
                } => {
                    f.num(&at("duration_s"), duration_s)?;
                    f.num(&at("target_deg"), target_deg)?;
                    s.t_s() + duration_s
                }
                Segment::Sine {
                    duration_s,
                    centre_deg,
                    amplitude_deg,
                    frequency_hz,
                    ..
                } => {
                    f.num(&at("duration_s"), duration_s)?;
                    f.num(&at("frequency_hz"), frequency_hz)?;
                    f.swing(&at, centre_deg, amplitude_deg)?;
                    s.t_s() + duration_s
                }
                Segment::Chirp {
                    duration_s,
                    centre_deg,
                    amplitude_deg,
                    f0_hz,
                    f1_hz,
                    ..
                } => {
                    f.num(&at("duration_s"), duration_s)?;
                    f.num(&at("f0_hz"), f0_hz)?;
                    f.num(&at("f1_hz"), f1_hz)?;
                    f.swing(&at, centre_deg, amplitude_deg)?;
                    s.t_s() + duration_s
                }
            };
        }
        Ok(())
    }

    fn validate_faults(&self, f: &Fields<'_, '_>) -> Result<(), ScenarioError> {
        for (i, x) in self.faults.iter().enumerate() {
            let at = |k: &str| format!("faults[{i}].{k}");
            f.num(&at("t_s"), x.t_s)?;
            if !f.lim.fault_kinds.contains(&x.kind.as_str()) {
                return Err(field(
                    at("kind"),
                    format!(
                        "unknown fault kind '{}' (valid: {})",
                        x.kind,
                        f.lim.fault_kinds.join(", ")
                    ),
                ));
            }
            f.num(&at("magnitude"), x.magnitude)?;
            let own = match ProcessFaultKind::from_name(&x.kind) {
                Some(k) => Some(k.check_magnitude(x.magnitude)),
                None => (f.lim.plant_magnitude)(&x.kind, x.magnitude),
            };
            if let Some(Err(why)) = own {
                return Err(field(at("magnitude"), why.to_string()));
            }
            if let Some(d) = x.duration_s {
                f.num(&at("duration_s"), d)?;
            }
            if let Some(k) = ProcessFaultKind::from_name(&x.kind) {
                self.validate_hang(k, x.duration_s, &at)?;
            }
        }
        Ok(())
    }

    /// A hang needs its length (a stopped process is resumed by whoever stopped it); the plant's hang needs
    /// the plant to re-anchor on resume (catch-up would replay the stopped ticks with stale commands, which
    /// its twin, a frozen physics, does not model).
    fn validate_hang(
        &self,
        k: ProcessFaultKind,
        duration_s: Option<f64>,
        at: &dyn Fn(&str) -> String,
    ) -> Result<(), ScenarioError> {
        if k.requires_duration() && !duration_s.is_some_and(|d| d > 0.0) {
            return Err(field(
                at("duration_s"),
                format!(
                    "{} needs its duration (valid: duration_s > 0, the hang's length in seconds)",
                    k.name()
                ),
            ));
        }
        if k == ProcessFaultKind::PlantHang
            && self.timing.plant_stall_policy.as_deref() == Some("catch-up")
        {
            return Err(field(
                "timing.plant_stall_policy",
                "'catch-up' cannot run a plant_hang (valid: re-anchor): catching up would replay the \
                 stopped ticks with stale commands, which the hang's twin (a frozen physics) does not model",
            ));
        }
        Ok(())
    }

    fn validate_timing(&self) -> Result<(), ScenarioError> {
        let t = &self.timing;
        if t.controller_phase.is_some() {
            return Err(field(
                "timing.controller_phase",
                "no longer exists: the controller is released by the plant's sample (remove the key)",
            ));
        }
        if let Some(p) = &t.period {
            period_ns(p).map_err(|why| field("timing.period", why.to_string()))?;
        }
        if let Some(d) = t.outer_loop_divider {
            if !(1..=DIVIDER_MAX).contains(&d) {
                return Err(field(
                    "timing.outer_loop_divider",
                    format!("{d} is out of range (valid: 1 <= timing.outer_loop_divider <= {DIVIDER_MAX}, integer)"),
                ));
            }
        }
        if let Some(p) = &t.plant_stall_policy {
            if p != "re-anchor" && p != "catch-up" {
                return Err(field(
                    "timing.plant_stall_policy",
                    format!("'{p}' (valid: re-anchor, catch-up)"),
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contract::params::EhaParams;

    fn limits() -> Limits<'static> {
        Limits::from_params(&EhaParams::nominal(), &["dc_bus_sag", "overrun_storm"])
    }

    #[test]
    fn keys_drop_indices() {
        assert_eq!(key_of("faults[12].t_s"), "faults[].t_s");
        assert_eq!(
            key_of("setpoint.segments[0].target_deg"),
            "setpoint.segments[].target_deg"
        );
        assert_eq!(key_of("duration_s"), "duration_s");
    }

    #[test]
    fn periods_need_their_unit_and_the_run_range() {
        assert_eq!(period_ns("100us"), Ok(100_000));
        assert_eq!(period_ns("10us"), Ok(PERIOD_MIN_NS));
        assert_eq!(period_ns("10ms"), Ok(PERIOD_MAX_NS));
        let e = period_ns("100").unwrap_err().to_string();
        assert!(e.contains("no unit: write 100us"), "{e}");
        for bad in ["9us", "10.001ms", "10s", "1ns", "-100us", "abc", ""] {
            let e = period_ns(bad).unwrap_err().to_string();
            assert!(e.contains("10us to 10ms"), "{bad}: {e}");
        }
    }

    #[test]
    fn every_ranged_key_has_a_form_that_quotes_its_range() {
        let lim = limits();
        for key in [
            "duration_s",
            "flight.altitude_m",
            "flight.profile[].airspeed_kmh",
            "setpoint.segments[].frequency_hz",
            "expect.overshoot_max_pct",
        ] {
            let r = range_of(key, &lim, 1.0).unwrap();
            assert_eq!(form_of(key, &lim), r.describe(key), "{key}");
        }
        assert!(form_of("faults[].t_s", &lim).contains("duration_s"));
        assert!(form_of("interlock.watchdog_ticks", &lim).contains("2 <= "));
        assert!(form_of("faults[].kind", &lim).contains("dc_bus_sag"));
    }

    #[test]
    fn a_bad_value_names_its_path_and_range_and_prints_big_numbers_short() {
        let text = "name = \"x\"\nduration_s = 1e300\n";
        let e = Scenario::from_toml(text, &limits())
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("`duration_s`: 1e300 is out of range"), "{e}");
        let text = "name = \"x\"\nduration_s = 1.0\n[timing]\nouter_loop_divider = 0\n";
        let e = Scenario::from_toml(text, &limits())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("`timing.outer_loop_divider`") && e.contains("1000"),
            "{e}"
        );
        let text = "name = \"x\"\nduration_s = 1.0\n[[faults]]\nt_s = 0.5\nkind = \"overrun_storm\"\nmagnitude = 0.0\n";
        let e = Scenario::from_toml(text, &limits())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("`faults[0].magnitude`") && e.contains("valid"),
            "{e}"
        );
    }

    #[test]
    fn a_hang_needs_its_duration_and_the_plant_s_needs_re_anchor() {
        let lim = Limits::from_params(&EhaParams::nominal(), &["plant_hang", "supervisor_hang"]);
        for kind in ["plant_hang", "supervisor_hang"] {
            let text = format!(
                "name = \"x\"\nduration_s = 1.0\n[[faults]]\nt_s = 0.5\nkind = \"{kind}\"\n"
            );
            let e = Scenario::from_toml(&text, &lim).unwrap_err().to_string();
            assert!(
                e.contains("`faults[0].duration_s`") && e.contains(kind) && e.contains("valid"),
                "{e}"
            );
            assert!(Scenario::from_toml(&format!("{text}duration_s = 0.1\n"), &lim).is_ok());
        }
        let text = "name = \"x\"\nduration_s = 1.0\n[timing]\nplant_stall_policy = \"catch-up\"\n\
                    [[faults]]\nt_s = 0.5\nkind = \"plant_hang\"\nduration_s = 0.1\n";
        let e = Scenario::from_toml(text, &lim).unwrap_err().to_string();
        assert!(
            e.contains("`timing.plant_stall_policy`") && e.contains("re-anchor"),
            "{e}"
        );
    }

    #[test]
    fn a_type_error_names_its_path_line_and_range() {
        let text = "name = \"x\"\nduration_s = \"3s\"\n";
        let e = Scenario::from_toml(text, &limits())
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "line 2: `duration_s`: invalid type: string \"3s\", expected a number (valid: 0 < duration_s <= 86400)"
        );
        let text = "name = \"x\"\nduration_s = 1.0\n[timing]\nperod = \"1ms\"\n";
        let e = Scenario::from_toml(text, &limits())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("`timing.perod`: unknown key (valid: period,"),
            "{e}"
        );
        assert!(
            !e.contains("controller_phase"),
            "a removed key is not offered: {e}"
        );
    }
}
