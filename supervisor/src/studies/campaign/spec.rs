//! Campaign files (TOML, `supervisor/campaigns/README.md`): a base scenario times a list of faults
//! (kinds x magnitudes x injection times) times parameter sweeps or seeded Monte Carlo draws. Loading
//! parses the file (`deny_unknown_fields`), expands it into entries with stable ids (the index in the full
//! expansion) and a seed of their own derived from (campaign seed, id), and validates every entry's
//! scenario before anything runs: a bad entry is a one-line error (exit 2) naming the file, the entry, the
//! field and the valid range.

use std::path::{Path, PathBuf};

use plant_proc::faults::PlantFault;
use serde::Deserialize;
use sha2::{Digest, Sha256};

use super::super::scenarios::{self, Loaded};
use super::super::sim::{resolve_timing, InProcess};
use crate::error::CliError;

/// The built-in campaigns (name, file text), embedded from `supervisor/campaigns/`.
pub const BUILTINS: &[(&str, &str)] = &[
    (
        "catalogue",
        include_str!("../../../campaigns/catalogue.toml"),
    ),
    ("hang", include_str!("../../../campaigns/hang.toml")),
    ("kill", include_str!("../../../campaigns/kill.toml")),
    (
        "montecarlo",
        include_str!("../../../campaigns/montecarlo.toml"),
    ),
    (
        "nominal-tune",
        include_str!("../../../campaigns/nominal-tune.toml"),
    ),
    ("nominal", include_str!("../../../campaigns/nominal.toml")),
];

/// Scenario files the built-in campaigns name as their base (relative to the campaign folder).
const BUILTIN_BASES: &[(&str, &str)] = &[
    (
        "base-short.toml",
        include_str!("../../../campaigns/base-short.toml"),
    ),
    (
        "base-catalogue.toml",
        include_str!("../../../campaigns/base-catalogue.toml"),
    ),
    (
        "base-nominal.toml",
        include_str!("../../../campaigns/base-nominal.toml"),
    ),
];

/// The execution modes of a campaign's entries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// `eha sim` in this process, on N workers (the default).
    InProcess,
    /// `eha run --mode lockstep` per entry (the two processes, no wall clock), on N workers.
    Lockstep,
    /// `eha run --mode realtime` per entry, one at a time (they need the real-time CPU).
    Realtime,
}

impl Mode {
    pub fn parse(s: &str) -> Option<Mode> {
        match s {
            "in-process" => Some(Mode::InProcess),
            "lockstep" => Some(Mode::Lockstep),
            "realtime" => Some(Mode::Realtime),
            _ => None,
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            Mode::InProcess => "in-process",
            Mode::Lockstep => "lockstep",
            Mode::Realtime => "realtime",
        }
    }
}

pub const MODES: &str = "in-process, lockstep, realtime";

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CampaignFile {
    name: String,
    #[serde(default)]
    description: String,
    base: String,
    #[serde(default = "one")]
    seed: u64,
    #[serde(default)]
    mode: Option<String>,
    #[serde(default)]
    tolerated_error_max_deg: Option<f64>,
    #[serde(default)]
    faults: Vec<FaultGroup>,
    #[serde(default)]
    sweep: Vec<Sweep>,
    #[serde(default)]
    montecarlo: Option<MonteCarlo>,
}

