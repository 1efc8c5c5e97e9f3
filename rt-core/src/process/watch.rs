//! The processes' watch of the supervisor (docs/DESIGN.md section 4): one look at the supervisor's word, the
//! stop flag and the death signal gives one [`WatchDecision`], which each process handles in one `match`.
//!
//! The decision, first row that holds (a test enumerates every combination):
//!
//! | stop signal | parent gone | word says stop | heartbeat older than the deadline | reset | new latch | decision |
//! |---|---|---|---|---|---|---|
//! | yes | yes | - | - | - | - | `SupervisorLost` (the death signal) |
//! | yes | no | - | - | - | - | `Stop` |
//! | no | - | yes | - | - | - | `Stop` |
//! | no | - | no | yes | - | - | `SupervisorLost` |
//! | no | - | no | no | yes | yes | `ResetThenLatch` (a reset and a new latch in one word) |
//! | no | - | no | no | yes | no | `Reset` |
//! | no | - | no | no | no | yes | `Latch` |
//! | no | - | no | no | no | no | `CarryOn` |
//!
//! The heartbeat deadline runs on the process's own clock from the later of the last change seen and the
//! end of the process's own newest late wake-up: a host stall that froze everyone is not held against the
//! supervisor. Allocation-free: it runs in the loop.

use crate::contract::payloads::{InterlockV1, SupervisorCommand};

/// What a look at the supervisor asks of a process.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WatchDecision {
    CarryOn,
    /// A newly latched supervisor interlock: go to the safe state.
    Latch,
    /// A reset of the interlock: leave the safe state.
    Reset,
    /// A reset, then a new latch, seen in one word.
    ResetThenLatch,
    /// Stop the run (the supervisor's word, or SIGTERM / SIGINT).
    Stop,
    /// The supervisor is gone (its heartbeat stopped, or the death signal): safe state, then exit.
    SupervisorLost,
}

/// What one look found, before the decision.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Seen {
    pub stop_signal: bool,
    pub parent_gone: bool,
    pub word_stop: bool,
    pub heartbeat_late: bool,
    pub reset: bool,
    pub latched: bool,
}

/// The module table.
pub fn decide(s: &Seen) -> WatchDecision {
    use WatchDecision::*;
    match (s.stop_signal, s.parent_gone) {
        (true, true) => return SupervisorLost,
        (true, false) => return Stop,
        _ => {}
    }
    if s.word_stop {
        return Stop;
    }
    if s.heartbeat_late {
        return SupervisorLost;
    }
    match (s.reset, s.latched) {
        (true, true) => ResetThenLatch,
        (true, false) => Reset,
        (false, true) => Latch,
        (false, false) => CarryOn,
    }
}

/// The supervisor's heartbeat, latch and reset sequence as a process last saw them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SupervisorWatch {
    deadline_ns: u64,
    heartbeat: u64,
    since_ns: u64,
    /// The trip tick of the supervisor latch last applied (a latch word is applied once).
    applied_trip: Option<u64>,
    reset_seq: u64,
    /// The parent's pid at start (the death signal comes with another one).
    parent: u32,
}

impl SupervisorWatch {
    /// A watch starting at `now_ns` whose supervisor is process `parent`.
    pub fn new(deadline_ns: u64, now_ns: u64, parent: u32) -> SupervisorWatch {
        SupervisorWatch {
            deadline_ns,
            heartbeat: 0,
            since_ns: now_ns,
            applied_trip: None,
            reset_seq: 0,
            parent,
        }
    }

    /// Looks at the newest word `w` (None: none received yet) at `now_ns`, with the stop flag and the
    /// death signal; `own_late_until_ns` = the end of the process's newest late wake-up (0 if none).
    pub fn look(
        &mut self,
        w: Option<&InterlockV1>,
        now_ns: u64,
        own_late_until_ns: u64,
    ) -> WatchDecision {
        let stop_signal = super::stop_requested();
        let parent_gone =
            stop_signal && (super::parent_died() || super::parent_pid() != self.parent);
        let seen = self.observe(w, now_ns, own_late_until_ns, stop_signal, parent_gone);
        decide(&seen)
    }

