//! Outputs: run directories, traces and their hash, binary records, tracking metrics, plots, progress.

pub mod figures;
pub mod hash;
pub mod metrics;
pub mod plots;
pub mod progress;
pub mod records;
pub mod report;
pub mod run_dir;
pub mod trace;
