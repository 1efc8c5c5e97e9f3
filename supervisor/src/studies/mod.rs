//! Studies: scenarios (loading, validation, the built-in catalogue), the in-process simulation (`eha sim`),
//! its evaluation and interlock trips, the detectability of a fault (monitors off), injected and process faults, `eha replay`, a run's JUnit XML, and
//! campaigns.

pub mod campaign;
pub mod detectability;
pub mod evaluate;
pub mod fault_scenarios;
pub mod injected;
pub mod rate;
pub mod replay;
pub mod run_junit;
pub mod scenarios;
pub mod sim;
pub mod sim_cmd;
pub mod trips;

#[cfg(test)]
mod monitor_table_tests;
#[cfg(test)]
mod range_tests;
#[cfg(test)]
mod rate_tests;
#[cfg(test)]
mod sim_tests;
