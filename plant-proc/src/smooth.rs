//! Smooth, deterministic stand-ins for the discontinuous laws of the plant (Coulomb friction, valve openings,
//! stops), so that a fixed-step RK4 stays accurate. Only `+ - * /` and the correctly rounded `sqrt`: the
//! results are bit-identical on every IEEE-754 machine.

/// Smooth sign: `x / sqrt(x^2 + eps^2)`, odd, slope `1/eps` at 0, within 5 % of +-1 beyond `3 eps`.
#[inline]
pub fn sign(x: f64, eps: f64) -> f64 {
    x / libm::sqrt(x * x + eps * eps)
}

/// Clamp that never panics: NaN goes to `lo`. Requires `lo <= hi`.
#[inline]
pub fn clamp(x: f64, lo: f64, hi: f64) -> f64 {
    if x > hi {
        hi
    } else if x >= lo {
        x
    } else {
        lo
    }
}

/// Cubic smoothstep of `t` clamped to [0, 1]: 0 -> 0, 1 -> 1, zero slope at both ends (C1).
#[inline]
pub fn smoothstep(t: f64) -> f64 {
    let t = clamp(t, 0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// C1 ramp: 0 for `x <= 0`, `x^2 / (2 band)` on `[0, band]`, `x - band / 2` above. The slope reaches 1 at
/// `band`, the value is exactly 0 below 0 (a valve that has not cracked passes nothing).
#[inline]
pub fn soft_ramp(x: f64, band: f64) -> f64 {
    if x <= 0.0 {
        0.0
    } else if x < band {
        x * x / (2.0 * band)
    } else {
        x - 0.5 * band
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sign_is_odd_and_saturates() {
        assert_eq!(sign(0.0, 1.0), 0.0);
        assert_eq!(sign(2.0, 1.0), -sign(-2.0, 1.0));
        assert!(sign(3.0, 1.0) > 0.948 && sign(3.0, 1.0) < 0.95);
        assert!((sign(1e6, 1.0) - 1.0).abs() < 1e-11);
    }

    #[test]
    fn clamp_handles_nan() {
        assert_eq!(clamp(f64::NAN, 0.0, 1.0), 0.0);
        assert_eq!(clamp(2.0, 0.0, 1.0), 1.0);
        assert_eq!(clamp(-2.0, 0.0, 1.0), 0.0);
        assert_eq!(clamp(0.5, 0.0, 1.0), 0.5);
    }

    #[test]
    fn smoothstep_and_ramp_are_continuous() {
        assert_eq!(smoothstep(-1.0), 0.0);
        assert_eq!(smoothstep(0.5), 0.5);
        assert_eq!(smoothstep(2.0), 1.0);
        let b = 0.2;
        assert_eq!(soft_ramp(-1.0, b), 0.0);
        assert!((soft_ramp(b, b) - (b - 0.5 * b)).abs() < 1e-15);
        assert!((soft_ramp(1.0, b) - 0.9).abs() < 1e-15);
    }
}
