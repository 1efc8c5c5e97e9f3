//! The result files of a campaign directory: `results.csv` (the source of truth: numbers in shortest
//! round-trip form, so a merge reads back exactly what a shard wrote), `results.json` (the same rows with
//! the campaign's metadata and the run's throughput) and `shard.json` (which campaign, which shard, which entries).

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::run::Row;
use super::throughput::Throughput;
use crate::error::CliError;

/// What a campaign directory holds: the campaign, the shard and the entries it covers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShardInfo {
    pub campaign: String,
    pub description: String,
    pub campaign_sha256: String,
    pub mode: String,
    pub seed: u64,
    pub tolerated_error_max_deg: f64,
    /// Entries in the whole campaign.
    pub entries_total: usize,
    /// `[I, N]` of `--shard I/N`; null for an unsharded (or merged) result.
    pub shard: Option<[usize; 2]>,
    /// The entries this directory covers, in order.
    pub entry_ids: Vec<usize>,
    /// Parameter columns (swept / drawn paths).
    pub param_paths: Vec<String>,
    pub revision: String,
}

impl ShardInfo {
    /// A campaign `c` (hash `abc`) of `entries_total` entries, `shard` of it covering `entry_ids`: for tests.
    #[cfg(test)]
    pub fn for_tests(
        entries_total: usize,
        shard: Option<[usize; 2]>,
        entry_ids: Vec<usize>,
    ) -> Self {
        ShardInfo {
            campaign: "c".into(),
            description: String::new(),
            campaign_sha256: "abc".into(),
            mode: "in-process".into(),
            seed: 1,
            tolerated_error_max_deg: 0.5,
            entries_total,
            shard,
            entry_ids,
            param_paths: Vec::new(),
            revision: "r".into(),
        }
    }
}

/// The fixed columns before the parameters, and after them.
const LEAD: [&str; 5] = ["entry_id", "fault", "magnitude", "t_inject_s", "duration_s"];
const TAIL: [&str; 24] = [
    "seed",
    "outcome",
    "expectation",
    "expected_outcomes",
    "layer",
    "reason",
    "fault_tick",
    "trip_tick",
    "detection_latency_ticks",
    "detection_latency_ms",
    "attribution",
    "trips",
    "max_error_after_fault_deg",
    "surface_error_monitors_off_deg",
    "detectable",
    "max_hold_error_deg",
    "max_chamber_pressure_bar",
    "final_surface_angle_deg",
    "trace_blake3",
    "run_dir",
    "error",
    "peak_disagreement_deg",
    "peak_flow_residual_m3_s",
    // The one wall-clock field, last, so comparisons can drop it.
    "wall_s",
];

fn header(param_paths: &[String]) -> Vec<String> {
    LEAD.iter()
        .map(|s| s.to_string())
        .chain(param_paths.iter().map(|p| format!("param.{p}")))
        .chain(TAIL.iter().map(|s| s.to_string()))
        .collect()
}

fn f(v: Option<f64>) -> String {
    v.map_or(String::new(), |x| x.to_string())
}
fn u(v: Option<u64>) -> String {
    v.map_or(String::new(), |x| x.to_string())
}
fn s(v: &Option<String>) -> String {
    v.clone().unwrap_or_default()
}

/// The cells of `r`, in [`header`]'s order.
fn record(r: &Row) -> Vec<String> {
    let mut rec = vec![
        r.entry_id.to_string(),
        r.fault.clone(),
        f(r.magnitude),
        f(r.t_inject_s),
        f(r.duration_s),
    ];
    rec.extend(r.params.iter().map(|(_, v)| v.to_string()));
    rec.extend([
        r.seed.to_string(),
        r.outcome.clone(),
        r.expectation.clone(),
        r.expected_outcomes.clone(),
        s(&r.layer),
        s(&r.reason),
        u(r.fault_tick),
        u(r.trip_tick),
        u(r.detection_latency_ticks),
        f(r.detection_latency_ms),
        s(&r.attribution),
        r.trips.to_string(),
        f(r.max_error_after_fault_deg),
        f(r.surface_error_monitors_off_deg),
        r.detectable.map_or(String::new(), |d| d.to_string()),
        f(r.max_hold_error_deg),
        f(r.max_chamber_pressure_bar),
        f(r.final_surface_angle_deg),
        r.trace_blake3.clone(),
        r.run_dir.clone(),
        r.error.clone(),
        f(r.peak_disagreement_deg),
        f(r.peak_flow_residual_m3_s),
        r.wall_s.to_string(),
    ]);
    rec
}

/// Writes `results.csv`.
pub fn write_csv(path: &Path, param_paths: &[String], rows: &[Row]) -> Result<(), CliError> {
    let err = |e: &dyn std::fmt::Display| CliError::infra(format!("{}: {e}", path.display()));
    let mut w = csv::Writer::from_path(path).map_err(|e| err(&e))?;
    w.write_record(header(param_paths)).map_err(|e| err(&e))?;
    for r in rows {
        w.write_record(record(r)).map_err(|e| err(&e))?;
    }
    w.flush().map_err(|e| err(&e))
}

