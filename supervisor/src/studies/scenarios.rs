//! Scenarios for the CLI: the built-in catalogue embedded in the binary, loading a scenario by file or by
//! name with one-line errors that name the file and the field, and the commands `eha check`,
//! `eha scenarios` and `eha params`.

use std::path::Path;

use plant_proc::faults::PlantFault;
use rt_core::contract::params::{EhaParams, DEFAULT_TOML};
use rt_core::contract::process_faults::MagnitudeError;
use rt_core::contract::scenario::{Limits, Scenario, ScenarioError};
use serde::Serialize;

use crate::error::{CliError, CliResult, EXIT_OK};

/// The built-in scenarios (name, file text), embedded at build time from `supervisor/scenarios/`.
pub const BUILTINS: &[(&str, &str)] = &[
    (
        "paper-case",
        include_str!("../../scenarios/paper-case.toml"),
    ),
    (
        "corner-0km-200kmh",
        include_str!("../../scenarios/corner-0km-200kmh.toml"),
    ),
    (
        "corner-0km-800kmh",
        include_str!("../../scenarios/corner-0km-800kmh.toml"),
    ),
    (
        "corner-11km-200kmh",
        include_str!("../../scenarios/corner-11km-200kmh.toml"),
    ),
    (
        "corner-11km-800kmh",
        include_str!("../../scenarios/corner-11km-800kmh.toml"),
    ),
    (
        "rate-limit",
        include_str!("../../scenarios/rate-limit.toml"),
    ),
    ("chirp", include_str!("../../scenarios/chirp.toml")),
    (
        "fault-pump-leakage",
        include_str!("../../scenarios/fault-pump-leakage.toml"),
    ),
];

/// The scenario run when none is given.
pub const DEFAULT_SCENARIO: &str = "paper-case";

/// Every fault kind a scenario may name: the plant's physical and sensor faults, then the process, timing
/// and command faults (`rt_core::contract::process_faults`).
pub fn fault_kinds() -> Vec<&'static str> {
    PlantFault::ALL
        .iter()
        .map(|f| f.name())
        .chain(
            rt_core::contract::process_faults::ProcessFaultKind::ALL
                .iter()
                .map(|k| k.name()),
        )
        .collect()
}

/// A scenario ready to run: validated, with the plant's and the controller's parameter sets resolved.
#[derive(Debug, Clone)]
pub struct Loaded {
    pub scenario: Scenario,
    /// Where it came from: a path, or `built-in NAME`.
    pub source: String,
    pub plant: EhaParams,
    pub controller: EhaParams,
    /// The base period `--rate` asked for, ns (None: the scenario's or the parameter file's).
    pub rate_ns: Option<u64>,
}

/// Loads `arg`: a file when it names an existing path or ends in `.toml`, else a built-in name; `None` is
/// the default scenario. Every error is one line naming the file and the field.
pub fn load(arg: Option<&str>) -> Result<Loaded, CliError> {
    let arg = arg.unwrap_or(DEFAULT_SCENARIO);
    let path = Path::new(arg);
    if path.exists() || arg.ends_with(".toml") || arg.contains('/') {
        let bytes = std::fs::read(path)
            .map_err(|e| CliError::invalid(format!("{arg}: cannot read the scenario: {e}")))?;
        return from_bytes(&bytes, arg);
    }
    if let Some(c) = super::fault_scenarios::find(arg) {
        return from_bytes(
            super::fault_scenarios::text_of(c).as_bytes(),
            &format!("built-in {arg}"),
        );
    }
    match BUILTINS.iter().find(|(n, _)| *n == arg) {
        Some((name, text)) => from_bytes(text.as_bytes(), &format!("built-in {name}")),
        None => Err(CliError::invalid(format!(
            "{arg}: no such scenario file or built-in scenario (built-ins: {}, and fault-<kind> for every fault kind: `eha scenarios`)",
            BUILTINS.iter().map(|b| b.0).collect::<Vec<_>>().join(", ")
        ))),
    }
}

/// [`load`], then at the base period `--rate` asks for (None: the scenario's own), checked the same way: the
/// timing resolved and the sides built at that period.
pub fn load_at(arg: Option<&str>, rate_ns: Option<u64>) -> Result<Loaded, CliError> {
    let mut l = load(arg)?;
    if let Some(ns) = rate_ns {
        super::rate::apply(&mut l, ns)?;
        let mut dry = l.clone();
        let timing = super::sim::resolve_timing(&mut dry)?;
        super::sim::InProcess::new(&dry, &timing)?;
    }
    Ok(l)
}

