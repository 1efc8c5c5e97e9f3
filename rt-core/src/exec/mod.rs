//! The periodic executor. It knows nothing about the EHA (docs/DESIGN.md section 6).
//!
//! - [`clock`]: the clock abstraction, monotonic (CLOCK_MONOTONIC, clock_nanosleep TIMER_ABSTIME) or logical.
//! - [`schedule`]: all period, release, rate-group, overrun and stall arithmetic, in one place.
//! - [`executor`]: the loop driver that waits for releases, applies the policies and keeps the timing records:
//!   the leader's loop (the plant, on its own timer).
//! - [`follower`]: the loop released by the leader's samples (the controller), waiting through a trait.
//! - [`events`]: fixed-capacity logs of a loop's stalls and anchor changes, kept without allocation.

pub mod clock;
pub mod events;
pub mod executor;
pub mod follower;
pub mod schedule;