/// Rows appended one at a time to a file with [`write_csv`]'s columns, each flushed as a whole line (the
/// campaign's journal: what survives an interrupted run).
pub struct RowAppender {
    w: csv::Writer<std::fs::File>,
    path: std::path::PathBuf,
}

impl RowAppender {
    /// Opens `path` for appending; a new (or empty) file gets the header first.
    pub fn open(path: &Path, param_paths: &[String]) -> Result<RowAppender, CliError> {
        let err = |e: &dyn std::fmt::Display| CliError::infra(format!("{}: {e}", path.display()));
        let file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .map_err(|e| err(&e))?;
        let empty = file.metadata().map_err(|e| err(&e))?.len() == 0;
        let mut w = csv::WriterBuilder::new()
            .has_headers(false)
            .from_writer(file);
        if empty {
            w.write_record(header(param_paths)).map_err(|e| err(&e))?;
            w.flush().map_err(|e| err(&e))?;
        }
        Ok(RowAppender {
            w,
            path: path.to_path_buf(),
        })
    }

    /// Appends `r` and flushes it.
    pub fn append(&mut self, r: &Row) -> Result<(), CliError> {
        let err =
            |e: &dyn std::fmt::Display| CliError::infra(format!("{}: {e}", self.path.display()));
        self.w.write_record(record(r)).map_err(|e| err(&e))?;
        self.w.flush().map_err(|e| err(&e))
    }
}

/// Reads back `results.csv` (a shard's, for a merge); errors name the file and the line.
pub fn read_csv(path: &Path, param_paths: &[String]) -> Result<Vec<Row>, CliError> {
    let src = path.display().to_string();
    let rd = csv::Reader::from_path(path)
        .map_err(|e| CliError::invalid(format!("{src}: cannot read: {e}")))?;
    read_rows(rd, &src, param_paths)
}

/// Reads rows written by [`RowAppender`] from `text`: a last line cut short (the run was killed while
/// writing it) is left out, as if that entry had not finished.
pub fn read_appended(text: &str, src: &str, param_paths: &[String]) -> Result<Vec<Row>, CliError> {
    let whole = text.rfind('\n').map_or("", |i| &text[..=i]);
    read_rows(csv::Reader::from_reader(whole.as_bytes()), src, param_paths)
}

fn read_rows<R: std::io::Read>(
    mut rd: csv::Reader<R>,
    src: &str,
    param_paths: &[String],
) -> Result<Vec<Row>, CliError> {
    let want = header(param_paths);
    let got: Vec<String> = rd
        .headers()
        .map_err(|e| CliError::invalid(format!("{src}: {e}")))?
        .iter()
        .map(str::to_string)
        .collect();
    if got != want {
        return Err(CliError::invalid(format!(
            "{src}: unexpected columns (not a campaign's results.csv of this version)"
        )));
    }
    let np = param_paths.len();
    let mut rows = Vec::new();
    for (i, rec) in rd.records().enumerate() {
        let line = i + 2;
        let rec = rec.map_err(|e| CliError::invalid(format!("{src}: line {line}: {e}")))?;
        let bad = |c: &str| CliError::invalid(format!("{src}: line {line}: bad value in `{c}`"));
        let col = |k: usize| rec.get(k).unwrap_or("");
        let of = |k: usize| -> Result<Option<f64>, CliError> {
            let t = col(k);
            if t.is_empty() {
                Ok(None)
            } else {
                t.parse().map(Some).map_err(|_| bad(&want[k]))
            }
        };
        let ou = |k: usize| -> Result<Option<u64>, CliError> {
            let t = col(k);
            if t.is_empty() {
                Ok(None)
            } else {
                t.parse().map(Some).map_err(|_| bad(&want[k]))
            }
        };
        let os = |k: usize| -> Option<String> {
            let t = col(k);
            (!t.is_empty()).then(|| t.to_string())
        };
        let mut params = Vec::with_capacity(np);
        for (j, p) in param_paths.iter().enumerate() {
            params.push((p.clone(), of(5 + j)?.ok_or_else(|| bad(&want[5 + j]))?));
        }
        let t = 5 + np;
        rows.push(Row {
            entry_id: ou(0)?.ok_or_else(|| bad("entry_id"))? as usize,
            fault: col(1).to_string(),
            magnitude: of(2)?,
            t_inject_s: of(3)?,
            duration_s: of(4)?,
            params,
            seed: ou(t)?.ok_or_else(|| bad("seed"))?,
            outcome: col(t + 1).to_string(),
            expectation: col(t + 2).to_string(),
            expected_outcomes: col(t + 3).to_string(),
            layer: os(t + 4),
            reason: os(t + 5),
            fault_tick: ou(t + 6)?,
            trip_tick: ou(t + 7)?,
            detection_latency_ticks: ou(t + 8)?,
            detection_latency_ms: of(t + 9)?,
            attribution: os(t + 10),
            trips: ou(t + 11)?.unwrap_or(0) as usize,
            max_error_after_fault_deg: of(t + 12)?,
            surface_error_monitors_off_deg: of(t + 13)?,
            detectable: match col(t + 14) {
                "" => None,
                "true" => Some(true),
                "false" => Some(false),
                _ => return Err(bad("detectable")),
            },
            max_hold_error_deg: of(t + 15)?,
            max_chamber_pressure_bar: of(t + 16)?,
            final_surface_angle_deg: of(t + 17)?,
            trace_blake3: col(t + 18).to_string(),
            run_dir: col(t + 19).to_string(),
            error: col(t + 20).to_string(),
            peak_disagreement_deg: of(t + 21)?,
            peak_flow_residual_m3_s: of(t + 22)?,
            wall_s: of(t + 23)?.unwrap_or(0.0),
        });
    }
    Ok(rows)
}