/// The magnitude check of the plant's fault kinds, for [`Limits`].
fn plant_magnitude(kind: &str, magnitude: f64) -> Option<Result<(), MagnitudeError>> {
    let fault: PlantFault = kind.parse().ok()?;
    let spec = fault.magnitude_spec();
    Some(if spec.accepts(magnitude) {
        Ok(())
    } else {
        Err(MagnitudeError::OutOfRange {
            value: magnitude,
            kind: kind.to_string(),
            valid: spec.to_string(),
        })
    })
}

/// The limits a scenario is checked against with the parameter set `p`.
fn limits<'a>(p: &EhaParams, kinds: &'a [&'a str]) -> Limits<'a> {
    Limits {
        plant_magnitude,
        ..Limits::from_params(p, kinds)
    }
}

/// Validates a scenario's bytes; `source` names it in errors. This is the one validation path: every
/// command that takes a scenario (check, sim, run, soak, campaigns) loads it here, and what passes here
/// runs. Beyond the scenario's fields it resolves the timing and builds, once, what a run builds before
/// its first tick (the plant trimmed at its flight condition, the controller designed for its nominal
/// model, the fault plans), so that nothing a run refuses is found only when it starts.
pub fn from_bytes(bytes: &[u8], source: &str) -> Result<Loaded, CliError> {
    let base = EhaParams::nominal();
    let kinds = fault_kinds();
    let err = |e: ScenarioError| CliError::invalid(format!("{source}: {e}"));
    let scenario = Scenario::from_bytes(bytes, &limits(&base, &kinds)).map_err(err)?;
    let plant = scenario.plant_params(&base).map_err(err)?;
    let controller = scenario.controller_params(&base).map_err(err)?;
    // The plant's own travel may have been overridden: check the set points against it too.
    scenario.validate(&limits(&plant, &kinds)).map_err(err)?;
    let loaded = Loaded {
        scenario,
        source: source.to_string(),
        plant,
        controller,
        rate_ns: None,
    };
    let mut dry = loaded.clone();
    let timing = super::sim::resolve_timing(&mut dry)?;
    super::sim::InProcess::new(&dry, &timing)?;
    Ok(loaded)
}

/// Arguments of `eha check`.
#[derive(Debug, clap::Args)]
pub struct CheckArgs {
    /// Scenario file or built-in name, or a campaign file (a file with a `base` key; every entry is
    /// expanded and validated), to validate without running. Exactly what `eha sim`, `eha run`,
    /// `eha soak` and `eha campaign run` refuse is refused here, with the same message.
    pub scenario: String,
    /// Print the resolved scenario (every default filled in) as TOML.
    #[arg(long, conflicts_with = "json")]
    pub resolved: bool,
    /// Print the verdict as one JSON object (errors: one JSON object on stderr).
    #[arg(long)]
    pub json: bool,
}

/// Whether `arg` names a campaign file rather than a scenario: a readable TOML file whose top level has
/// `base` and no `duration_s`, or a built-in campaign's name.
fn is_campaign(arg: &str) -> bool {
    let path = Path::new(arg);
    if !path.is_file() {
        return super::campaign::spec::BUILTINS
            .iter()
            .any(|(n, _)| *n == arg)
            && !BUILTINS.iter().any(|(n, _)| *n == arg);
    }
    std::fs::read_to_string(path)
        .ok()
        .and_then(|t| toml::from_str::<toml::Table>(&t).ok())
        .is_some_and(|t| t.contains_key("base") && !t.contains_key("duration_s"))
}

/// `eha check FILE`: validates without running.
pub fn check(args: &CheckArgs) -> CliResult {
    if is_campaign(&args.scenario) {
        let c = super::campaign::spec::load(&args.scenario, None)?;
        if args.json {
            let v = serde_json::json!({
                "ok": true,
                "kind": "campaign",
                "source": c.source,
                "name": c.name,
                "entries": c.entries.len(),
                "base": c.base.scenario.name,
                "mode": c.mode.name(),
                "sha256": c.sha256,
            });
            println!("{v}");
        } else if args.resolved {
            return Err(CliError::invalid(format!(
                "{}: --resolved prints a scenario; this is a campaign (eha campaign run {} --dry-run lists its entries)",
                c.source, args.scenario
            )));
        } else {
            println!(
                "{}: ok: campaign '{}', {} {}, base '{}', mode {}",
                c.source,
                c.name,
                c.entries.len(),
                plural(c.entries.len(), "entry", "entries"),
                c.base.scenario.name,
                c.mode.name()
            );
        }
        return Ok(EXIT_OK);
    }
    let l = load(Some(&args.scenario))?;
    let s = &l.scenario;
    if args.resolved {
        print!("{}", s.to_toml());
    } else if args.json {
        let v = serde_json::json!({
            "ok": true,
            "kind": "scenario",
            "source": l.source,
            "name": s.name,
            "duration_s": s.duration_s,
            "segments": s.setpoint.segments.len(),
            "faults": s.faults.len(),
        });
        println!("{v}");
    } else {
        let n = s.setpoint.segments.len();
        let f = s.faults.len();
        println!(
            "{}: ok: scenario '{}', {} s, {n} set-point {}, {f} {}",
            l.source,
            s.name,
            s.duration_s,
            plural(n, "segment", "segments"),
            plural(f, "fault", "faults")
        );
    }
    Ok(EXIT_OK)
}

/// `one` or `many` by the count.
pub fn plural<'a>(n: usize, one: &'a str, many: &'a str) -> &'a str {
    if n == 1 {
        one
    } else {
        many
    }
}

/// Arguments of `eha scenarios`.
#[derive(Debug, clap::Args)]
pub struct ScenariosArgs {
    /// One JSON array of {name, description, duration_s}.
    #[arg(long)]
    pub json: bool,
}

#[derive(Serialize)]
struct Entry<'a> {
    name: &'a str,
    description: &'a str,
    duration_s: f64,
    /// The declared expectations, as the file writes them.
    expect: &'a rt_core::contract::scenario::Expect,
    /// The same in words (`none declared` when the run is only run).
    expectation: String,
}

