//! Running and watching the real-time processes: `eha run` (real time and lockstep) and `eha soak`, the
//! supervisor's layer of the interlock, the record merge, the telemetry relay for monitors, the placement of
//! the processes, the applied inputs `eha replay` reads, and `eha clean`.

pub mod applied_inputs;
pub mod children;
pub mod clean;
pub mod guard;
pub mod merge;
pub mod placement;
pub mod relay;
pub mod run_cmd;
pub mod run_report;
pub mod soak;
pub mod supervise;
