//! Outputs: run directories (and later traces, reports, plots).

pub mod run_dir;
