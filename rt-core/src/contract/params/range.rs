//! Valid ranges: [`Range`] (open or closed ends, printed as `0 < x <= 1`), the checks of one value against
//! its range, the number format of the messages ([`fmt_num`]) and [`EhaParams::range_text`], the range of a
//! key as its errors print it.

use super::error::ParamError;
use super::EhaParams;
use std::fmt;

/// A valid range `lo ..= hi` with open or closed ends, printed as `0 < x <= 1`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    pub lo: f64,
    pub hi: f64,
    pub lo_closed: bool,
    pub hi_closed: bool,
}

impl Range {
    /// `lo < x <= hi`.
    pub const fn above(lo: f64, hi: f64) -> Self {
        Range {
            lo,
            hi,
            lo_closed: false,
            hi_closed: true,
        }
    }
    /// `lo <= x <= hi`.
    pub const fn within(lo: f64, hi: f64) -> Self {
        Range {
            lo,
            hi,
            lo_closed: true,
            hi_closed: true,
        }
    }
    /// `lo < x < hi`.
    pub const fn strictly(lo: f64, hi: f64) -> Self {
        Range {
            lo,
            hi,
            lo_closed: false,
            hi_closed: false,
        }
    }
    /// Whether `x` is inside (false for NaN).
    pub fn contains(&self, x: f64) -> bool {
        let lo_ok = if self.lo_closed {
            x >= self.lo
        } else {
            x > self.lo
        };
        let hi_ok = if self.hi_closed {
            x <= self.hi
        } else {
            x < self.hi
        };
        lo_ok && hi_ok
    }
    /// The range written for a key, e.g. `0 < jack.bore_m <= 1`.
    pub fn describe(&self, name: &str) -> String {
        format!(
            "{} {} {} {} {}",
            fmt_num(self.lo),
            if self.lo_closed { "<=" } else { "<" },
            name,
            if self.hi_closed { "<=" } else { "<" },
            fmt_num(self.hi)
        )
    }
}

/// A number as messages print it: plain, or with an exponent when very large or small (`1e300`, never
/// 301 digits).
pub fn fmt_num(x: f64) -> String {
    if x != 0.0 && (x.abs() >= 1e6 || x.abs() < 1e-3) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

impl fmt::Display for Range {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.describe("x"))
    }
}

/// Checks one value: finite and inside its range.
pub fn check(path: &str, value: f64, range: Range) -> Result<(), ParamError> {
    if !value.is_finite() {
        return Err(ParamError::NotFinite {
            path: path.to_string(),
            value,
            range: range.describe(path),
        });
    }
    if !range.contains(value) {
        return Err(ParamError::OutOfRange {
            path: path.to_string(),
            value,
            range: range.describe(path),
        });
    }
    Ok(())
}

/// Checks one integer: inside `lo ..= hi`.
pub(super) fn check_int(path: &str, value: u64, lo: u64, hi: u64) -> Result<(), ParamError> {
    if value < lo || value > hi {
        return Err(ParamError::OutOfRange {
            path: path.to_string(),
            value: value as f64,
            range: format!("{lo} <= {path} <= {hi} (integer)"),
        });
    }
    Ok(())
}

/// `0 < x <= hi`, the range of most positive quantities.
pub(super) const fn pos(hi: f64) -> Range {
    Range::above(0.0, hi)
}

/// `0 <= x <= hi`, the range of quantities that may be zero (a friction, a leakage, a noise).
pub(super) const fn nonneg(hi: f64) -> Range {
    Range::within(0.0, hi)
}

impl EhaParams {
    /// The valid range of the numeric key `path` (`hydraulic.bulk_modulus_pa`) as its errors print it, found by
    /// asking [`EhaParams::validate`] itself about an invalid value of that key (so it cannot drift from the
    /// check); `None` for a key that is not a number with a range.
    pub fn range_text(path: &str) -> Option<String> {
        let base = EhaParams::nominal();
        for probe in [
            toml::Value::Float(f64::NAN),
            toml::Value::Integer(0),
            toml::Value::Integer(i64::from(u32::MAX)),
        ] {
            let mut value = probe;
            for part in path.rsplit('.') {
                let mut t = toml::Table::new();
                t.insert(part.to_string(), value);
                value = toml::Value::Table(t);
            }
            let Ok(text) = toml::to_string(&value) else {
                return None;
            };
            match base.with_overrides(&text) {
                Err(ParamError::NotFinite { path: p, range, .. })
                | Err(ParamError::OutOfRange { path: p, range, .. })
                    if p == path =>
                {
                    return Some(range)
                }
                _ => {}
            }
        }
        None
    }
}