    /// The look without the process-wide flags (what [`look`](Self::look) adds), for tests.
    pub fn observe(
        &mut self,
        w: Option<&InterlockV1>,
        now_ns: u64,
        own_late_until_ns: u64,
        stop_signal: bool,
        parent_gone: bool,
    ) -> Seen {
        let mut s = Seen {
            stop_signal,
            parent_gone,
            ..Seen::default()
        };
        self.since_ns = self.since_ns.max(own_late_until_ns);
        if let Some(w) = w {
            if w.supervisor_heartbeat != self.heartbeat {
                self.heartbeat = w.supervisor_heartbeat;
                self.since_ns = self.since_ns.max(now_ns);
            }
            s.word_stop = w.command == SupervisorCommand::Stop.as_u32();
            if w.reset_seq > self.reset_seq {
                self.reset_seq = w.reset_seq;
                s.reset = true;
            }
            if w.latched == 1 && self.applied_trip != Some(w.trip_tick) {
                self.applied_trip = Some(w.trip_tick);
                s.latched = true;
            }
        }
        s.heartbeat_late = now_ns.saturating_sub(self.since_ns) > self.deadline_ns;
        s
    }

    /// The newest reset sequence applied.
    pub fn reset_seq(&self) -> u64 {
        self.reset_seq
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_enumerated() {
        use WatchDecision::*;
        for bits in 0u32..64 {
            let b = |i: u32| bits & (1 << i) != 0;
            let s = Seen {
                stop_signal: b(0),
                parent_gone: b(1),
                word_stop: b(2),
                heartbeat_late: b(3),
                reset: b(4),
                latched: b(5),
            };
            let want = if s.stop_signal && s.parent_gone {
                SupervisorLost
            } else if s.stop_signal || s.word_stop {
                Stop
            } else if s.heartbeat_late {
                SupervisorLost
            } else if s.reset && s.latched {
                ResetThenLatch
            } else if s.reset {
                Reset
            } else if s.latched {
                Latch
            } else {
                CarryOn
            };
            assert_eq!(decide(&s), want, "{s:?}");
        }
    }

    fn word(heartbeat: u64, latched: bool, trip: u64, reset_seq: u64) -> InterlockV1 {
        InterlockV1 {
            supervisor_heartbeat: heartbeat,
            latched: u32::from(latched),
            trip_tick: trip,
            reset_seq,
            command: SupervisorCommand::Run.as_u32(),
            ..InterlockV1::default()
        }
    }

    #[test]
    fn a_latch_is_applied_once_and_a_reset_with_a_new_latch_gives_both() {
        let mut w = SupervisorWatch::new(1_000, 0, 1);
        let d = |w: &mut SupervisorWatch, x: &InterlockV1, t| {
            decide(&w.observe(Some(x), t, 0, false, false))
        };
        assert_eq!(d(&mut w, &word(1, false, 0, 0), 10), WatchDecision::CarryOn);
        assert_eq!(d(&mut w, &word(2, true, 50, 0), 20), WatchDecision::Latch);
        assert_eq!(d(&mut w, &word(3, true, 50, 0), 30), WatchDecision::CarryOn);
        assert_eq!(
            d(&mut w, &word(4, true, 90, 1), 40),
            WatchDecision::ResetThenLatch
        );
        assert_eq!(d(&mut w, &word(5, false, 0, 2), 50), WatchDecision::Reset);
        assert_eq!(w.reset_seq(), 2);
    }

    #[test]
    fn the_heartbeat_deadline_discounts_the_processes_own_stall() {
        let mut w = SupervisorWatch::new(1_000, 0, 1);
        let x = word(1, false, 0, 0);
        assert_eq!(
            decide(&w.observe(Some(&x), 100, 0, false, false)),
            WatchDecision::CarryOn
        );
        // The same heartbeat 1.5 deadlines later: lost, unless the process itself was frozen until 900.
        assert_eq!(
            decide(&w.clone().observe(Some(&x), 1_600, 0, false, false)),
            WatchDecision::SupervisorLost
        );
        assert_eq!(
            decide(&w.observe(Some(&x), 1_600, 900, false, false)),
            WatchDecision::CarryOn
        );
    }
}
