//! Errors of the `eha` CLI and the exit codes of docs/DESIGN.md section 7.
//!
//! 0 ran and met its expectations; 1 ran and did not; 2 invalid input (the message names the file or flag,
//! the field and the valid range); 3 infrastructure failure.

use std::fmt;

/// Exit code: ran and met its expectations.
pub const EXIT_OK: i32 = 0;
/// Exit code: ran and did not meet its expectations.
pub const EXIT_FAILED: i32 = 1;
/// Exit code: invalid input.
pub const EXIT_INVALID: i32 = 2;
/// Exit code: infrastructure failure (an I/O error, a missing resource of the machine).
pub const EXIT_INFRA: i32 = 3;

/// An error that ends a command: printed as one line, mapped to an exit code.
#[derive(Debug)]
pub enum CliError {
    /// Bad input from the user: exit code 2.
    Invalid(String),
    /// The machine or the environment failed us: exit code 3.
    Infra(String),
}

impl CliError {
    pub fn invalid(msg: impl Into<String>) -> Self {
        CliError::Invalid(msg.into())
    }
    pub fn infra(msg: impl Into<String>) -> Self {
        CliError::Infra(msg.into())
    }
    pub fn exit_code(&self) -> i32 {
        match self {
            CliError::Invalid(_) => EXIT_INVALID,
            CliError::Infra(_) => EXIT_INFRA,
        }
    }
}

impl fmt::Display for CliError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CliError::Invalid(m) | CliError::Infra(m) => f.write_str(m),
        }
    }
}

impl std::error::Error for CliError {}

impl From<std::io::Error> for CliError {
    fn from(e: std::io::Error) -> Self {
        CliError::Infra(e.to_string())
    }
}

/// The result of a command: its exit code, or the error that ended it.
pub type CliResult = Result<i32, CliError>;

/// A warning on stderr: `eha: warning: ...`, or under `--json` one JSON line `{"warning": ...}`.
pub fn warn(json: bool, message: &str) {
    if json {
        eprintln!("{}", serde_json::json!({ "warning": message }));
    } else {
        eprintln!("eha: warning: {message}");
    }
}

/// An error as the one JSON object `--json` prints on stderr: `{"error": ..., "exit_code": ...}`.
pub fn json_error(message: &str, exit_code: i32) -> String {
    serde_json::json!({ "error": message, "exit_code": exit_code }).to_string()
}
