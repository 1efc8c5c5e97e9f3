//! Outputs: run directories, traces and their hash, binary records, tracking metrics, plots, progress, the
//! JUnit file.

pub mod hash;
pub mod junit;
pub mod metrics;
pub mod plots;
pub mod progress;
pub mod records;
pub mod report;
pub mod run_dir;
pub mod trace;

/// `v` with `prec` decimals, as a user reads it: a value that rounds to zero prints without a sign (never
/// `-0.000`).
pub fn fixed(v: f64, prec: usize) -> String {
    let s = format!("{v:.prec$}");
    match s.strip_prefix('-') {
        Some(rest) if rest.bytes().all(|b| b == b'0' || b == b'.') => rest.to_string(),
        _ => s,
    }
}

/// `n` and the noun, pluralised by appending `s` (`1 fault`, `2 faults`).
pub fn count(n: usize, noun: &str) -> String {
    if n == 1 {
        format!("1 {noun}")
    } else {
        format!("{n} {noun}s")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fixed_never_prints_negative_zero_and_count_pluralises() {
        assert_eq!(fixed(-0.0, 3), "0.000");
        assert_eq!(fixed(-0.0001, 3), "0.000");
        assert_eq!(fixed(-0.0006, 3), "-0.001");
        assert_eq!(fixed(1.23456, 2), "1.23");
        assert_eq!(fixed(-12.5, 1), "-12.5");
        assert_eq!(fixed(f64::NAN, 2), "NaN");
        assert_eq!(fixed(f64::NEG_INFINITY, 2), "-inf");
        assert_eq!(count(0, "fault"), "0 faults");
        assert_eq!(count(1, "fault"), "1 fault");
        assert_eq!(count(2, "set-point segment"), "2 set-point segments");
    }
}
