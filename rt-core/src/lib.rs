//! Real-time core of the EHA emulator.
//!
//! Two modules that never import each other (docs/DESIGN.md section 6):
//! - [`exec`]: the periodic executor. It knows nothing about the EHA: clocks (monotonic or logical), periodic
//!   release in integer nanoseconds, rate groups, overrun and stall policies, per-cycle timing records.
//! - [`contract`]: what the processes agree on: payload types, channel names, parameter and scenario types.
//!
//! Beside them: [`os`], what a real-time process asks of the OS (SCHED_FIFO, affinity, locked and prefaulted
//! memory, timer slack, the PM QoS request), each verified by reading it back; [`ipc`], the iceoryx2 ports
//! of the channels; [`process`], what both real-time processes do around their loop; [`shm_ring`],
//! the shared-memory record ring; [`units`], the parsing of durations (`100us`, `10s`) that all use.

pub mod contract;
pub mod exec;
pub mod ipc;
pub mod os;
pub mod process;
pub mod shm_ring;
pub mod units;
