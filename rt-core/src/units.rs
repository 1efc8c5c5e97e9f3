//! Durations written as the CLI and the scenario files write them: `100us`, `500ms`, `10s`, `1h`.
//!
//! Every duration is an integer number of nanoseconds (docs/DESIGN.md section 1: all periods are integer ns). A
//! fractional value (`0.5s`, `2.5ms`) is accepted when it is an exact number of nanoseconds.

use std::fmt;

/// Why a duration could not be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DurationError {
    #[error("empty duration (write e.g. 100us, 500ms, 10s, 1h)")]
    Empty,
    #[error("'{0}' has no unit: write {0}s, {0}ms or {0}us (units ns, us, ms, s, min, h)")]
    NoUnit(String),
    #[error("'{0}' is negative (a duration is 0 or more, e.g. 100us, 500ms, 10s)")]
    Negative(String),
    #[error("'{0}': unknown unit (units ns, us, ms, s, min, h)")]
    UnknownUnit(String),
    #[error("'{0}' is not a number followed by a unit (e.g. 100us, 500ms, 10s, 1h)")]
    Malformed(String),
    #[error("'{0}' is not a whole number of nanoseconds")]
    NotWholeNs(String),
    #[error("'{0}' is too long (at most 584 years)")]
    Overflow(String),
}

const UNITS: [(&str, u64); 6] = [
    ("ns", 1),
    ("us", 1_000),
    ("ms", 1_000_000),
    ("s", 1_000_000_000),
    ("min", 60_000_000_000),
    ("h", 3_600_000_000_000),
];

/// Parses `100us`, `2.5ms`, `10s`, `1h` into integer nanoseconds. Zero is allowed here; callers that need a
/// positive duration say so with their own range.
pub fn parse_duration_ns(text: &str) -> Result<u64, DurationError> {
    let s = text.trim();
    if s.is_empty() {
        return Err(DurationError::Empty);
    }
    if s.starts_with('-') {
        return Err(DurationError::Negative(s.to_string()));
    }
    let split = s
        .find(|c: char| !(c.is_ascii_digit() || c == '.'))
        .ok_or_else(|| DurationError::NoUnit(s.to_string()))?;
    let (num, unit) = s.split_at(split);
    if num.is_empty() {
        return Err(DurationError::Malformed(s.to_string()));
    }
    let unit = unit.trim();
    let scale = UNITS
        .iter()
        .find(|(u, _)| *u == unit)
        .map(|(_, k)| *k)
        .ok_or_else(|| DurationError::UnknownUnit(s.to_string()))?;
    let (int_part, frac_part) = match num.split_once('.') {
        Some((i, f)) => (i, f),
        None => (num, ""),
    };
    if int_part.is_empty() && frac_part.is_empty() {
        return Err(DurationError::Malformed(s.to_string()));
    }
    if frac_part.contains('.') {
        return Err(DurationError::Malformed(s.to_string()));
    }
    let overflow = || DurationError::Overflow(s.to_string());
    let int: u64 = if int_part.is_empty() {
        0
    } else {
        int_part.parse().map_err(|_| overflow())?
    };
    let mut total = int.checked_mul(scale).ok_or_else(overflow)?;
    // Fraction digits: exact integer arithmetic, refuse anything below one nanosecond.
    let mut place = scale;
    for d in frac_part.bytes() {
        let digit = u64::from(d - b'0');
        if place % 10 != 0 {
            if digit != 0 {
                return Err(DurationError::NotWholeNs(s.to_string()));
            }
            continue;
        }
        place /= 10;
        total = total.checked_add(digit * place).ok_or_else(overflow)?;
    }
    Ok(total)
}

/// A duration in nanoseconds, printed in the largest unit that keeps it whole (`100us`, `10s`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub struct Ns(pub u64);

impl fmt::Display for Ns {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.0 == 0 {
            return f.write_str("0s");
        }
        for (unit, k) in UNITS.iter().rev() {
            if self.0.is_multiple_of(*k) {
                return write!(f, "{}{}", self.0 / k, unit);
            }
        }
        write!(f, "{}ns", self.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_every_unit() {
        assert_eq!(parse_duration_ns("100us"), Ok(100_000));
        assert_eq!(parse_duration_ns("500ms"), Ok(500_000_000));
        assert_eq!(parse_duration_ns("10s"), Ok(10_000_000_000));
        assert_eq!(parse_duration_ns("1h"), Ok(3_600_000_000_000));
        assert_eq!(parse_duration_ns("2min"), Ok(120_000_000_000));
        assert_eq!(parse_duration_ns("7ns"), Ok(7));
        assert_eq!(parse_duration_ns(" 20us "), Ok(20_000));
    }

    #[test]
    fn fractions_are_exact() {
        assert_eq!(parse_duration_ns("2.5ms"), Ok(2_500_000));
        assert_eq!(parse_duration_ns("0.1s"), Ok(100_000_000));
        assert_eq!(parse_duration_ns(".5us"), Ok(500));
        assert_eq!(parse_duration_ns("1.0ns"), Ok(1));
        assert!(matches!(
            parse_duration_ns("1.5ns"),
            Err(DurationError::NotWholeNs(_))
        ));
    }

    #[test]
    fn refuses_malformed() {
        assert_eq!(parse_duration_ns(""), Err(DurationError::Empty));
        assert!(matches!(
            parse_duration_ns("100"),
            Err(DurationError::NoUnit(_))
        ));
        assert!(matches!(
            parse_duration_ns("10 parsecs"),
            Err(DurationError::UnknownUnit(_))
        ));
        assert!(matches!(
            parse_duration_ns("abc"),
            Err(DurationError::Malformed(_)) | Err(DurationError::UnknownUnit(_))
        ));
        assert!(matches!(
            parse_duration_ns("1.2.3s"),
            Err(DurationError::Malformed(_))
        ));
        assert!(matches!(
            parse_duration_ns("-5s"),
            Err(DurationError::Negative(_))
        ));
        assert!(
            DurationError::NoUnit("10".into())
                .to_string()
                .contains("no unit: write 10s"),
            "a number without its unit says which to write"
        );
        assert!(matches!(
            parse_duration_ns("99999999999999999999h"),
            Err(DurationError::Overflow(_))
        ));
    }

    #[test]
    fn prints_in_largest_whole_unit() {
        assert_eq!(Ns(100_000).to_string(), "100us");
        assert_eq!(Ns(10_000_000_000).to_string(), "10s");
        assert_eq!(Ns(1_500).to_string(), "1500ns");
        assert_eq!(Ns(0).to_string(), "0s");
    }
}
