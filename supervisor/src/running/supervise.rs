//! The supervisor's side of a running `eha run`: its node and ports (the interlock word it publishes, the
//! two status channels it reads, the telemetry relay for monitors), the wait for both processes' Ready, and
//! its loop while they run. Each pass of the loop (every [`SUPERVISOR_PERIOD`]) drains the record rings into
//! the merge and the trace, relays telemetry, reads the statuses, reaps exits; in real time the
//! supervisor's layer of the interlock ([`Guard`]) delivers the scenario's process faults and looks at the
//! children; in lockstep the heartbeat watch alone finds a hung child. Then it publishes the interlock word
//! and sleeps.

use std::path::Path;
use std::time::{Duration, Instant};

use rt_core::contract::channels::{Channel, RunId};
use rt_core::contract::payloads::{
    InterlockV1, ProcessRole, ProcessState, StatusV3, SupervisorCommand, TelemetryV2,
    TELEMETRY_MAX_SIGNALS,
};
use rt_core::exec::clock::{Clock, MonotonicClock};
use rt_core::ipc::{Publisher, Role, RunNode, Subscriber};
use rt_core::shm_ring::RingReader;

use super::children::Children;
use super::guard::{Guard, CHILD_NAMES, CONTROL, PLANT};
use super::merge::Merger;
use super::relay::Relay;
use super::run_cmd::{write_file, LoopView, RunHooks};
use crate::error::CliError;
use crate::outputs::trace::TraceWriter;
use crate::studies::sim::trace_schema;

/// How long the children may take to report Ready.
pub(super) const READY_TIMEOUT: Duration = Duration::from_secs(20);
/// The supervisor's loop period (drain, watch, heartbeat).
const SUPERVISOR_PERIOD: Duration = Duration::from_millis(1);
/// Lockstep: a child whose status heartbeat does not move for this long is taken as hung and the run is
/// stopped. Real time: the controller must end this soon after the plant did (else it is stopped). Real
/// time's interlock has its own, tighter deadlines (`[interlock]`).
const HEARTBEAT_DEADLINE: Duration = Duration::from_secs(2);
/// Version of the telemetry names table (`telemetry_names.json`: the trace's first columns, in order).
const TELEMETRY_NAMES_VERSION: u32 = 1;

/// The supervisor's node and ports in the run.
pub(super) struct Ports {
    node: RunNode,
    interlock: Publisher<InterlockV1>,
    /// Plant, control.
    pub status: [Subscriber<StatusV3>; 2],
    /// The relay for monitors (docs/DESIGN.md section 3): whatever comes and goes attaches here, never to the
    /// real-time processes' publishers.
    telemetry: Publisher<TelemetryV2>,
    relay: Relay,
    /// The word this supervisor publishes on the interlock channel.
    pub word: InterlockV1,
}

impl Ports {
    /// Opens the supervisor's node and ports, writes `telemetry_names.json` (what the relay's signals are)
    /// and publishes the first word: Wait.
    pub(super) fn open(
        run_id: &RunId,
        period_ns: u64,
        ticks: u64,
        dir: &Path,
    ) -> Result<Ports, CliError> {
        let infra = |e: rt_core::ipc::IpcError| CliError::infra(e.to_string());
        let node = RunNode::open(run_id, Role::Supervisor).map_err(infra)?;
        let interlock = node
            .publisher::<InterlockV1>(Channel::Interlock)
            .map_err(infra)?;
        let status_plant = node
            .subscriber::<StatusV3>(Channel::StatusPlant)
            .map_err(infra)?;
        let status_control = node
            .subscriber::<StatusV3>(Channel::StatusControl)
            .map_err(infra)?;
        let telemetry = node
            .publisher::<TelemetryV2>(Channel::Telemetry)
            .map_err(infra)?;
        let relay = Relay::new(TELEMETRY_NAMES_VERSION, period_ns, ticks);
        let names: Vec<String> = trace_schema()?
            .names()
            .take(TELEMETRY_MAX_SIGNALS)
            .map(str::to_string)
            .collect();
        write_file(
            dir,
            "telemetry_names.json",
            &serde_json::json!({"names_version": TELEMETRY_NAMES_VERSION, "names": names})
                .to_string(),
        )?;
        let mut ports = Ports {
            node,
            interlock,
            status: [status_plant, status_control],
            telemetry,
            relay,
            word: InterlockV1 {
                command: SupervisorCommand::Wait.as_u32(),
                ..InterlockV1::default()
            },
        };
        ports.publish();
        Ok(ports)
    }