/// A scenario's declared expectations in a few words: the bounds and the interlock's, or `none declared`.
pub fn expectation_words(e: &rt_core::contract::scenario::Expect) -> String {
    use rt_core::contract::scenario::InterlockExpectation as I;
    let mut parts = Vec::new();
    let mut bound = |name: &str, v: Option<f64>, unit: &str| {
        if let Some(v) = v {
            parts.push(format!("{name} <= {v} {unit}"));
        }
    };
    bound("steady-state error", e.steady_state_error_max_deg, "deg");
    bound("settling", e.settling_time_max_s, "s");
    bound("overshoot", e.overshoot_max_pct, "%");
    bound("hold error", e.hold_error_max_deg, "deg");
    bound("tracking RMS", e.tracking_rms_max_deg, "deg");
    bound("post-fault error", e.tolerated_error_max_deg, "deg");
    match e.interlock {
        I::None => parts.push("no trip".into()),
        I::Trip => {
            let mut t = "a trip".to_string();
            if let Some(l) = &e.trip_layer {
                t.push_str(&format!(" by the {l}"));
            }
            if let Some(n) = e.trip_within_ticks {
                t.push_str(&format!(
                    " within {n} {}",
                    plural(n as usize, "tick", "ticks")
                ));
            }
            parts.push(t);
        }
        I::Any => {}
    }
    if parts.is_empty() || (parts.len() == 1 && e.interlock == I::None) {
        if parts.is_empty() {
            return "none declared".into();
        }
        return "no trip (no bound declared)".into();
    }
    parts.join(", ")
}

/// `eha scenarios`: lists the built-in scenarios.
pub fn list(args: &ScenariosArgs) -> CliResult {
    let mut entries = Vec::new();
    for (name, text) in BUILTINS {
        let l = from_bytes(text.as_bytes(), &format!("built-in {name}"))?;
        entries.push((name.to_string(), l.scenario));
    }
    for c in super::fault_scenarios::CASES {
        let name = super::fault_scenarios::name_of(c.kind);
        let l = load(Some(&name))?;
        entries.push((name, l.scenario));
    }
    if args.json {
        let v: Vec<Entry<'_>> = entries
            .iter()
            .map(|(n, s)| Entry {
                name: n,
                description: &s.description,
                duration_s: s.duration_s,
                expect: &s.expect,
                expectation: expectation_words(&s.expect),
            })
            .collect();
        println!(
            "{}",
            serde_json::to_string_pretty(&v).map_err(|e| CliError::infra(e.to_string()))?
        );
    } else {
        for (n, s) in &entries {
            println!("{n:<34} {:>5} s  {}", s.duration_s, s.description);
            println!(
                "{:<34}          expects: {}",
                "",
                expectation_words(&s.expect)
            );
        }
    }
    Ok(EXIT_OK)
}

