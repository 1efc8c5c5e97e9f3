//! `eha aero` (being written).

use crate::error::CliResult;

/// Arguments of `eha aero`.
#[derive(Debug, clap::Args)]
pub struct AeroArgs {}

/// Runs `eha aero`.
pub fn run(_args: &AeroArgs) -> CliResult {
    Err(crate::error::CliError::infra("eha aero is not built yet"))
}
