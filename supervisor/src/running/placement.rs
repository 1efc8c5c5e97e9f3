//! What a real-time run asks of the host besides its own setup: whether it holds the PM QoS request, and
//! whether the placement of the two processes keeps the design's exchange (docs/DESIGN.md sections 1 and 2).
//!
//! The controller is released by the plant's sample notification. It must run on the same CPU as the plant
//! and above it in SCHED_FIFO priority: then it preempts the plant at the notification and its command is
//! published within microseconds of the sample, before the plant can run again. At or below the plant's
//! priority, or on another CPU, it waits for a wake-up of its own and commands come late (1.3 to 15 % of
//! them in the A/B runs measured on the project's VM). [`check`] says which of these a placement breaks, as a
//! list a test enumerates; `eha run` prints it as one warning line and `eha doctor` as an item.

use rt_core::contract::run_config::{Placement, RunMode};

/// Whether the real-time processes hold the PM QoS request: command line (`--no-pm-qos`) > scenario
/// (`[realtime] pm_qos`) > default (on). Lockstep never does (no wall clock to protect).
pub fn pm_qos_requested(mode: RunMode, no_pm_qos_flag: bool, scenario: Option<bool>) -> bool {
    mode == RunMode::Realtime && !no_pm_qos_flag && scenario.unwrap_or(true)
}

/// One way a real-time placement defeats the design's exchange.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Problem {
    /// A process without SCHED_FIFO: anything on its CPU delays it.
    NotFifo { who: &'static str },
    /// The controller's priority is not above the plant's: the notification does not preempt the plant.
    ControllerNotAbove { plant: u8, control: u8 },
    /// A process not pinned: the scheduler may put the two on different CPUs.
    NotPinned { who: &'static str },
    /// The two on different CPUs: the controller waits for a wake-up of its own.
    OtherCpus { plant: usize, control: usize },
}

impl Problem {
    pub fn text(&self) -> String {
        match *self {
            Problem::NotFifo { who } => format!("the {who} is not at SCHED_FIFO"),
            Problem::ControllerNotAbove { plant, control } => format!(
                "the controller's SCHED_FIFO priority {control} is not above the plant's {plant}"
            ),
            Problem::NotPinned { who } => format!("the {who} is not pinned to a CPU"),
            Problem::OtherCpus { plant, control } => {
                format!("the controller is on CPU {control}, the plant on CPU {plant}")
            }
        }
    }
}

/// What a real-time placement breaks (empty: none). Lockstep has no such constraint.
pub fn check(mode: RunMode, plant: &Placement, control: &Placement) -> Vec<Problem> {
    if mode != RunMode::Realtime {
        return Vec::new();
    }
    let mut out = Vec::new();
    match (plant.priority, control.priority) {
        (Some(p), Some(c)) if c <= p => out.push(Problem::ControllerNotAbove {
            plant: p,
            control: c,
        }),
        (p, c) => {
            if p.is_none() {
                out.push(Problem::NotFifo { who: "plant" });
            }
            if c.is_none() {
                out.push(Problem::NotFifo { who: "controller" });
            }
        }
    }
    match (plant.cpu, control.cpu) {
        (Some(p), Some(c)) if p != c => out.push(Problem::OtherCpus {
            plant: p,
            control: c,
        }),
        (p, c) => {
            if p.is_none() {
                out.push(Problem::NotPinned { who: "plant" });
            }
            if c.is_none() {
                out.push(Problem::NotPinned { who: "controller" });
            }
        }
    }
    out
}

/// The one-line warning for a placement that breaks the exchange, if it does.
pub fn warning(mode: RunMode, plant: &Placement, control: &Placement) -> Option<String> {
    let problems = check(mode, plant, control);
    (!problems.is_empty()).then(|| {
        let what: Vec<String> = problems.iter().map(Problem::text).collect();
        format!(
            "placement defeats the design: {}; the controller must be on the plant's CPU and above it in \
             SCHED_FIFO priority, or commands come late (1.3-15 % measured)",
            what.join(", ")
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(cpu: Option<usize>, priority: Option<u8>) -> Placement {
        Placement {
            cpu,
            priority,
            pm_qos: true,
        }
    }

    #[test]
    fn placements_and_what_they_break() {
        use Problem::*;
        let rt = RunMode::Realtime;
        let cases: Vec<(Placement, Placement, Vec<Problem>)> = vec![
            // The design's default: same CPU, controller one above.
            (at(Some(1), Some(80)), at(Some(1), Some(81)), vec![]),
            (at(Some(0), Some(10)), at(Some(0), Some(99)), vec![]),
            // Same priority, and below.
            (
                at(Some(1), Some(80)),
                at(Some(1), Some(80)),
                vec![ControllerNotAbove {
                    plant: 80,
                    control: 80,
                }],
            ),
            (
                at(Some(1), Some(81)),
                at(Some(1), Some(80)),
                vec![ControllerNotAbove {
                    plant: 81,
                    control: 80,
                }],
            ),
            // Another CPU.
            (
                at(Some(1), Some(80)),
                at(Some(0), Some(81)),
                vec![OtherCpus {
                    plant: 1,
                    control: 0,
                }],
            ),
            // Both wrong.
            (
                at(Some(1), Some(80)),
                at(Some(0), Some(79)),
                vec![
                    ControllerNotAbove {
                        plant: 80,
                        control: 79,
                    },
                    OtherCpus {
                        plant: 1,
                        control: 0,
                    },
                ],
            ),
            // Not real-time scheduled, not pinned.
            (
                at(Some(1), None),
                at(Some(1), Some(81)),
                vec![NotFifo { who: "plant" }],
            ),
            (
                at(None, Some(80)),
                at(None, Some(81)),
                vec![NotPinned { who: "plant" }, NotPinned { who: "controller" }],
            ),
            (
                at(Some(1), None),
                at(None, None),
                vec![
                    NotFifo { who: "plant" },
                    NotFifo { who: "controller" },
                    NotPinned { who: "controller" },
                ],
            ),
        ];
        for (plant, control, want) in cases {
            assert_eq!(check(rt, &plant, &control), want, "{plant:?} {control:?}");
            assert_eq!(warning(rt, &plant, &control).is_some(), !want.is_empty());
            // Lockstep has no such constraint.
            assert!(check(RunMode::Lockstep, &plant, &control).is_empty());
        }
        let w = warning(rt, &at(Some(1), Some(80)), &at(Some(0), Some(80))).unwrap();
        assert!(!w.contains('\n'));
        assert!(w.contains("priority 80 is not above the plant's 80"), "{w}");
        assert!(w.contains("CPU 0, the plant on CPU 1"), "{w}");
    }

    #[test]
    fn pm_qos_precedence_flag_then_scenario_then_on() {
        let rt = RunMode::Realtime;
        let cases = [
            // (flag --no-pm-qos, scenario key, requested)
            (false, None, true),
            (false, Some(true), true),
            (false, Some(false), false),
            (true, None, false),
            (true, Some(true), false),
            (true, Some(false), false),
        ];
        for (flag, scenario, want) in cases {
            assert_eq!(
                pm_qos_requested(rt, flag, scenario),
                want,
                "{flag} {scenario:?}"
            );
            assert!(!pm_qos_requested(RunMode::Lockstep, flag, scenario));
        }
    }
}
