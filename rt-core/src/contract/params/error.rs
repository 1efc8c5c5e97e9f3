//! Why a parameter file (or an override) was refused: [`ParamError`], whose messages name the key, the
//! value and the valid range.

use super::range::fmt_num;

/// Why a parameter file (or an override) was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    #[error("parameter file is not valid TOML: {0}")]
    Syntax(String),
    #[error("unknown parameter key `{path}` (see `eha params` for the keys)")]
    UnknownKey { path: String },
    #[error("missing parameter key `{path}`")]
    MissingKey { path: String },
    #[error("parameter `{path}` has the wrong type: expected {expected}, found {found}")]
    WrongType {
        path: String,
        expected: &'static str,
        found: &'static str,
    },
    #[error("parameter `{path}` = {} is not a finite number (valid: {range})", fmt_num(*.value))]
    NotFinite {
        path: String,
        value: f64,
        range: String,
    },
    #[error("parameter `{path}` = {} is out of range (valid: {range})", fmt_num(*.value))]
    OutOfRange {
        path: String,
        value: f64,
        range: String,
    },
    #[error("parameters inconsistent: {0}")]
    Inconsistent(String),
}
