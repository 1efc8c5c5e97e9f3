//! Reliability campaigns (`eha campaign run FILE`, `eha campaign merge DIR...`): a base scenario times a
//! list of faults (kinds x magnitudes x injection times) times parameter sweeps or seeded Monte Carlo
//! draws; one row per entry (its outcome and whether its expectation held, detecting layer, detection
//! latency in ticks and ms, error after the fault, peak chamber pressure, final surface angle), a summary
//! with tables, the detection coverage and plots. Format and the batch-scheduler recipe:
//! `supervisor/campaigns/README.md`.
//!
//! - [`spec`]: the file, its expansion into entries (stable ids, per-entry seeds), validation.
//! - [`run`]: running the entries (in process on N workers; `eha run` per entry) and their rows.
//! - [`results`]: results.csv / results.json / shard.json.
//! - [`summary`]: summary.md and the plots.
//! - [`merge`]: shards back into the unsharded result.
//! - [`resume`]: `--resume`, a run started again into its own directory (a requeued batch task).
//! - [`junit`]: the JUnit XML of the rows (`--junit FILE`).
//! - [`throughput`]: entries per second and peak memory of a run.

pub mod junit;
pub mod merge;
pub mod results;
pub mod resume;
pub mod run;
pub mod spec;
pub mod summary;
pub mod throughput;

use std::path::PathBuf;

use crate::error::{CliError, CliResult, EXIT_FAILED, EXIT_OK};
use crate::outputs::run_dir::create_run_dir;
use crate::studies::sim_cmd::REVISION;

/// Arguments of `eha campaign`.
#[derive(Debug, clap::Args)]
pub struct CampaignArgs {
    #[command(subcommand)]
    pub command: CampaignCommand,
}

#[derive(Debug, clap::Subcommand)]
pub enum CampaignCommand {
    /// Run a campaign file (or a built-in: catalogue, kill, montecarlo, nominal-tune, nominal), or one shard of it.
    Run(RunArgs),
    /// Merge shard directories of one campaign into the unsharded result.
    Merge(merge::MergeArgs),
    /// List the built-in campaigns.
    List(ListArgs),
}

/// Arguments of `eha campaign list`.
#[derive(Debug, clap::Args)]
pub struct ListArgs {
    /// One JSON array of {name, entries, mode, description}.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `eha campaign run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Campaign file, or a built-in name (catalogue, kill, montecarlo, nominal-tune, nominal).
    pub campaign: String,
    /// Workers for in-process and lockstep entries, 1 to 1024 (real-time entries run one at a time).
    /// Default: the machine's CPUs.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u16).range(1..=1024))]
    pub jobs: Option<u16>,
    /// Run only shard I of N (1-based): the entries whose id % N == I - 1. `eha campaign merge` joins them.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<String>,
    /// Output directory (must not exist, unless --resume). Default: runs/<UTC time>-campaign-<name>.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Run into --out DIR even if it exists, when it holds this campaign and shard (a batch task requeued,
    /// a run interrupted): the entries it finished are kept, the others run. A new or empty DIR starts
    /// afresh; another campaign's or shard's directory is refused (exit 2).
    #[arg(long, requires = "out")]
    pub resume: bool,
    /// Override the file's mode: in-process (default), lockstep or realtime.
    #[arg(long, value_name = "MODE")]
    pub mode: Option<String>,
    /// In process: also write every entry's run directory (entries/NNNNNN); lockstep and real-time
    /// entries always keep theirs (their schedule replays them).
    #[arg(long)]
    pub keep_runs: bool,
    /// Validate and expand only: print the number of entries and the campaign hash, run nothing.
    #[arg(long)]
    pub dry_run: bool,
    #[command(flatten)]
    pub fail_on: FailOnArgs,
    /// Print the account as one JSON object (errors as one JSON object on stderr; progress lines on stderr
    /// are JSON lines too).
    #[arg(long)]
    pub json: bool,
    /// No progress on stderr (by default a bar on a terminal, else a line per 10 % of the entries or per
    /// minute).
    #[arg(long)]
    pub quiet: bool,
    #[command(flatten)]
    pub rate: crate::studies::rate::RateArg,
    #[command(flatten)]
    pub junit: crate::outputs::junit::JunitArg,
}