fn one() -> u64 {
    1
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FaultGroup {
    kind: String,
    #[serde(default = "unit_magnitude")]
    magnitudes: Vec<f64>,
    #[serde(default)]
    times_s: Vec<f64>,
    #[serde(default)]
    random_times: Option<RandomTimes>,
    #[serde(default)]
    duration_s: Option<f64>,
    /// The outcomes this group's entries expect (default: detected or tolerated).
    #[serde(default)]
    expect: Option<Vec<String>>,
}

fn unit_magnitude() -> Vec<f64> {
    vec![1.0]
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RandomTimes {
    count: u32,
    from_s: f64,
    to_s: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Sweep {
    path: String,
    values: Vec<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct MonteCarlo {
    draws: u32,
    vars: Vec<McVar>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct McVar {
    path: String,
    dist: Dist,
    #[serde(default)]
    lo: Option<f64>,
    #[serde(default)]
    hi: Option<f64>,
    #[serde(default)]
    mean: Option<f64>,
    #[serde(default)]
    sd: Option<f64>,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "snake_case")]
enum Dist {
    Uniform,
    Normal,
}

/// One fault of an entry.
#[derive(Debug, Clone, PartialEq)]
pub struct FaultPoint {
    /// The index of its `[[faults]]` group.
    pub group: usize,
    pub kind: String,
    pub magnitude: f64,
    pub t_s: f64,
    pub duration_s: Option<f64>,
    /// The outcomes the entry expects (its group's `expect`, default [`DEFAULT_FAULT_EXPECT`]).
    pub expect: Vec<String>,
}

/// The outcomes a fault entry may expect (`[[faults]] expect`).
pub const FAULT_OUTCOMES: [&str; 4] = ["detected", "tolerated", "missed", "false_trip"];

/// What a fault entry expects when its group says nothing: the fault is handled, by a trip at or after
/// the injection or by staying within the tolerated bound without one.
pub const DEFAULT_FAULT_EXPECT: [&str; 2] = ["detected", "tolerated"];

/// What an entry without a fault expects: no trip, and its scenario's own expectations not failed.
pub const NO_FAULT_EXPECT: &str = "nominal";

/// One entry of the expansion, validated and ready to run.
#[derive(Debug, Clone)]
pub struct Entry {
    /// Index in the full expansion (stable: shards compute the same entry as the unsharded run).
    pub id: usize,
    pub fault: Option<FaultPoint>,
    /// Swept and drawn values, in the file's order (sweeps first, then Monte Carlo variables).
    pub params: Vec<(String, f64)>,
    /// The entry's own seed (its scenario's `seed`), from (campaign seed, id).
    pub seed: u64,
    /// The outcomes the entry expects: its fault group's `expect`, or [`NO_FAULT_EXPECT`] without a fault.
    pub expect: Vec<String>,
    /// The entry's scenario, resolved and validated.
    pub loaded: Loaded,
}

/// A loaded, expanded, validated campaign.
#[derive(Debug, Clone)]
pub struct Campaign {
    pub name: String,
    pub description: String,
    /// Where it came from: a path or `built-in NAME`.
    pub source: String,
    /// The file's text (copied to the output directory).
    pub text: String,
    pub seed: u64,
    pub mode: Mode,
    /// The bound on the controlled variable's error after a fault for a `tolerated` outcome, deg.
    pub tolerated_error_max_deg: f64,
    /// The base scenario, resolved.
    pub base: Loaded,
    pub entries: Vec<Entry>,
    /// The names of the swept / drawn paths (the parameter columns of the results).
    pub param_paths: Vec<String>,
    /// sha256 of everything that decides the rows: the mode, the bound, every entry's resolved scenario.
    pub sha256: String,
}

/// The bound for `tolerated` when neither the campaign nor the base scenario gives one, deg.
pub const DEFAULT_TOLERATED_ERROR_DEG: f64 = 1.0;

/// The largest expansion accepted.
pub const MAX_ENTRIES: usize = 1_000_000;

/// SplitMix64: the campaign's one pseudo-random generator (stable across builds and machines).
#[derive(Debug, Clone)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    pub fn new(seed: u64) -> Self {
        SplitMix64(seed)
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
    /// Standard normal (Box-Muller, libm: the same digits everywhere).
    pub fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.unit();
        let u2 = self.unit();
        libm::sqrt(-2.0 * libm::log(u1)) * libm::cos(2.0 * std::f64::consts::PI * u2)
    }
}

/// A stream seed from the campaign seed, a purpose tag and an index.
fn stream(seed: u64, tag: u64, index: u64) -> u64 {
    let mut g = SplitMix64::new(seed ^ tag.rotate_left(17));
    let a = g.next_u64();
    SplitMix64::new(a ^ index).next_u64()
}

const TAG_ENTRY: u64 = 0x0065_6e74_7279;
const TAG_TIMES: u64 = 0x0074_696d_6573;
const TAG_MC: u64 = 0x6d63;

/// The seed of entry `id`: 53 bits, so it is exact in TOML, JSON and CSV.
pub fn entry_seed(campaign_seed: u64, id: usize) -> u64 {
    stream(campaign_seed, TAG_ENTRY, id as u64) & ((1u64 << 53) - 1)
}

/// Loads `arg`: a file when it names an existing path or ends in `.toml`, else a built-in campaign.
pub fn load(arg: &str, mode_override: Option<&str>) -> Result<Campaign, CliError> {
    let path = Path::new(arg);
    if path.exists() || arg.ends_with(".toml") || arg.contains('/') {
        let bytes = std::fs::read(path)
            .map_err(|e| CliError::invalid(format!("{arg}: cannot read the campaign: {e}")))?;
        let text = String::from_utf8(bytes)
            .map_err(|_| CliError::invalid(format!("{arg}: not a UTF-8 text file")))?;
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        return from_text(&text, arg, BaseFrom::Dir(dir), mode_override);
    }
    match BUILTINS.iter().find(|(n, _)| *n == arg) {
        Some((name, text)) => from_text(
            text,
            &format!("built-in campaign {name}"),
            BaseFrom::Builtin,
            mode_override,
        ),
        None => Err(CliError::invalid(format!(
            "{arg}: no such campaign file or built-in campaign (built-ins: {})",
            BUILTINS.iter().map(|b| b.0).collect::<Vec<_>>().join(", ")
        ))),
    }
}

/// Where a campaign's relative base path is looked up.
pub enum BaseFrom {
    Dir(PathBuf),
    Builtin,
}

fn load_base(base: &str, from: &BaseFrom, src: &str) -> Result<Loaded, CliError> {
    let is_file = base.ends_with(".toml") || base.contains('/');
    if !is_file {
        return scenarios::load(Some(base))
            .map_err(|e| CliError::invalid(format!("{src}: `base`: {e}")));
    }
    match from {
        BaseFrom::Dir(dir) => {
            let p = dir.join(base);
            let bytes = std::fs::read(&p).map_err(|e| {
                CliError::invalid(format!(
                    "{src}: `base` = {base:?}: cannot read {}: {e}",
                    p.display()
                ))
            })?;
            scenarios::from_bytes(&bytes, &p.display().to_string())
        }
        BaseFrom::Builtin => match BUILTIN_BASES.iter().find(|(n, _)| *n == base) {
            Some((n, text)) => scenarios::from_bytes(text.as_bytes(), &format!("built-in {n}")),
            None => Err(CliError::invalid(format!(
                "{src}: `base` = {base:?}: not a built-in base"
            ))),
        },
    }
}

fn finite_in(src: &str, field: &str, v: f64, lo: f64, hi: f64) -> Result<(), CliError> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err(CliError::invalid(format!(
            "{src}: `{field}` = {v}: out of range (valid {lo} to {hi})"
        )))
    }
}

