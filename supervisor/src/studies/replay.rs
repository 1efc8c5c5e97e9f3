//! `eha replay RUN_DIR`: re-executes both sides of a two-process run in one process with the run's applied
//! inputs (`schedule.json`: which command tick the plant applied at each tick, which samples the controller
//! answered) and checks the trace hash (docs/DESIGN.md section 2, contract 3). Prints "identical" with the hash,
//! or the first differing tick and signal (exit 1).

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use control_proc::side::{commands_payload, sensor_input_from_payload, ControlSide};
use control_proc::OperatingPoint;
use plant_proc::side::{command_from_payload, sensors_payload, Command, PlantSide};
use rt_core::contract::params::EhaParams;
use rt_core::contract::run_config::RunConfig;
use rt_core::contract::scenario::Scenario;

use super::sim::{tick_time_s, trace_schema, CONTROL_OFFSET, PLANT_OFFSET, ROW_LEN};
use crate::error::{CliError, CliResult, EXIT_FAILED, EXIT_OK};
use crate::outputs::hash::TraceHasher;
use crate::outputs::records::RecordsReader;
use crate::running::applied_inputs::AppliedInputs;

/// Arguments of `eha replay`.
#[derive(Debug, clap::Args)]
pub struct ReplayArgs {
    /// A run directory written by `eha run` (real time or lockstep).
    pub run_dir: PathBuf,
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
}

/// The first difference between the run and its replay.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Difference {
    pub tick: u64,
    pub signal: String,
    pub run: f64,
    pub replay: f64,
}

fn read(dir: &Path, name: &str) -> Result<String, CliError> {
    let p = dir.join(name);
    std::fs::read_to_string(&p).map_err(|e| {
        CliError::invalid(format!(
            "{}: cannot read ({e}); is this a run directory of `eha run`?",
            p.display()
        ))
    })
}