/// `--fail-on`, shared by `run` and `merge`.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct FailOnArgs {
    /// Exit 1 when some entry is `missed` (a fault entry with no trip whose error exceeded the tolerated
    /// bound), `undetected` (a detectable fault entry, by the monitors-off run, that was not detected) or
    /// `unexpected` (an entry whose expectation is `not_met`: its outcome is not one it expects).
    /// Repeatable or a comma list (--fail-on missed,undetected,unexpected). Without it the exit is 0 whatever
    /// the outcomes, 1 only when an entry could not run.
    #[arg(long = "fail-on", value_name = "WHAT", value_delimiter = ',')]
    pub fail_on: Vec<String>,
}

/// A condition of `--fail-on`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FailOn {
    /// Some entry's outcome is `missed`.
    Missed,
    /// Some detectable entry is not `detected`.
    Undetected,
    /// Some entry's expectation is `not_met`.
    Unexpected,
}

/// The values `--fail-on` takes.
pub const FAIL_ON_VALUES: &str = "missed, undetected, unexpected";

impl FailOnArgs {
    /// The conditions, once each, in the order given; an unknown one is a one-line error (exit 2).
    pub fn parse(&self) -> Result<Vec<FailOn>, CliError> {
        let mut out = Vec::new();
        for v in &self.fail_on {
            let c = match v.trim() {
                "missed" => FailOn::Missed,
                "undetected" => FailOn::Undetected,
                "unexpected" => FailOn::Unexpected,
                other => {
                    return Err(CliError::invalid(format!(
                        "--fail-on {other:?}: unknown condition (valid: {FAIL_ON_VALUES}; repeat the flag \
                         or give a comma list)"
                    )))
                }
            };
            if !out.contains(&c) {
                out.push(c);
            }
        }
        Ok(out)
    }
}

/// The entries that hit each condition of `fail_on` (condition name, their ids); only conditions hit.
pub fn fail_on_hits(rows: &[run::Row], fail_on: &[FailOn]) -> Vec<(&'static str, Vec<usize>)> {
    fail_on
        .iter()
        .map(|c| {
            let (name, hit): (&str, fn(&run::Row) -> bool) = match c {
                FailOn::Missed => ("missed", |r| r.outcome == "missed"),
                FailOn::Undetected => ("undetected", |r| {
                    r.detectable == Some(true) && r.outcome != "detected"
                }),
                FailOn::Unexpected => ("unexpected", |r| r.expectation == "not_met"),
            };
            (
                name,
                rows.iter().filter(|r| hit(r)).map(|r| r.entry_id).collect(),
            )
        })
        .filter(|(_, ids): &(&str, Vec<usize>)| !ids.is_empty())
        .collect()
}

/// `eha campaign ...`.
pub fn run(args: &CampaignArgs) -> CliResult {
    match &args.command {
        CampaignCommand::Run(a) => run_campaign(a),
        CampaignCommand::Merge(a) => merge::run(a),
        CampaignCommand::List(a) => {
            let mut list = Vec::new();
            for (name, text) in spec::BUILTINS {
                let c = spec::from_text(
                    text,
                    &format!("built-in campaign {name}"),
                    spec::BaseFrom::Builtin,
                    None,
                )?;
                if a.json {
                    list.push(serde_json::json!({
                        "name": name,
                        "entries": c.entries.len(),
                        "mode": c.mode.name(),
                        "description": c.description,
                    }));
                } else {
                    println!(
                        "{name:<12} {:>5} entries  {:<10}  {}",
                        c.entries.len(),
                        c.mode.name(),
                        c.description
                    );
                }
            }
            if a.json {
                println!("{}", serde_json::Value::Array(list));
            }
            Ok(EXIT_OK)
        }
    }
}