/// Parses, expands and validates a campaign's text; `src` names it in errors.
pub fn from_text(
    text: &str,
    src: &str,
    base_from: BaseFrom,
    mode_override: Option<&str>,
) -> Result<Campaign, CliError> {
    if text.trim().is_empty() {
        return Err(CliError::invalid(format!(
            "{src}: empty file (a campaign needs at least `name` and `base`)"
        )));
    }
    let f: CampaignFile = toml::from_str(text).map_err(|e| {
        let line = e.span().map_or(0, |s| {
            text[..s.start.min(text.len())].matches('\n').count() + 1
        });
        CliError::invalid(format!(
            "{src}: line {line}: {}",
            e.message().replace('\n', " ")
        ))
    })?;
    if f.name.is_empty()
        || f.name.len() > 40
        || !f
            .name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
    {
        return Err(CliError::invalid(format!(
            "{src}: `name` = {:?}: 1 to 40 letters, digits, '-' or '_'",
            f.name
        )));
    }
    if f.seed >= 1u64 << 53 {
        return Err(CliError::invalid(format!(
            "{src}: `seed` = {}: out of range (valid 0 to 2^53 - 1)",
            f.seed
        )));
    }
    let mode_text = mode_override.or(f.mode.as_deref()).unwrap_or("in-process");
    let mode = Mode::parse(mode_text).ok_or_else(|| {
        let what = if mode_override.is_some() {
            "--mode".to_string()
        } else {
            format!("{src}: `mode`")
        };
        CliError::invalid(format!(
            "{what} = {mode_text:?}: unknown mode (valid: {MODES})"
        ))
    })?;
    let base = load_base(&f.base, &base_from, src)?;
    let duration = base.scenario.duration_s;
    let tolerated = match f.tolerated_error_max_deg {
        Some(v) => {
            finite_in(src, "tolerated_error_max_deg", v, 1e-9, 90.0)?;
            v
        }
        None => base
            .scenario
            .expect
            .tolerated_error_max_deg
            .unwrap_or(DEFAULT_TOLERATED_ERROR_DEG),
    };

    // Fault points: every group's magnitudes x times.
    let kinds = scenarios::fault_kinds();
    let mut fault_points: Vec<Option<FaultPoint>> = Vec::new();
    for (gi, g) in f.faults.iter().enumerate() {
        let at = |x: &str| format!("faults[{gi}].{x}");
        if !kinds.contains(&g.kind.as_str()) {
            return Err(CliError::invalid(format!(
                "{src}: `{}` = {:?}: unknown fault kind (valid: {})",
                at("kind"),
                g.kind,
                kinds.join(", ")
            )));
        }
        if g.magnitudes.is_empty() {
            return Err(CliError::invalid(format!(
                "{src}: `{}`: empty (give at least one magnitude)",
                at("magnitudes")
            )));
        }
        if let Ok(pf) = g.kind.parse::<PlantFault>() {
            let spec = pf.magnitude_spec();
            for (mi, m) in g.magnitudes.iter().enumerate() {
                if !spec.accepts(*m) {
                    return Err(CliError::invalid(format!(
                        "{src}: `{}[{mi}]` = {m}: invalid for {} (valid: {spec})",
                        at("magnitudes"),
                        g.kind
                    )));
                }
            }
        }
        let mut times = g.times_s.clone();
        if let Some(r) = &g.random_times {
            finite_in(src, &at("random_times.count"), f64::from(r.count), 1.0, 1e6)?;
            finite_in(src, &at("random_times.from_s"), r.from_s, 0.0, duration)?;
            finite_in(src, &at("random_times.to_s"), r.to_s, r.from_s, duration)?;
            let mut g = SplitMix64::new(stream(f.seed, TAG_TIMES, gi as u64));
            for _ in 0..r.count {
                let t = r.from_s + g.unit() * (r.to_s - r.from_s);
                // Microseconds: readable in the results, exact in every format; runs round to the tick.
                times.push(libm::round(t * 1e6) / 1e6);
            }
        }
        if times.is_empty() {
            return Err(CliError::invalid(format!(
                "{src}: `{}`: no injection time (give `times_s` or `random_times`)",
                at("times_s")
            )));
        }
        for (ti, t) in g.times_s.iter().enumerate() {
            finite_in(src, &format!("{}[{ti}]", at("times_s")), *t, 0.0, duration)?;
        }
        if let Some(d) = g.duration_s {
            finite_in(src, &at("duration_s"), d, 1e-6, 86_400.0)?;
        }
        let expect: Vec<String> = match &g.expect {
            None => DEFAULT_FAULT_EXPECT.iter().map(|s| s.to_string()).collect(),
            Some(v) if v.is_empty() => {
                return Err(CliError::invalid(format!(
                    "{src}: `{}`: empty (give at least one of: {})",
                    at("expect"),
                    FAULT_OUTCOMES.join(", ")
                )))
            }
            Some(v) => {
                for (ei, o) in v.iter().enumerate() {
                    if !FAULT_OUTCOMES.contains(&o.as_str()) {
                        return Err(CliError::invalid(format!(
                            "{src}: `{}[{ei}]` = {o:?}: not an outcome of a fault entry (valid: {})",
                            at("expect"),
                            FAULT_OUTCOMES.join(", ")
                        )));
                    }
                }
                // In the outcomes' order, once each: the same expectation reads (and hashes) the same.
                FAULT_OUTCOMES
                    .iter()
                    .filter(|o| v.iter().any(|x| x == *o))
                    .map(|o| o.to_string())
                    .collect()
            }
        };
        for &m in &g.magnitudes {
            for &t in &times {
                fault_points.push(Some(FaultPoint {
                    group: gi,
                    kind: g.kind.clone(),
                    magnitude: m,
                    t_s: t,
                    duration_s: g.duration_s,
                    expect: expect.clone(),
                }));
            }
        }
    }
    if fault_points.is_empty() {
        fault_points.push(None);
    }

    // Variation points: the sweeps' cartesian product, times the Monte Carlo draws.
    let mut param_paths = Vec::new();
    let mut points: Vec<Vec<f64>> = vec![Vec::new()];
    for (si, s) in f.sweep.iter().enumerate() {
        check_path(src, &format!("sweep[{si}].path"), &s.path, &base)?;
        if s.values.is_empty() {
            return Err(CliError::invalid(format!(
                "{src}: `sweep[{si}].values`: empty (give at least one value)"
            )));
        }
        for (vi, v) in s.values.iter().enumerate() {
            finite_in(src, &format!("sweep[{si}].values[{vi}]"), *v, -1e300, 1e300)?;
        }
        param_paths.push(s.path.clone());
        points = points
            .iter()
            .flat_map(|p| {
                s.values.iter().map(move |v| {
                    let mut q = p.clone();
                    q.push(*v);
                    q
                })
            })
            .collect();
    }
    if let Some(mc) = &f.montecarlo {
        finite_in(src, "montecarlo.draws", f64::from(mc.draws), 1.0, 1e6)?;
        if mc.vars.is_empty() {
            return Err(CliError::invalid(format!(
                "{src}: `montecarlo.vars`: empty (give at least one variable)"
            )));
        }
        for (vi, v) in mc.vars.iter().enumerate() {
            let at = |x: &str| format!("montecarlo.vars[{vi}].{x}");
            check_path(src, &at("path"), &v.path, &base)?;
            match v.dist {
                Dist::Uniform => {
                    let (Some(lo), Some(hi)) = (v.lo, v.hi) else {
                        return Err(CliError::invalid(format!(
                            "{src}: `{}`: a uniform variable needs `lo` and `hi`",
                            at("dist")
                        )));
                    };
                    finite_in(src, &at("lo"), lo, -1e300, 1e300)?;
                    finite_in(src, &at("hi"), hi, lo, 1e300)?;
                }
                Dist::Normal => {
                    let (Some(mean), Some(sd)) = (v.mean, v.sd) else {
                        return Err(CliError::invalid(format!(
                            "{src}: `{}`: a normal variable needs `mean` and `sd` (and optional `lo`, `hi`)",
                            at("dist")
                        )));
                    };
                    finite_in(src, &at("mean"), mean, -1e300, 1e300)?;
                    finite_in(src, &at("sd"), sd, 0.0, 1e300)?;
                    if let Some(lo) = v.lo {
                        finite_in(src, &at("lo"), lo, -1e300, mean)?;
                    }
                    if let Some(hi) = v.hi {
                        finite_in(src, &at("hi"), hi, mean, 1e300)?;
                    }
                }
            }
            param_paths.push(v.path.clone());
        }
        let mut drawn = Vec::new();
        for d in 0..mc.draws {
            let mut g = SplitMix64::new(stream(f.seed, TAG_MC, u64::from(d)));
            let values: Vec<f64> = mc.vars.iter().map(|v| draw(v, &mut g)).collect();
            drawn.push(values);
        }
        points = points
            .iter()
            .flat_map(|p| {
                drawn.iter().map(move |d| {
                    let mut q = p.clone();
                    q.extend_from_slice(d);
                    q
                })
            })
            .collect();
    }

    let total = fault_points.len().saturating_mul(points.len());
    if total > MAX_ENTRIES {
        return Err(CliError::invalid(format!(
            "{src}: {total} entries: too many (valid up to {MAX_ENTRIES}; split the campaign)"
        )));
    }
    let base_table: toml::Table = toml::from_str(&base.scenario.to_toml()).map_err(|e| {
        CliError::infra(format!("{src}: resolved base scenario does not parse: {e}"))
    })?;
    let mut entries = Vec::with_capacity(total);
    let mut hasher = Sha256::new();
    hasher.update(format!(
        "eha-campaign-v1\nmode {}\ntolerated {tolerated}\n",
        mode.name()
    ));
    for fp in &fault_points {
        for p in &points {
            let id = entries.len();
            let seed = entry_seed(f.seed, id);
            let params: Vec<(String, f64)> =
                param_paths.iter().cloned().zip(p.iter().copied()).collect();
            let what = describe(fp.as_ref(), &params);
            let esrc = format!("{src}: entry {id} ({what})");
            let table = entry_table(
                &base_table,
                &f.name,
                id,
                seed,
                fp.as_ref(),
                &params,
                tolerated,
            )
            .map_err(|e| CliError::invalid(format!("{esrc}: {e}")))?;
            let text =
                toml::to_string(&table).map_err(|e| CliError::invalid(format!("{esrc}: {e}")))?;
            let mut loaded = scenarios::from_bytes(text.as_bytes(), &esrc)?;
            // What `eha sim` would refuse at start (timing, plant fault magnitudes, the trim) is refused now.
            let mut probe = loaded.clone();
            let timing = resolve_timing(&mut probe)?;
            InProcess::new(&probe, &timing)?;
            if let Some(f) = fp {
                check_overrun_grace(&esrc, f, &probe.scenario, timing.period_ns, timing.ticks)?;
            }
            loaded.source = format!("{} entry {id}", src);
            let expect = fp
                .as_ref()
                .map_or_else(|| vec![NO_FAULT_EXPECT.to_string()], |f| f.expect.clone());
            hasher.update(format!("entry {id}\nexpect {}\n", expect.join("|")).as_bytes());
            hasher.update(text.as_bytes());
            entries.push(Entry {
                id,
                fault: fp.clone(),
                params,
                seed,
                expect,
                loaded,
            });
        }
    }
    Ok(Campaign {
        name: f.name,
        description: f.description,
        source: src.to_string(),
        text: text.to_string(),
        seed: f.seed,
        mode,
        tolerated_error_max_deg: tolerated,
        base,
        entries,
        param_paths,
        sha256: crate::outputs::hash::to_hex(&hasher.finalize()),
    })
}