    /// Publishes the word, its heartbeat one further.
    pub(super) fn publish(&mut self) {
        publish(&mut self.word, &mut self.interlock);
    }

    /// Waits, bounded by [`READY_TIMEOUT`], until both children report Ready; a child that dies first, a
    /// stop signal or the timeout ends the run.
    pub(super) fn await_ready(
        &mut self,
        children: &mut Children,
        dir: &Path,
    ) -> Result<(), CliError> {
        let t0 = Instant::now();
        loop {
            let p = self.status[PLANT].latest().ok().flatten();
            let c = self.status[CONTROL].latest().ok().flatten();
            let ready =
                |s: Option<StatusV3>| s.is_some_and(|s| s.state >= ProcessState::Ready.as_u32());
            if ready(p) && ready(c) {
                return Ok(());
            }
            if let Some(msg) = children.exited_early() {
                return Err(CliError::infra(format!(
                    "{msg} before it was ready (see {}/*.log)",
                    dir.display()
                )));
            }
            if rt_core::process::stop_requested() || t0.elapsed() > READY_TIMEOUT {
                children.stop();
                return Err(CliError::infra(format!(
                    "the processes did not report ready within {} s (see {}/*.log)",
                    READY_TIMEOUT.as_secs(),
                    dir.display()
                )));
            }
            self.publish();
            std::thread::sleep(SUPERVISOR_PERIOD);
        }
    }

    /// The newest status of each process (plant, control), default where none came.
    pub(super) fn final_statuses(&mut self) -> [StatusV3; 2] {
        let [p, c] = &mut self.status;
        [
            p.latest().ok().flatten().unwrap_or_default(),
            c.latest().ok().flatten().unwrap_or_default(),
        ]
    }

    /// Closes the ports, then the node.
    pub(super) fn close(self) {
        let Ports {
            node,
            interlock,
            status: [status_plant, status_control],
            telemetry,
            ..
        } = self;
        drop(interlock);
        drop(telemetry);
        drop(status_plant);
        drop(status_control);
        drop(node);
    }
}

/// Publishes `w`, its heartbeat one further and stamped now.
fn publish(w: &mut InterlockV1, interlock: &mut Publisher<InterlockV1>) {
    w.supervisor_heartbeat += 1;
    w.publish_ns = MonotonicClock.now_ns();
    let _ = interlock.send(w);
}

/// What the supervisor watches while the processes run.
pub(super) struct Session {
    pub ports: Ports,
    /// The record rings (plant, control).
    pub rings: [RingReader; 2],
    pub merger: Merger,
    pub writer: TraceWriter,
    pub guard: Guard,
    pub children: Children,
    pub realtime: bool,
    pub period_ns: u64,
}

/// How the loop ended.
pub(super) struct Watched {
    pub wall_s: f64,
    /// Why the supervisor stopped a hung process, if it did.
    pub hung: Option<String>,
    /// A stop signal (SIGINT/SIGTERM) ended the run.
    pub interrupted: bool,
}