fn run_campaign(a: &RunArgs) -> CliResult {
    let jobs = match a.jobs {
        Some(j) => usize::from(j),
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    let shard = a.shard.as_deref().map(spec::Shard::parse).transpose()?;
    let fail_on = a.fail_on.parse()?;
    let junit = a.junit.claim(a.out.as_deref())?;
    if let Some(m) = &a.mode {
        if spec::Mode::parse(m).is_none() {
            return Err(CliError::invalid(format!(
                "--mode {m}: unknown mode (valid: {})",
                spec::MODES
            )));
        }
    }
    let rate_ns = a.rate.period_ns()?;
    let mut c = spec::load(&a.campaign, a.mode.as_deref())?;
    if let Some(ns) = rate_ns {
        for e in &mut c.entries {
            crate::studies::rate::apply(&mut e.loaded, ns)?;
        }
        c.sha256 = spec::sha256_at_rate(&c.sha256, ns);
    }
    let mine: Vec<&spec::Entry> = c
        .entries
        .iter()
        .filter(|e| shard.is_none_or(|s| s.owns(e.id)))
        .collect();
    if a.dry_run && a.json {
        let v = serde_json::json!({
            "source": c.source,
            "campaign": c.name,
            "entries": c.entries.len(),
            "entries_in_shard": mine.len(),
            "mode": c.mode.name(),
            "sha256": c.sha256,
        });
        println!("{v}");
        return Ok(EXIT_OK);
    }
    if a.dry_run {
        println!(
            "{}: ok: campaign '{}', {} entries ({} in this shard), mode {}, sha256 {}",
            c.source,
            c.name,
            c.entries.len(),
            mine.len(),
            c.mode.name(),
            c.sha256
        );
        return Ok(EXIT_OK);
    }
    let info = results::ShardInfo {
        campaign: c.name.clone(),
        description: c.description.clone(),
        campaign_sha256: c.sha256.clone(),
        mode: c.mode.name().to_string(),
        seed: c.seed,
        tolerated_error_max_deg: c.tolerated_error_max_deg,
        entries_total: c.entries.len(),
        shard: shard.map(|s| [s.index, s.count]),
        entry_ids: mine.iter().map(|e| e.id).collect(),
        param_paths: c.param_paths.clone(),
        revision: REVISION.to_string(),
    };
    let (dir, earlier) = match (&a.out, a.resume) {
        (Some(out), true) => (out.clone(), resume::open(out, &info)?),
        _ => (
            create_run_dir(a.out.as_deref(), &format!("campaign-{}", c.name))?,
            resume::Earlier::default(),
        ),
    };
    let write = |name: &str, text: &str| {
        let p = dir.join(name);
        std::fs::write(&p, text).map_err(|e| CliError::infra(format!("{}: {e}", p.display())))
    };
    write("campaign.toml", &c.text)?;
    write("base.toml", &c.base.scenario.to_toml())?;
    results::write_shard(&dir.join("shard.json"), &info)?;
    let todo: Vec<&spec::Entry> = mine
        .iter()
        .copied()
        .filter(|e| !earlier.done.contains_key(&e.id))
        .collect();
    if a.resume && todo.is_empty() {
        let rows: Vec<run::Row> = earlier.done.into_values().collect();
        let hits = fail_on_hits(&rows, &fail_on);
        if let Some(j) = &junit {
            let wall: f64 = rows.iter().map(|r| r.wall_s).sum();
            j.write(&junit::campaign_junit(&info, &rows, &dir, wall))?;
        }
        if !a.json {
            println!(
                "{}: every entry of this directory had finished ({}): nothing to run, nothing in it rewritten",
                dir.display(),
                rows.len()
            );
        }
        return Ok(if hits.is_empty() {
            EXIT_OK
        } else {
            EXIT_FAILED
        });
    }
    if !earlier.done.is_empty() && !a.json {
        println!(
            "{}: resuming: {} of {} entries had finished, running the other {}",
            dir.display(),
            earlier.done.len(),
            mine.len(),
            todo.len()
        );
    }
    let todo_ids: Vec<usize> = todo.iter().map(|e| e.id).collect();
    resume::set_aside_unfinished(&dir, &todo_ids)?;
    let journal = std::sync::Mutex::new(results::RowAppender::open(
        &dir.join(resume::JOURNAL),
        &info.param_paths,
    )?);
    let plan = run::RunPlan {
        mode: c.mode,
        jobs,
        tolerated_error_max_deg: c.tolerated_error_max_deg,
        out_dir: &dir,
        keep_runs: a.keep_runs,
        progress: crate::outputs::progress::Shown::of(a.quiet, a.json),
        journal: Some(&journal),
    };
    let workers = run::Workers::of(&plan, todo.len(), run::cpus());
    let rss_before = throughput::current_rss_bytes();
    let t0 = std::time::Instant::now();
    let mut rows = run::run_entries(&todo, &plan, workers)?;
    let wall = t0.elapsed().as_secs_f64();
    let tp = throughput::Throughput::measured(
        workers.jobs,
        workers.recorder_name(c.mode),
        rows.len(),
        wall,
        rss_before,
        c.mode != spec::Mode::InProcess,
    );
    rows.extend(earlier.done.into_values());
    rows.sort_by_key(|r| r.entry_id);
    let code = finish(
        &dir,
        &info,
        &rows,
        wall,
        Some(&tp),
        &fail_on,
        junit.as_ref(),
        a.json,
    )?;
    // results.csv now holds every row: the journal has served.
    drop(journal);
    let _ = std::fs::remove_file(dir.join(resume::JOURNAL));
    Ok(code)
}

/// Writes the results, the summary and the JUnit file (`junit`, when asked for), prints a short account,
/// returns the exit code: 1 when some entry could not run (`error` rows) or a `--fail-on` condition is hit
/// (each named, with its entries), else 0 (without `--fail-on`, outcomes are the campaign's data, not its
/// exit code; the JUnit file does not change it). `throughput`: the run's speed and memory (none for a
/// merge).
#[allow(clippy::too_many_arguments)]
pub fn finish(
    dir: &std::path::Path,
    info: &results::ShardInfo,
    rows: &[run::Row],
    wall_s: f64,
    throughput: Option<&throughput::Throughput>,
    fail_on: &[FailOn],
    junit: Option<&crate::outputs::junit::JunitFile>,
    json: bool,
) -> CliResult {
    results::write_csv(&dir.join("results.csv"), &info.param_paths, rows)?;
    results::write_json(&dir.join("results.json"), info, rows, throughput)?;
    summary::write_summary(dir, info, rows, throughput)?;
    if let Some(j) = junit {
        j.write(&junit::campaign_junit(info, rows, dir, wall_s))?;
    }
    let t = summary::totals(rows);
    let hits = fail_on_hits(rows, fail_on);
    let code = if t[6] > 0 || !hits.is_empty() {
        EXIT_FAILED
    } else {
        EXIT_OK
    };
    if json {
        let e = summary::expectation_totals(rows);
        let c = summary::coverage(rows);
        let outcomes: serde_json::Map<String, serde_json::Value> = run::OUTCOMES
            .iter()
            .zip(t)
            .map(|(o, n)| (o.to_string(), n.into()))
            .collect();
        let v = serde_json::json!({
            "campaign": info.campaign,
            "mode": info.mode,
            "entries": rows.len(),
            "wall_s": wall_s,
            "throughput": throughput,
            "outcomes": outcomes,
            "expectation": { "met": e[0], "not_met": e[1], "unknown": e[2] },
            "coverage": {
                "detected": c.detected_detectable,
                "detectable": c.detectable,
                "missed_detectable": c.missed_detectable,
                "detected_not_detectable": c.detected_not_detectable,
                "pct": c.pct(),
            },
            "fail_on": hits.iter().map(|(n, ids)| serde_json::json!({ "condition": n, "ids": ids })).collect::<Vec<_>>(),
            "dir": dir.display().to_string(),
            "exit_code": code,
        });
        println!("{v}");
        return Ok(code);
    }
    let counts: Vec<String> = run::OUTCOMES
        .iter()
        .zip(t)
        .filter(|(_, n)| *n > 0)
        .map(|(o, n)| format!("{o} {n}"))
        .collect();
    println!(
        "campaign {} ({}): {} entries in {:.2} s wall: {}",
        info.campaign,
        info.mode,
        rows.len(),
        wall_s,
        counts.join(", ")
    );
    let e = summary::expectation_totals(rows);
    let c = summary::coverage(rows);
    println!(
        "  expectation: met {}, not met {}{}; coverage: {}",
        e[0],
        e[1],
        if e[2] > 0 {
            format!(", unknown {} (error entries)", e[2])
        } else {
            String::new()
        },
        summary::coverage_text(&c)
    );
    if let Some(tp) = throughput {
        println!("  {}", summary::throughput_text(tp));
    }
    println!(
        "  files: {} (summary.md, results.csv, results.json)",
        dir.display()
    );
    for (name, ids) in &hits {
        let shown: Vec<String> = ids.iter().take(20).map(|i| i.to_string()).collect();
        println!(
            "  --fail-on {name}: {} entries (ids {}{}): exit {EXIT_FAILED}",
            ids.len(),
            shown.join(", "),
            if ids.len() > 20 { ", ..." } else { "" }
        );
    }
    Ok(code)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(v: &[&str]) -> FailOnArgs {
        FailOnArgs {
            fail_on: v.iter().map(|s| s.to_string()).collect(),
        }
    }

    #[test]
    fn fail_on_takes_a_list_or_repeats() {
        // clap splits `--fail-on missed,unexpected` at the comma; repeats append.
        #[derive(clap::Parser)]
        struct Cli {
            #[command(flatten)]
            f: FailOnArgs,
        }
        use clap::Parser;
        for argv in [
            vec!["x", "--fail-on", "missed,unexpected"],
            vec!["x", "--fail-on", "missed", "--fail-on", "unexpected"],
            vec!["x", "--fail-on", "missed,unexpected,missed"],
        ] {
            let c = Cli::try_parse_from(&argv).unwrap();
            assert_eq!(
                c.f.parse().unwrap(),
                [FailOn::Missed, FailOn::Unexpected],
                "{argv:?}"
            );
        }
        assert!(args(&[]).parse().unwrap().is_empty());
        let e = args(&["missed", "errors"]).parse().unwrap_err().to_string();
        assert!(
            e.contains("\"errors\"") && e.contains(FAIL_ON_VALUES),
            "{e}"
        );
        assert!(!e.contains('\n'));
    }

    #[test]
    fn fail_on_names_the_entries_hit() {
        let row = |id: usize, outcome: &str, expectation: &str| run::Row {
            expected_outcomes: "detected".into(),
            ..run::Row::for_tests(id, "gust", outcome, expectation)
        };
        let rows = [
            row(0, "detected", "met"),
            row(1, "tolerated", "not_met"),
            row(2, "missed", "not_met"),
        ];
        let both = [FailOn::Missed, FailOn::Unexpected];
        assert_eq!(
            fail_on_hits(&rows, &both),
            [("missed", vec![2]), ("unexpected", vec![1, 2])]
        );
        assert!(fail_on_hits(&rows, &[]).is_empty(), "no --fail-on: no hit");
        assert!(fail_on_hits(&rows[..1], &both).is_empty());
        // A missed entry its group expects (`expect = ["missed"]`) is not unexpected, but still missed.
        let known_gap = [row(3, "missed", "met")];
        assert_eq!(fail_on_hits(&known_gap, &both), [("missed", vec![3])]);
    }
}