/// The campaign hash of `campaign_sha256` run at `--rate` (base period `period_ns`): the rate decides every
/// row, so shards run at different rates are different campaigns (`eha campaign merge` refuses to join them).
/// A campaign run without `--rate` keeps its hash.
pub fn sha256_at_rate(campaign_sha256: &str, period_ns: u64) -> String {
    let mut hasher = Sha256::new();
    hasher.update(
        format!(
            "{campaign_sha256}
period_ns {period_ns}
"
        )
        .as_bytes(),
    );
    crate::outputs::hash::to_hex(&hasher.finalize())
}

/// Refuses an `overrun_storm` no layer can see: the supervisor's overrun policy decides nothing during its
/// grace period (`interlock.overrun_grace_ms`, misses there count in no window), and a storm of every m-th
/// tick with m >= 2 never gives the plant's command watchdog two late commands in a row. A storm whose
/// counted misses would all fall inside the grace (or past the end of the run) is therefore undetectable by
/// construction: a campaign would call it `tolerated` and learn nothing. (m = 1, every tick late, is the
/// plant watchdog's to catch and is accepted.)
fn check_overrun_grace(
    esrc: &str,
    f: &FaultPoint,
    s: &rt_core::contract::scenario::Scenario,
    period_ns: u64,
    ticks: u64,
) -> Result<(), CliError> {
    use rt_core::contract::interlock::ms_to_ticks;
    use rt_core::contract::process_faults::{ProcessFaultKind, ProcessFaultPlan};
    if f.kind != ProcessFaultKind::OverrunStorm.name() || f.magnitude < 2.0 {
        return Ok(());
    }
    // The campaign's fault alone, planned as the run plans it (its default span included).
    let mut one = s.clone();
    one.faults.retain(|x| {
        x.kind == f.kind
            && x.t_s == f.t_s
            && x.magnitude == f.magnitude
            && x.duration_s == f.duration_s
    });
    one.faults.truncate(1);
    let plan = ProcessFaultPlan::from_scenario(&one, period_ns)
        .map_err(|e| CliError::invalid(format!("{esrc}: {e}")))?;
    let Some(p) = plan.faults().first() else {
        return Ok(());
    };
    let grace_ms = s.interlock.overrun_grace_ms;
    // As the overrun monitor counts it: no grace at 0 ms, else at least one tick.
    let grace = if grace_ms == 0 {
        0
    } else {
        ms_to_ticks(grace_ms, period_ns)
    };
    let m = p.magnitude as u64;
    let stop = p.end.min(ticks);
    let from = p.tick.max(grace);
    // The first miss at or after `from`: the storm misses on ticks tick, tick + m, ...
    let first_counted = p.tick + (from - p.tick).div_ceil(m) * m;
    if first_counted < stop {
        return Ok(());
    }
    let field = format!("faults[{}]", f.group);
    let end_s = (stop as f64 * period_ns as f64) / 1e9;
    let grace_s = f64::from(grace_ms) * 1e-3;
    let valid = if s.duration_s <= grace_s {
        format!(
            "none in this base: its {} s run ends inside the grace; lengthen the base's duration_s past \
             {grace_s} s or lower interlock.overrun_grace_ms",
            s.duration_s
        )
    } else {
        format!(
            "a storm with misses from {grace_s} s to the run's end at {} s; inject it later or make it \
             last longer",
            s.duration_s
        )
    };
    Err(CliError::invalid(format!(
        "{esrc}: `{field}`: overrun_storm from {} s to {end_s} s cannot be detected: its misses all fall \
         inside the overrun grace (interlock.overrun_grace_ms = {grace_ms}: the overrun policy decides \
         nothing in the first {grace_s} s) or after the run's end, and a miss every {m} ticks never gives \
         the plant's watchdog two late commands in a row (valid: {valid})",
        f.t_s,
    )))
}

