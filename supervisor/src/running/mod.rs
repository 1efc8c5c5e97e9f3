//! Running and watching the real-time processes: `eha run` (real time and lockstep), the record merge, the
//! replay schedule, and `eha clean`.

pub mod clean;
pub mod guard;
pub mod merge;
pub mod placement;
pub mod relay;
pub mod run_cmd;
pub mod schedule;
pub mod soak;
