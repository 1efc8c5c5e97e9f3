//! Java's `%.Nf` for non-negative doubles, so our percentile text matches HdrHistogram's.
//!
//! `java.util.Formatter` rounds the *shortest decimal representation* of the double half-up,
//! while Rust's `{:.N}` rounds the exact binary value half-to-even. They differ when the shortest
//! representation ends in 5 at the cut (e.g. 0.125 with one decimal, or 2.0005 whose binary value
//! lies just below it). This module applies Java's rule to Rust's shortest digits.

use std::fmt::Write as _;

/// Appends `x` with exactly `decimals` fraction digits, rounded the way Java's `%.{decimals}f`
/// rounds. Non-finite or negative inputs fall back to Rust's formatting (never produced here).
pub(crate) fn push_fixed(out: &mut String, x: f64, decimals: usize) {
    if !x.is_finite() || x < 0.0 {
        let _ = write!(out, "{x:.decimals$}");
        return;
    }
    // Shortest round-trip digits: "d.ddde±X" (Rust's `{:e}` uses the shortest representation).
    let mut sci = String::with_capacity(32);
    let _ = write!(sci, "{x:e}");
    let (mantissa, exp) = match sci.split_once('e') {
        Some((m, e)) => (m, e.parse::<i32>().unwrap_or(0)),
        None => (sci.as_str(), 0),
    };
    let mut digits: Vec<u8> = mantissa
        .bytes()
        .filter(u8::is_ascii_digit)
        .map(|b| b - b'0')
        .collect();
    // value = 0.d1 d2 d3 ... * 10^point
    let mut point = exp + 1;
    if digits.iter().all(|&d| d == 0) {
        digits.clear();
        point = 1;
    }
    // Keep `point + decimals` digits, rounding half-up on the first dropped digit.
    let keep = point + decimals as i32;
    if keep < 0 {
        digits.clear();
    } else if (keep as usize) < digits.len() {
        let keep = keep as usize;
        let round_up = digits[keep] >= 5;
        digits.truncate(keep);
        if round_up {
            let mut i = keep;
            loop {
                if i == 0 {
                    digits.insert(0, 1);
                    point += 1;
                    break;
                }
                i -= 1;
                if digits[i] == 9 {
                    digits[i] = 0;
                } else {
                    digits[i] += 1;
                    break;
                }
            }
        }
    }
    // Integer part.
    if point <= 0 {
        out.push('0');
    } else {
        for k in 0..point as usize {
            out.push(char::from(b'0' + digits.get(k).copied().unwrap_or(0)));
        }
    }
    if decimals == 0 {
        return;
    }
    out.push('.');
    for k in 0..decimals as i32 {
        let idx = point + k;
        let d = if idx < 0 {
            0
        } else {
            digits.get(idx as usize).copied().unwrap_or(0)
        };
        out.push(char::from(b'0' + d));
    }
}

/// Appends `s` right-aligned in `width` columns (Java's `%Ns` / `%N.Mf` padding).
pub(crate) fn push_padded(out: &mut String, s: &str, width: usize) {
    for _ in s.len()..width {
        out.push(' ');
    }
    out.push_str(s);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fixed(x: f64, d: usize) -> String {
        let mut s = String::new();
        push_fixed(&mut s, x, d);
        s
    }

    #[test]
    fn plain_values() {
        assert_eq!(fixed(0.0, 3), "0.000");
        assert_eq!(fixed(1.0, 3), "1.000");
        assert_eq!(fixed(123.456, 3), "123.456");
        assert_eq!(fixed(0.990625, 12), "0.990625000000");
        assert_eq!(fixed(1234567.0, 2), "1234567.00");
        assert_eq!(fixed(5.0, 0), "5");
    }

    #[test]
    fn half_up_on_shortest_digits_like_java() {
        // Java: String.format("%.1f", 0.15) == "0.2" (Rust's "{:.1}" gives "0.1").
        assert_eq!(fixed(0.15, 1), "0.2");
        assert_eq!(fixed(0.125, 2), "0.13");
        assert_eq!(fixed(2.0005, 3), "2.001");
        assert_eq!(fixed(1.1111111, 2), "1.11");
        assert_eq!(fixed(9.9996, 3), "10.000");
        assert_eq!(fixed(0.99999, 2), "1.00");
    }

    #[test]
    fn tiny_values_round_to_zero_or_up() {
        assert_eq!(fixed(0.0004, 3), "0.000");
        assert_eq!(fixed(0.0005, 3), "0.001");
        assert_eq!(fixed(1e-9, 3), "0.000");
        assert_eq!(fixed(0.00123, 3), "0.001");
    }

    #[test]
    fn padding() {
        let mut s = String::new();
        push_padded(&mut s, "1.5", 6);
        assert_eq!(s, "   1.5");
        let mut s = String::new();
        push_padded(&mut s, "1234567", 3);
        assert_eq!(s, "1234567");
    }
}
