//! `eha doctor` (being written).

use crate::error::CliResult;

/// Arguments of `eha doctor`.
#[derive(Debug, clap::Args)]
pub struct DoctorArgs {}

/// Runs `eha doctor`.
pub fn run(_args: &DoctorArgs) -> CliResult {
    Err(crate::error::CliError::infra("eha doctor is not built yet"))
}
