//! Studies: scenarios (loading, the built-in catalogue), and later sim, replay and campaigns.

pub mod campaign;
pub mod evaluate;
pub mod fault_scenarios;
pub mod injected;
pub mod replay;
pub mod scenarios;
pub mod sim;
pub mod sim_cmd;
pub mod trips;

#[cfg(test)]
mod range_tests;
#[cfg(test)]
mod sim_tests;