/// `eha replay`.
pub fn run(args: &ReplayArgs) -> CliResult {
    let dir = &args.run_dir;
    let cfg = RunConfig::from_toml(&read(dir, "run.toml")?)
        .map_err(|e| CliError::invalid(format!("{}/run.toml: {e}", dir.display())))?;
    let bad = |n: &str, e: String| CliError::invalid(format!("{}/{n}: {e}", dir.display()));
    let scenario = Scenario::from_resolved_toml(&read(dir, "scenario.toml")?)
        .map_err(|e| bad("scenario.toml", e.to_string()))?;
    let plant_p = EhaParams::from_toml(&read(dir, "params.plant.toml")?)
        .map_err(|e| bad("params.plant.toml", e.to_string()))?;
    let ctrl_p = EhaParams::from_toml(&read(dir, "params.controller.toml")?)
        .map_err(|e| bad("params.controller.toml", e.to_string()))?;
    let schedule: AppliedInputs = serde_json::from_str(&read(dir, "schedule.json")?)
        .map_err(|e| bad("schedule.json", e.to_string()))?;
    let report: serde_json::Value = serde_json::from_str(&read(dir, "report.json")?)
        .map_err(|e| bad("report.json", e.to_string()))?;
    let expected = match (report["trace_blake3"].as_str(), report.get("trace_sha256")) {
        (Some(h), _) => h.to_string(),
        (None, Some(_)) => {
            return Err(bad(
                "report.json",
                "has `trace_sha256`: a run of an eha older than the BLAKE3 trace hash (0ffb8ad and before); \
                 replay it with that version"
                    .into(),
            ))
        }
        (None, None) => return Err(bad("report.json", "no trace_blake3".into())),
    };

    // No twins: the applied inputs say what the real faults and the real supervisor did.
    let mut plant = PlantSide::new(&plant_p, &scenario, cfg.period_ns)
        .map_err(|e| bad("scenario.toml", e.to_string()))?
        .without_twins();
    let t = cfg
        .trim
        .values()
        .ok_or_else(|| bad("run.toml", "malformed trim".into()))?;
    let op = OperatingPoint {
        x_jack_m: t[0],
        elevator_angle_rad: t[1],
        isq_a: t[2],
        omega_motor_rad_s: t[3],
        p1_pa: t[4],
        p2_pa: t[5],
    };
    let mut ctrl = ControlSide::new(
        &ctrl_p,
        &scenario,
        cfg.period_ns,
        cfg.outer_loop_divider,
        &op,
    )
    .map_err(|e| bad("params.controller.toml", e.to_string()))?;

    let schema = trace_schema()?;
    let names: Vec<String> = schema.names().map(str::to_string).collect();
    let mut hasher = TraceHasher::new(&schema);
    let mut recorded = RecordsReader::open(&dir.join("records.bin")).ok();
    let mut run_row = vec![0.0f64; ROW_LEN];
    let skipped: HashSet<u64> = schedule.controller_skipped.iter().copied().collect();
    // Commands by tick: the plant applies one at most a stall behind; keep them all (a run is short).
    let mut commands: Vec<Option<Command>> = vec![None; cfg.ticks as usize];
    let mut cursor = 0usize;
    let mut row = [0.0f64; ROW_LEN];
    let mut first_diff: Option<Difference> = None;
    let at = |v: &[u64], k: u64| v.binary_search(&k).is_ok();
    for k in 0..cfg.ticks {
        // The interlock's outside inputs, where the run's records put them.
        if at(&schedule.plant_resets, k) {
            plant.reset_interlock();
        }
        if at(&schedule.plant_interlock, k) {
            plant.apply_supervisor_interlock();
        }
        if at(&schedule.plant_supervisor_lost, k) {
            plant.supervisor_lost();
        }
        if at(&schedule.control_resets, k) {
            ctrl.reset(k);
        }
        if at(&schedule.control_interlock, k) {
            ctrl.set_interlock(k, true);
        }
        let y = sensors_payload(&plant.sample(), k, 0, 0, &plant);
        row[0] = tick_time_s(k, cfg.period_ns);
        row[1] = k as f64;
        if skipped.contains(&k) {
            ctrl.skip(k);
            row[CONTROL_OFFSET..ROW_LEN].fill(f64::NAN);
        } else {
            let input = sensor_input_from_payload(&y, ctrl.atmospheric_pa());
            let u = ctrl.step(k, &input);
            commands[k as usize] = Some(command_from_payload(&commands_payload(&u, 0, 0)));
            ctrl.record(k, &input, &u, &mut row[CONTROL_OFFSET..ROW_LEN]);
        }
        // A command of a tick the controller did not answer is its safe command (sent when it stopped or
        // lost the supervisor).
        let applied = schedule.applied_at(k, &mut cursor).map(|a| {
            commands
                .get(a as usize)
                .copied()
                .flatten()
                .unwrap_or_else(|| {
                    command_from_payload(&commands_payload(&ctrl.safe_command(a), 0, 0))
                })
        });
        plant.step(k, applied.as_ref(), &mut row[PLANT_OFFSET..CONTROL_OFFSET]);
        hasher.update_row(&row);
        if first_diff.is_none() {
            if let Some(r) = recorded.as_mut() {
                if r.read_row(&mut run_row).unwrap_or(false) {
                    if let Some(j) =
                        (0..ROW_LEN).find(|&j| row[j].to_bits() != run_row[j].to_bits())
                    {
                        first_diff = Some(Difference {
                            tick: k,
                            signal: names[j].clone(),
                            run: run_row[j],
                            replay: row[j],
                        });
                    }
                }
            }
        }
    }
    let got = hasher.finish_hex();
    let identical = got == expected;
    if args.json {
        let v = serde_json::json!({
            "identical": identical,
            "trace_blake3": got,
            "run_trace_blake3": expected,
            "first_difference": first_diff,
        });
        println!("{v}");
    } else if identical {
        println!("identical {got}");
    } else {
        match &first_diff {
            Some(d) => println!(
                "differs: first at tick {} signal {}: run {} replay {} (run hash {expected}, replay {got})",
                d.tick, d.signal, d.run, d.replay
            ),
            None => println!("differs: run hash {expected}, replay {got} (no records.bin to locate it)"),
        }
    }
    Ok(if identical { EXIT_OK } else { EXIT_FAILED })
}