fn draw(v: &McVar, g: &mut SplitMix64) -> f64 {
    match v.dist {
        Dist::Uniform => {
            let (lo, hi) = (v.lo.unwrap_or(0.0), v.hi.unwrap_or(1.0));
            lo + g.unit() * (hi - lo)
        }
        Dist::Normal => {
            let (mean, sd) = (v.mean.unwrap_or(0.0), v.sd.unwrap_or(0.0));
            let lo = v.lo.unwrap_or(f64::NEG_INFINITY);
            let hi = v.hi.unwrap_or(f64::INFINITY);
            // Truncated by rejection; after 1000 rejections (a bound far inside the tails) the mean.
            for _ in 0..1000 {
                let x = mean + sd * g.normal();
                if x >= lo && x <= hi {
                    return x;
                }
            }
            mean
        }
    }
}

/// A short description of an entry for messages: `pump_leakage_growth x 5 at 0.15 s, flight.airspeed_kmh = 300`.
pub fn describe(fp: Option<&FaultPoint>, params: &[(String, f64)]) -> String {
    let mut parts = Vec::new();
    match fp {
        Some(f) => parts.push(format!(
            "{} magnitude {} at {} s",
            f.kind, f.magnitude, f.t_s
        )),
        None => parts.push("no fault".to_string()),
    }
    for (p, v) in params {
        parts.push(format!("{p} = {v}"));
    }
    parts.join(", ")
}

