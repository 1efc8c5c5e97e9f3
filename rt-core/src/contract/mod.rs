//! The contract between the processes and their users: parameters (and later payloads, channels, scenarios).

pub mod channels;
pub mod params;
pub mod payloads;
pub mod run_config;
pub mod scenario;