impl Session {
    /// The supervisor's loop, until both children have exited; then the rings' last records into the
    /// trace. An error writing the trace ends the run with it.
    pub(super) fn supervise(
        &mut self,
        dir: &Path,
        hooks: &mut RunHooks,
    ) -> Result<Watched, CliError> {
        let Session {
            ports,
            rings: [plant_ring, control_ring],
            merger,
            writer,
            guard,
            children,
            realtime,
            period_ns,
        } = self;
        let realtime = *realtime;
        let relay_every = (1_000_000 / *period_ns).max(1);
        let pids = children.pids();
        let wall0 = Instant::now();
        let mut hung: Option<String> = None;
        let mut interrupted = false;
        let mut push_err: Option<CliError> = None;
        let mut plant_gone_at: Option<Instant> = None;
        let mut latest: [Option<StatusV3>; 2] = [None, None];
        loop {
            plant_ring.drain(|r| merger.push_plant(r));
            control_ring.drain(|r| merger.push_control(r));
            merger.emit(false, |row| {
                if push_err.is_none() {
                    if let Err(e) = writer.push(row) {
                        push_err = Some(e);
                    }
                }
                if (row[1] as u64).is_multiple_of(relay_every) {
                    ports.relay.on_row(row);
                    let _ = ports.relay.publish(&mut ports.telemetry);
                }
            });
            let now = Instant::now();
            for (i, sub) in ports.status.iter_mut().enumerate() {
                if let Ok(Some(st)) = sub.latest() {
                    ports
                        .relay
                        .on_status([ProcessRole::Plant, ProcessRole::Control][i], &st);
                    latest[i] = Some(st);
                }
            }
            if children.all_exited() {
                break;
            }
            children.poll();
            let exited = children.exited();
            let now_ns = MonotonicClock.now_ns();
            let status = [latest[PLANT].as_ref(), latest[CONTROL].as_ref()];
            if realtime {
                guard.deliver(now_ns, &latest[PLANT].unwrap_or_default(), pids);
                guard.look(now_ns, status, exited);
            } else {
                guard.observe(now_ns, status);
            }
            if let Some(f) = hooks.on_loop.as_mut() {
                f(&LoopView {
                    dir,
                    latest,
                    pids,
                    dropped: plant_ring.dropped() + control_ring.dropped(),
                    supervisor_trips: guard.trips.len(),
                    rows: merger.counts().rows,
                });
            }
            let finished = guard.heartbeats().finished();
            // The plant is gone (finished, or died): the controller has nothing left to answer. One that does
            // not end by itself within the deadline (stopped by a hang fault, or hung) is stopped.
            if exited[PLANT] && plant_gone_at.is_none() {
                plant_gone_at = Some(now);
            }
            if plant_gone_at.is_some_and(|t| now.duration_since(t) > HEARTBEAT_DEADLINE)
                && !exited[CONTROL]
            {
                if hung.is_none() && !finished[CONTROL] {
                    hung = Some(format!(
                        "the control process did not end within {} ms of the plant: it was stopped",
                        HEARTBEAT_DEADLINE.as_millis()
                    ));
                }
                // SAFETY: signals to our own child.
                unsafe {
                    libc::kill(pids[CONTROL] as libc::pid_t, libc::SIGCONT);
                }
                children.stop();
            }
            // A lockstep child whose heartbeat stopped ends the run (no interlock in lockstep: nothing to
            // wait for).
            if !realtime && hung.is_none() {
                let beats = guard.heartbeats();
                let deadline_ns = HEARTBEAT_DEADLINE.as_nanos() as u64;
                if let Some(c) = [PLANT, CONTROL]
                    .into_iter()
                    .find(|&c| !finished[c] && beats.silent_ns(c, now_ns) > deadline_ns)
                {
                    hung = Some(format!(
                        "the {} process's heartbeat stopped at {} for more than {} ms: the run was stopped",
                        CHILD_NAMES[c],
                        beats.heartbeat(c),
                        HEARTBEAT_DEADLINE.as_millis()
                    ));
                    ports.word.command = SupervisorCommand::Stop.as_u32();
                    ports.publish();
                    children.stop();
                }
            }
            if rt_core::process::stop_requested() && !interrupted {
                interrupted = true;
                ports.word.command = SupervisorCommand::Stop.as_u32();
            }
            let g = &guard.word;
            let word = &mut ports.word;
            word.latched = g.latched;
            word.reason = g.reason;
            word.layer = g.layer;
            word.fault_tick = g.fault_tick;
            word.trip_tick = g.trip_tick;
            word.reset_seq = g.reset_seq;
            ports.publish();
            ports.relay.on_interlock(&ports.word);
            // Sleep a loop period, or exactly until a fault's delivery time when that comes sooner.
            let next = MonotonicClock.now_ns() + SUPERVISOR_PERIOD.as_nanos() as u64;
            let due = if realtime {
                guard
                    .next_delivery_ns(&latest[PLANT].unwrap_or_default())
                    .filter(|&d| d < next)
            } else {
                None
            };
            latency::baseline::sleep_until_ns(due.unwrap_or(next));
        }
        let wall_s = wall0.elapsed().as_secs_f64();
        if realtime {
            guard.note_gap(MonotonicClock.now_ns(), &latest[PLANT].unwrap_or_default());
        }
        plant_ring.drain(|r| merger.push_plant(r));
        control_ring.drain(|r| merger.push_control(r));
        merger.emit(true, |row| {
            if push_err.is_none() {
                if let Err(e) = writer.push(row) {
                    push_err = Some(e);
                }
            }
        });
        if let Some(e) = push_err {
            return Err(e);
        }
        Ok(Watched {
            wall_s,
            hung,
            interrupted,
        })
    }
}
