//! The periodic executor. It knows nothing about the EHA (DESIGN.md section 6).
//!
//! - [`clock`]: the clock abstraction, monotonic (CLOCK_MONOTONIC, clock_nanosleep TIMER_ABSTIME) or logical.
//! - [`schedule`]: all period, release, rate-group, overrun and stall arithmetic, in one place.
//! - [`executor`]: the loop driver that waits for releases, applies the policies and keeps the timing records:
//!   the leader's loop (the plant, on its own timer).
//! - [`follower`]: the loop released by the leader's samples (the controller), waiting through a trait.
//! - [`rt_setup`]: real-time setup of a process (SCHED_FIFO, affinity, mlockall, prefault, timer slack),
//!   each step verified by reading the state back from the OS.
//! - [`pm_qos`]: the PM QoS request (`/dev/cpu_dma_latency` held at 0 us) a real-time process keeps while
//!   it runs, reported as requested vs in effect.

pub mod clock;
pub mod events;
pub mod executor;
pub mod follower;
pub mod pm_qos;
pub mod rt_setup;
pub mod schedule;