/// A path may name a key of the resolved scenario (`flight.airspeed_kmh`, `setpoint.initial_deg`) or any
/// key under `params.plant.` / `params.controller.` (checked by the scenario's validation).
fn check_path(src: &str, field: &str, path: &str, base: &Loaded) -> Result<(), CliError> {
    let bad = |why: &str| {
        CliError::invalid(format!(
            "{src}: `{field}` = {path:?}: {why} (valid: a number key of the resolved scenario, e.g. \
             flight.airspeed_kmh, setpoint.initial_deg, or params.plant.SECTION.KEY / \
             params.controller.SECTION.KEY from `eha params`)"
        ))
    };
    let parts: Vec<&str> = path.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(bad("empty path component"));
    }
    if parts[0] == "params" {
        if parts.len() != 4 || (parts[1] != "plant" && parts[1] != "controller") {
            return Err(bad("not a parameter key"));
        }
        return Ok(());
    }
    if matches!(parts[0], "faults" | "name" | "seed" | "description") {
        return Err(bad("not sweepable"));
    }
    let table: toml::Table = toml::from_str(&base.scenario.to_toml()).unwrap_or_default();
    let mut cur = toml::Value::Table(table);
    for p in &parts {
        cur = match &cur {
            toml::Value::Array(a) => match p.parse::<usize>() {
                Ok(i) if i < a.len() => a[i].clone(),
                Ok(i) => {
                    return Err(bad(&format!(
                        "index {i} out of range (the base scenario's array has {} element(s))",
                        a.len()
                    )))
                }
                Err(_) => return Err(bad(&format!("{p} is not an array index"))),
            },
            _ => match cur.get(*p) {
                Some(v) => v.clone(),
                None => return Err(bad("no such key in the base scenario")),
            },
        };
    }
    if !(cur.is_float() || cur.is_integer()) {
        return Err(bad("not a number"));
    }
    Ok(())
}

fn set_path(table: &mut toml::Table, path: &str, value: f64) -> Result<(), String> {
    let mut root = toml::Value::Table(std::mem::take(table));
    let r = set_value(&mut root, path, value);
    if let toml::Value::Table(t) = root {
        *table = t;
    }
    r
}

/// The element `p` of `v`: a table's key (created as a table when missing) or an array's index.
fn child<'a>(v: &'a mut toml::Value, p: &str, path: &str) -> Result<&'a mut toml::Value, String> {
    match v {
        toml::Value::Table(t) => Ok(t
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()))),
        toml::Value::Array(a) => {
            let n = a.len();
            let i: usize = p
                .parse()
                .map_err(|_| format!("`{path}`: {p} is not an array index"))?;
            a.get_mut(i)
                .ok_or_else(|| format!("`{path}`: index {i} out of range (the array has {n})"))
        }
        _ => Err(format!("`{path}`: {p} is not in a table or an array")),
    }
}

fn set_value(root: &mut toml::Value, path: &str, value: f64) -> Result<(), String> {
    let parts: Vec<&str> = path.split('.').collect();
    let Some((last, inner)) = parts.split_last() else {
        return Err(format!("`{path}`: empty path"));
    };
    let mut cur = root;
    for p in inner {
        cur = child(cur, p, path)?;
    }
    let leaf = child(cur, last, path)?;
    *leaf = match leaf {
        toml::Value::Integer(_) if value.fract() == 0.0 && value.abs() < 9e15 => {
            toml::Value::Integer(value as i64)
        }
        toml::Value::Integer(_) => {
            return Err(format!("`{path}` = {value}: must be an integer"));
        }
        _ => toml::Value::Float(value),
    };
    Ok(())
}

fn entry_table(
    base: &toml::Table,
    campaign: &str,
    id: usize,
    seed: u64,
    fp: Option<&FaultPoint>,
    params: &[(String, f64)],
    tolerated: f64,
) -> Result<toml::Table, String> {
    let mut t = base.clone();
    t.insert(
        "name".into(),
        toml::Value::String(format!("{campaign}-{id:06}")),
    );
    t.insert("seed".into(), toml::Value::Integer(seed as i64));
    for (p, v) in params {
        set_path(&mut t, p, *v)?;
    }
    if let Some(f) = fp {
        let mut ft = toml::Table::new();
        ft.insert("t_s".into(), toml::Value::Float(f.t_s));
        ft.insert("kind".into(), toml::Value::String(f.kind.clone()));
        ft.insert("magnitude".into(), toml::Value::Float(f.magnitude));
        if let Some(d) = f.duration_s {
            ft.insert("duration_s".into(), toml::Value::Float(d));
        }
        let faults = t
            .entry("faults")
            .or_insert_with(|| toml::Value::Array(Vec::new()));
        match faults {
            toml::Value::Array(a) => a.push(toml::Value::Table(ft)),
            _ => return Err("`faults` is not an array".into()),
        }
        // A fault entry is judged by the campaign's outcome (detected, tolerated, missed, ...), not by the
        // base's no-trip expectation: any interlock outcome lets the run finish its evaluation.
        let expect = t
            .entry("expect")
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        if let toml::Value::Table(e) = expect {
            e.insert("interlock".into(), toml::Value::String("any".into()));
            e.insert(
                "tolerated_error_max_deg".into(),
                toml::Value::Float(tolerated),
            );
        }
    }
    Ok(t)
}

