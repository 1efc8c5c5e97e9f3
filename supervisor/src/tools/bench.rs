//! `eha bench` (being written).

use crate::error::CliResult;

/// Arguments of `eha bench`.
#[derive(Debug, clap::Args)]
pub struct BenchArgs {}

/// Runs `eha bench`.
pub fn run(_args: &BenchArgs) -> CliResult {
    Err(crate::error::CliError::infra("eha bench is not built yet"))
}
