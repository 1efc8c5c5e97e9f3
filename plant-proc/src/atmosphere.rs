//! Air density against altitude, paper eq. 17: rho(Z) = rho(0) (20000 - Z) / (20000 + Z).
//!
//! The paper states the law valid to 10 km; its operating range goes to 11 km, where the law is about 2 %
//! below the ISA (docs/PARAMETERS.md). The accepted range (0 .. `aero.altitude_max_m`) is the caller's business:
//! this function only needs the denominator away from zero and returns a negative density above 20 km.

use rt_core::contract::params::AeroParams;

/// Air density at altitude `altitude_m` (m above sea level), kg/m3 (eq. 17).
#[inline]
pub fn density_kg_m3(aero: &AeroParams, altitude_m: f64) -> f64 {
    let z0 = aero.density_law_altitude_m;
    aero.sea_level_density_kg_m3 * (z0 - altitude_m) / (z0 + altitude_m)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rt_core::contract::params::EhaParams;

    #[test]
    fn isa_check_points() {
        let a = EhaParams::nominal().aero;
        assert_eq!(density_kg_m3(&a, 0.0), 1.225);
        // docs/PARAMETERS.md: 0.735 kg/m3 at 5 km (ISA 0.7364).
        assert!((density_kg_m3(&a, 5000.0) - 0.735).abs() < 1e-12);
        // 1.225 * 9000 / 31000 at 11 km.
        assert!((density_kg_m3(&a, 11000.0) - 0.355_645_161_290_322_6).abs() < 1e-12);
        assert!(density_kg_m3(&a, 20000.0).abs() < 1e-15);
    }
}
