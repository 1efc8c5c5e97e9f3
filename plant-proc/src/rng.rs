//! A small deterministic noise source: SplitMix64 (Steele, Lea, Flood 2014) for uniform bits and the
//! Box-Muller transform (libm's log, sqrt, sincos) for Gaussian samples. Plain `Copy` state, the same stream
//! for the same seed on every machine.

/// SplitMix64 generator with a cached second Gaussian sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gaussian {
    state: u64,
    spare: f64,
    has_spare: bool,
}

impl Gaussian {
    /// A stream from `seed` and a stream index (streams of one seed are independent).
    pub fn new(seed: u64, stream: u64) -> Self {
        let mut g = Gaussian {
            state: seed ^ stream.wrapping_mul(0xD1B5_4A32_D192_ED03),
            spare: 0.0,
            has_spare: false,
        };
        // Decorrelate neighbouring seeds.
        g.next_u64();
        g
    }

    /// The next 64 uniform bits.
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in (0, 1] (never 0, so the logarithm below is finite).
    #[inline]
    pub fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 1.0) * (1.0 / 9_007_199_254_740_992.0)
    }

    /// A standard normal sample.
    pub fn normal(&mut self) -> f64 {
        if self.has_spare {
            self.has_spare = false;
            return self.spare;
        }
        let r = libm::sqrt(-2.0 * libm::log(self.uniform()));
        let (s, c) = libm::sincos(std::f64::consts::TAU * self.uniform());
        self.spare = r * s;
        self.has_spare = true;
        r * c
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reproducible_and_roughly_standard() {
        let mut a = Gaussian::new(7, 1);
        let mut b = Gaussian::new(7, 1);
        let mut c = Gaussian::new(7, 2);
        let n = 20_000;
        let (mut sum, mut sq, mut diff) = (0.0, 0.0, 0);
        for _ in 0..n {
            let x = a.normal();
            assert_eq!(x.to_bits(), b.normal().to_bits());
            if x.to_bits() != c.normal().to_bits() {
                diff += 1;
            }
            sum += x;
            sq += x * x;
        }
        let mean = sum / n as f64;
        let var = sq / n as f64 - mean * mean;
        assert!(
            mean.abs() < 0.03 && (var - 1.0).abs() < 0.05,
            "{mean} {var}"
        );
        assert!(diff > n - 10);
    }
}
