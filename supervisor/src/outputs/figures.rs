//! The figures of a run directory: the paper's figures 16-21 and the aerodynamic torque, in `plots/`.

use std::path::Path;

use super::plots::{paper_figures, plot_figures};
use super::trace::TraceData;
use crate::error::CliError;

/// Draws the run's figures into `dir/plots/`; returns the files written, relative to `dir`.
pub fn write_run_figures(
    dir: &Path,
    data: &TraceData,
    title: &str,
) -> Result<Vec<String>, CliError> {
    let plots = dir.join("plots");
    std::fs::create_dir_all(&plots)
        .map_err(|e| CliError::infra(format!("{}: {e}", plots.display())))?;
    let rep = plot_figures(&plots, data, &paper_figures(), title)?;
    Ok(rep
        .written
        .iter()
        .filter_map(|p| p.file_name())
        .map(|f| format!("plots/{}", f.to_string_lossy()))
        .collect())
}
