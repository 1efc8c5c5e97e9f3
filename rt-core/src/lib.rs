//! Real-time core of the EHA emulator.
//!
//! Two modules that never import each other (DESIGN.md section 6):
//! - [`exec`]: the periodic executor. It knows nothing about the EHA: clocks (monotonic or logical), periodic
//!   release in integer nanoseconds, rate groups, overrun and stall policies, per-cycle timing records and the
//!   verified real-time setup of a process.
//! - [`contract`]: what the processes agree on: payload types, channel names, parameter and scenario types.
//!
//! [`units`] holds the parsing of durations (`100us`, `10s`) that both use.

pub mod contract;
pub mod exec;
pub mod ipc;
pub mod process;
pub mod shm_ring;
pub mod units;
