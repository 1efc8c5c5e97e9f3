//! The contract between the processes and their users: parameters (and later payloads, channels, scenarios).

pub mod channels;
pub mod interlock;
pub mod params;
pub mod payloads;
pub mod process_faults;
pub mod run_config;
pub mod scenario;
pub mod scenario_check;