/// A shard: `I/N`, 1-based.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    pub fn parse(s: &str) -> Result<Shard, CliError> {
        let bad = || {
            CliError::invalid(format!(
                "--shard {s}: expected I/N with 1 <= I <= N <= 100000 (e.g. 1/4)"
            ))
        };
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let index: usize = i.trim().parse().map_err(|_| bad())?;
        let count: usize = n.trim().parse().map_err(|_| bad())?;
        if index < 1 || index > count || count > 100_000 {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
    /// Entry `id` belongs to this shard (round robin: neighbouring entries, often the same fault kind,
    /// spread over the shards, which balances their run times).
    pub fn owns(&self, id: usize) -> bool {
        id % self.count == self.index - 1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Campaign, String> {
        from_text(text, "c.toml", BaseFrom::Builtin, None).map_err(|e| e.to_string())
    }

    #[test]
    fn builtins_expand_and_validate() {
        for (name, text) in BUILTINS {
            let c = from_text(text, name, BaseFrom::Builtin, None)
                .unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(&c.name, name);
            assert!(!c.entries.is_empty());
        }
        let cat = load("catalogue", None).unwrap();
        let mut kinds: Vec<&str> = cat
            .entries
            .iter()
            .filter_map(|e| e.fault.as_ref().map(|f| f.kind.as_str()))
            .collect();
        kinds.dedup();
        assert_eq!(
            kinds,
            scenarios::fault_kinds(),
            "every kind of the catalogue"
        );
        let kill = load("kill", None).unwrap();
        assert_eq!(kill.entries.len(), 100);
        assert_eq!(kill.mode, Mode::Realtime);
    }

    #[test]
    fn expansion_is_stable_and_seeded() {
        let text = "name = \"x\"\nbase = \"base-short.toml\"\nseed = 7\n\
                    [[faults]]\nkind = \"gust\"\nmagnitudes = [100.0, 200.0]\n\
                    random_times = { count = 3, from_s = 0.1, to_s = 0.2 }\n\
                    [[sweep]]\npath = \"flight.airspeed_kmh\"\nvalues = [300.0, 400.0]\n";
        let a = parse(text).unwrap();
        let b = parse(text).unwrap();
        assert_eq!(a.entries.len(), 2 * 3 * 2);
        assert_eq!(a.sha256, b.sha256);
        for (x, y) in a.entries.iter().zip(&b.entries) {
            assert_eq!(
                (x.id, x.seed, &x.fault, &x.params),
                (y.id, y.seed, &y.fault, &y.params)
            );
        }
        let e = &a.entries[3];
        assert_eq!(e.loaded.scenario.flight.airspeed_kmh, 400.0);
        assert_eq!(e.loaded.scenario.seed, entry_seed(7, 3));
        let t = e.fault.as_ref().unwrap().t_s;
        assert!((0.1..=0.2).contains(&t));
        let c = parse(&text.replace("seed = 7", "seed = 8")).unwrap();
        assert_ne!(a.sha256, c.sha256);
        // The rate is part of the campaign: two rates, two hashes, neither the plain one.
        let (r1, r2) = (
            sha256_at_rate(&a.sha256, 50_000),
            sha256_at_rate(&a.sha256, 20_000),
        );
        assert!(r1 != r2 && r1 != a.sha256 && r1.len() == 64);
    }

    #[test]
    fn array_index_paths_sweep_a_segment_and_name_an_index_out_of_range() {
        let c = load("nominal-tune", None).unwrap();
        assert_eq!(c.entries.len(), 200);
        for e in &c.entries {
            let s = &e.loaded.scenario;
            let target = e
                .params
                .iter()
                .find(|(p, _)| p == "setpoint.segments.0.target_deg")
                .map(|(_, v)| *v)
                .unwrap();
            assert!((4.0..=13.5).contains(&target));
            assert_eq!(
                s.setpoint_deg(0.9),
                target,
                "the step's target is the drawn one"
            );
        }
        let text = "name = \"x\"\nbase = \"base-nominal.toml\"\n\
                    [[sweep]]\npath = \"setpoint.segments.3.target_deg\"\nvalues = [5.0]\n";
        let e = parse(text).unwrap_err();
        assert!(
            e.contains("setpoint.segments.3.target_deg") && e.contains("index 3 out of range"),
            "{e}"
        );
        // The monitors' thresholds sweep as `interlock.*`.
        let text = "name = \"x\"\nbase = \"base-nominal.toml\"\n\
                    [[sweep]]\npath = \"interlock.position_disagreement_max_deg\"\nvalues = [0.1, 0.3]\n";
        let c = parse(text).unwrap();
        assert_eq!(
            c.entries[1]
                .loaded
                .scenario
                .interlock
                .position_disagreement_max_deg,
            0.3
        );
    }

    #[test]
    fn bad_campaigns_name_the_field() {
        let base = "name = \"x\"\nbase = \"base-short.toml\"\n";
        let cases = [
            (format!("{base}frobnicate = 1\n"), "frobnicate"),
            (
                format!("{base}[[faults]]\nkind = \"gremlins\"\ntimes_s = [0.1]\n"),
                "faults[0].kind",
            ),
            (
                format!("{base}[[faults]]\nkind = \"dc_bus_sag\"\nmagnitudes = [2.0]\ntimes_s = [0.1]\n"),
                "faults[0].magnitudes[0]",
            ),
            (
                format!("{base}[[faults]]\nkind = \"gust\"\ntimes_s = [99.0]\n"),
                "faults[0].times_s[0]",
            ),
            (
                format!("{base}[[sweep]]\npath = \"flight.airspeed_kmh\"\nvalues = [9000.0]\n"),
                "flight.airspeed_kmh",
            ),
            (
                format!("{base}[[sweep]]\npath = \"flight.nope\"\nvalues = [1.0]\n"),
                "sweep[0].path",
            ),
            (
                format!("{base}[[sweep]]\npath = \"params.plant.pump.nope_m\"\nvalues = [1.0]\n"),
                "nope_m",
            ),
            (format!("{base}mode = \"fast\"\n"), "mode"),
            ("name = \"x\"\nbase = \"nope-scenario\"\n".to_string(), "base"),
        ];
        for (text, needle) in cases {
            let e = parse(&text).unwrap_err();
            assert!(e.starts_with("c.toml"), "{e}");
            assert!(e.contains(needle), "{needle}: {e}");
            assert!(!e.contains('\n'), "one line: {e}");
        }
    }

    #[test]
    fn overrun_storm_inside_the_grace_is_refused_with_the_reason() {
        let storm = |base: &str, m: f64, t: f64, d: f64| {
            format!(
                "name = \"x\"\nbase = \"{base}\"\n[[faults]]\nkind = \"overrun_storm\"\n\
                 magnitudes = [{m:?}]\ntimes_s = [{t:?}]\nduration_s = {d:?}\n"
            )
        };
        // 0.1-0.15 s of a 0.4 s run: every miss inside the 500 ms grace, every other tick late.
        let e = parse(&storm("base-short.toml", 2.0, 0.1, 0.05)).unwrap_err();
        for needle in [
            "entry 0",
            "`faults[0]`",
            "cannot be detected",
            "interlock.overrun_grace_ms = 500",
            "lengthen the base's duration_s",
        ] {
            assert!(e.contains(needle), "{needle}: {e}");
        }
        assert!(!e.contains('\n'), "one line: {e}");
        // Every tick late: the plant's command watchdog sees it inside the grace too.
        parse(&storm("base-short.toml", 1.0, 0.1, 0.05)).unwrap();
        // The catalogue's 0.9 s base: after the grace, or straddling its end, accepted; inside it, not.
        parse(&storm("base-catalogue.toml", 2.0, 0.6, 0.05)).unwrap();
        parse(&storm("base-catalogue.toml", 2.0, 0.45, 0.1)).unwrap();
        let e = parse(&storm("base-catalogue.toml", 2.0, 0.4, 0.05)).unwrap_err();
        assert!(e.contains("inject it later"), "{e}");
        // Without a grace (swept to 0 ms) the same storm is the overrun policy's to see.
        let no_grace = format!(
            "{}[[sweep]]\npath = \"interlock.overrun_grace_ms\"\nvalues = [0.0]\n",
            storm("base-short.toml", 2.0, 0.1, 0.05)
        );
        parse(&no_grace).unwrap();
    }

    #[test]
    fn every_entry_carries_its_own_expectation() {
        let base = "name = \"x\"\nbase = \"base-short.toml\"\n";
        let c = parse(&format!(
            "{base}[[faults]]\nkind = \"gust\"\nmagnitudes = [100.0]\ntimes_s = [0.1]\n\
             [[faults]]\nkind = \"controller_kill\"\ntimes_s = [0.1]\nexpect = [\"tolerated\", \"detected\", \"detected\"]\n"
        ))
        .unwrap();
        assert_eq!(c.entries[0].expect, DEFAULT_FAULT_EXPECT);
        // In the outcomes' order, once each.
        assert_eq!(c.entries[1].expect, ["detected", "tolerated"]);
        let changed = parse(&format!(
            "{base}[[faults]]\nkind = \"gust\"\nmagnitudes = [100.0]\ntimes_s = [0.1]\n\
             [[faults]]\nkind = \"controller_kill\"\ntimes_s = [0.1]\nexpect = [\"detected\"]\n"
        ))
        .unwrap();
        assert_ne!(c.sha256, changed.sha256, "the expectation decides a column");
        let none = parse(base).unwrap();
        assert_eq!(none.entries[0].expect, [NO_FAULT_EXPECT]);
        for (bad, needle) in [
            ("expect = [\"nope\"]", "faults[0].expect[0]"),
            ("expect = [\"nominal\"]", "faults[0].expect[0]"),
            ("expect = []", "faults[0].expect"),
        ] {
            let e = parse(&format!(
                "{base}[[faults]]\nkind = \"gust\"\ntimes_s = [0.1]\n{bad}\n"
            ))
            .unwrap_err();
            assert!(
                e.contains(needle) && e.contains("detected, tolerated"),
                "{e}"
            );
        }
        // The catalogue declares one outcome per kind: process and timing faults must be detected, the
        // others detected or tolerated (which one, the kind's group says).
        let cat = load("catalogue", None).unwrap();
        for e in &cat.entries {
            let kind = e.fault.as_ref().unwrap().kind.as_str();
            let process =
                rt_core::contract::process_faults::ProcessFaultKind::from_name(kind).is_some();
            assert_eq!(e.expect.len(), 1, "{kind}: {:?}", e.expect);
            if process {
                assert_eq!(e.expect, ["detected"], "{kind}");
            } else {
                assert!(
                    DEFAULT_FAULT_EXPECT.contains(&e.expect[0].as_str()),
                    "{kind}"
                );
            }
        }
    }

    #[test]
    fn shards_partition() {
        let s = Shard::parse("2/3").unwrap();
        assert!(s.owns(1) && s.owns(4) && !s.owns(0));
        for bad in ["0/3", "4/3", "x", "1/0", "1/"] {
            assert!(Shard::parse(bad).is_err(), "{bad}");
        }
    }
}