/// Writes `results.json`: the metadata, the throughput (null for a merge), the summary (totals,
/// coverage and the fault x magnitude matrix, from the rows) and the rows.
pub fn write_json(
    path: &Path,
    info: &ShardInfo,
    rows: &[Row],
    throughput: Option<&Throughput>,
) -> Result<(), CliError> {
    let v = serde_json::json!({
        "campaign": info,
        "throughput": throughput,
        "summary": super::summary::summary_data(rows),
        "rows": rows,
    });
    let text = serde_json::to_string_pretty(&v).map_err(|e| CliError::infra(e.to_string()))?;
    std::fs::write(path, text).map_err(|e| CliError::infra(format!("{}: {e}", path.display())))
}

/// Writes `shard.json`.
pub fn write_shard(path: &Path, info: &ShardInfo) -> Result<(), CliError> {
    let text = serde_json::to_string_pretty(info).map_err(|e| CliError::infra(e.to_string()))?;
    std::fs::write(path, text).map_err(|e| CliError::infra(format!("{}: {e}", path.display())))
}

/// Reads `DIR/shard.json`.
pub fn read_shard(dir: &Path) -> Result<ShardInfo, CliError> {
    let p = dir.join("shard.json");
    let text = std::fs::read_to_string(&p).map_err(|e| {
        CliError::invalid(format!(
            "{}: cannot read ({e}): not a campaign directory",
            p.display()
        ))
    })?;
    serde_json::from_str(&text).map_err(|e| {
        CliError::invalid(format!(
            "{}: {}",
            p.display(),
            e.to_string().replace('\n', " ")
        ))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_round_trips_the_verdict_and_latency_columns() {
        let header = header(&["flight.airspeed_kmh".to_string()]);
        for c in [
            "outcome",
            "expectation",
            "expected_outcomes",
            "detection_latency_ticks",
            "detection_latency_ms",
        ] {
            assert!(header.iter().any(|h| h == c), "{c}");
        }
        assert!(
            !header.iter().any(|h| h == "result"),
            "one verdict: no run `result` column"
        );
        let i = |c: &str| header.iter().position(|h| h == c).unwrap();
        assert_eq!(i("expectation"), i("outcome") + 1, "side by side");
        let row = Row {
            entry_id: 3,
            fault: "controller_kill".into(),
            magnitude: Some(1.0),
            t_inject_s: Some(0.6),
            duration_s: None,
            params: vec![("flight.airspeed_kmh".into(), 500.0)],
            seed: 42,
            outcome: "detected".into(),
            expected_outcomes: "detected".into(),
            expectation: "met".into(),
            layer: Some("plant".into()),
            reason: Some("plant-watchdog".into()),
            fault_tick: Some(6001),
            trip_tick: Some(6010),
            detection_latency_ticks: Some(9),
            detection_latency_ms: Some(0.9),
            attribution: Some("process_failure".into()),
            trips: 2,
            max_error_after_fault_deg: Some(0.123),
            surface_error_monitors_off_deg: Some(0.9),
            detectable: Some(true),
            max_hold_error_deg: None,
            max_chamber_pressure_bar: Some(51.2),
            final_surface_angle_deg: Some(7.9),
            trace_blake3: "ab".into(),
            peak_disagreement_deg: Some(0.012),
            peak_flow_residual_m3_s: Some(1.5e-5),
            run_dir: String::new(),
            error: String::new(),
            wall_s: 0.5,
        };
        let d = std::env::temp_dir().join(format!("eha-campaign-csv-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let p = d.join("results.csv");
        let paths = vec!["flight.airspeed_kmh".to_string()];
        write_csv(&p, &paths, std::slice::from_ref(&row)).unwrap();
        assert_eq!(read_csv(&p, &paths).unwrap(), vec![row]);
        let _ = std::fs::remove_dir_all(&d);
    }
}
