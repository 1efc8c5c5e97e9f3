//! The contract between the processes and their users: the channels and their payloads, the parameter set,
//! the scenarios and their checks, the process faults, the interlock policy and the run configuration.

pub mod channels;
pub mod interlock;
pub mod params;
pub mod payloads;
pub mod process_faults;
pub mod run_config;
pub mod scenario;
pub mod scenario_check;