/// Arguments of `eha params`.
#[derive(Debug, clap::Args)]
pub struct ParamsArgs {
    /// The default parameters as one JSON object (the file's key tree, without its comments).
    #[arg(long)]
    pub json: bool,
}

/// `eha params`: prints the default parameter file.
pub fn params(args: &ParamsArgs) -> CliResult {
    if args.json {
        let v = serde_json::to_string_pretty(&EhaParams::nominal())
            .map_err(|e| CliError::infra(e.to_string()))?;
        println!("{v}");
    } else {
        print!("{DEFAULT_TOML}");
    }
    Ok(EXIT_OK)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_builtin_loads() {
        for (name, text) in BUILTINS {
            let l = from_bytes(text.as_bytes(), name).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(&l.scenario.name, name, "file name and scenario name agree");
        }
    }

    #[test]
    fn paper_case_is_the_papers() {
        let l = load(None).unwrap();
        let s = &l.scenario;
        assert_eq!(s.name, "paper-case");
        assert_eq!(
            (s.flight.altitude_m, s.flight.airspeed_kmh),
            (5000.0, 500.0)
        );
        assert_eq!(s.duration_s, 3.0);
        assert_eq!(s.setpoint_deg(0.1), 4.0);
        assert_eq!(s.setpoint_deg(0.2), 13.5);
        assert_eq!(s.setpoint_deg(2.0), 8.0);
    }

    fn bad(text: &str) -> String {
        from_bytes(text.as_bytes(), "bad.toml")
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn invalid_scenarios_name_the_field() {
        let base = "name = \"x\"\nduration_s = 1.0\n";
        let e = bad(&format!("{base}frobnicate = 3\n"));
        assert!(
            e.starts_with("bad.toml: line 3:") && e.contains("frobnicate"),
            "{e}"
        );
        let e = bad("name = \"x\"\nduration_s = \"long\"\n");
        assert!(e.contains("duration_s") || e.contains("line 2"), "{e}");
        let e = bad(&format!("{base}[flight]\naltitude_m = nan\n"));
        assert!(
            e.contains("flight.altitude_m") && e.contains("finite"),
            "{e}"
        );
        let e = bad(&format!("{base}[flight]\naltitude_m = 12000.0\n"));
        assert!(
            e.contains("flight.altitude_m") && e.contains("11000"),
            "{e}"
        );
        let e = bad("name = \"x\"\nduration_s = -1.0\n");
        assert!(
            e.contains("duration_s") && e.contains("out of range"),
            "{e}"
        );
        let e = bad(&format!(
            "{base}[[faults]]\nt_s = 0.5\nkind = \"gremlins\"\n"
        ));
        assert!(
            e.contains("faults[0].kind") && e.contains("gremlins") && e.contains("valid"),
            "{e}"
        );
        let e = bad(&format!(
            "{base}[setpoint]\nsegments = [{{ kind = \"step\", t_s = 0.5, target_deg = 45.0 }}]\n"
        ));
        assert!(
            e.contains("setpoint.segments[0].target_deg") && e.contains("30"),
            "{e}"
        );
        let e = bad("");
        assert!(e.contains("empty"), "{e}");
        let e = from_bytes(&[0xff, 0xfe, 0x00, 0x12], "bad.bin")
            .unwrap_err()
            .to_string();
        assert!(e.contains("bad.bin") && e.contains("UTF-8"), "{e}");
        let e = bad(&format!("{base}[params.plant.jack]\nbore_m = -1.0\n"));
        assert!(e.contains("jack.bore_m"), "{e}");
        let e = bad(&format!("{base}[params.plant.jack]\nbore_mm = 1.0\n"));
        assert!(e.contains("bore_mm"), "{e}");
        assert!(!e.contains('\n'), "one line: {e}");
    }
}
