//! Why a real-time process could not start or finish its run outside the loop: [`ProcessError`], each
//! message one line naming the argument or the file.

use std::path::PathBuf;

use crate::contract::run_config::RunConfigError;

/// An error of the code around a process's loop (arguments, files, the start).
#[derive(Debug, thiserror::Error)]
pub enum ProcessError {
    /// `--help`: the usage line.
    #[error("usage: {program} --config RUN.toml (started by `eha run`, which writes the file)")]
    Usage { program: String },
    #[error("unknown argument '{arg}' (usage: {program} --config RUN.toml)")]
    UnknownArgument { program: String, arg: String },
    #[error("missing --config RUN.toml (usage: {program} --config RUN.toml)")]
    MissingConfig { program: String },
    /// A file that could not be read or written.
    #[error("{}: {source}", .path.display())]
    File {
        path: PathBuf,
        source: std::io::Error,
    },
    /// The run configuration the supervisor wrote does not parse.
    #[error("{}: {source}", .path.display())]
    RunConfig {
        path: PathBuf,
        source: RunConfigError,
    },
    /// A JSON file the process writes could not be serialised.
    #[error("{}: {source}", .path.display())]
    Json {
        path: PathBuf,
        source: serde_json::Error,
    },
    /// A Stop, SIGTERM or SIGINT came before the supervisor's start.
    #[error("stopped before the start")]
    StoppedBeforeStart,
    #[error("no start from the supervisor within {} ms", .timeout_ns / 1_000_000)]
    NoStart { timeout_ns: u64 },
}

impl ProcessError {
    /// An I/O error on `path`.
    pub fn file(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        ProcessError::File {
            path: path.into(),
            source,
        }
    }
}
