//! `eha aero`: the aerodynamic hinge load of the elevator at one flight condition (paper eq. 14-19, with the
//! errata and sign conventions of docs/PARAMETERS.md).
//!
//! Accepted inputs: altitude 0 .. `aero.altitude_max_m` (11000 m), airspeed 0 .. `aero.airspeed_max_kmh`
//! (800 km/h), deflection inside the mechanical travel (`elevator.travel_min_deg` .. `travel_max_deg`,
//! -17 .. +30 deg). Outside that, or NaN, the command refuses with exit code 2 naming the flag and its range,
//! unless `--allow-extrapolation` is given and the formula still means something there: altitude strictly
//! between -20000 and +20000 m (eq. 17's denominator and a positive density), airspeed >= 0, |deflection|
//! < 90 deg. The output then says `extrapolated`.

use crate::error::{CliError, CliResult, EXIT_OK};
use plant_proc::aero::{load, AeroLoad, KMH_TO_M_S};
use plant_proc::atmosphere::density_kg_m3;
use rt_core::contract::params::{EhaParams, Range, DEFAULT_TOML};
use std::path::PathBuf;

/// Arguments of `eha aero`.
#[derive(Debug, clap::Args)]
pub struct AeroArgs {
    /// Altitude above sea level, m (accepted 0 to 11000).
    #[arg(long, allow_negative_numbers = true)]
    pub altitude_m: f64,
    /// True airspeed, km/h (accepted 0 to 800).
    #[arg(long, allow_negative_numbers = true)]
    pub speed_kmh: f64,
    /// Elevator deflection, deg, positive down (accepted: the mechanical travel, -17 to +30).
    #[arg(long, allow_negative_numbers = true)]
    pub deflection_deg: f64,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
    /// Evaluate outside the accepted range where the formula still means something (the output says so).
    #[arg(long)]
    pub allow_extrapolation: bool,
    /// Parameter overrides (a partial TOML file over the default parameter file).
    #[arg(long, value_name = "FILE")]
    pub params: Option<PathBuf>,
}

/// One input checked against its accepted range and, with extrapolation allowed, its meaningful range.
/// Returns whether the value lies outside the accepted range.
fn check_input(
    flag: &str,
    value: f64,
    accepted: Range,
    meaningful: Range,
    allow: bool,
) -> Result<bool, CliError> {
    let name = format!("--{flag}");
    if !value.is_finite() {
        return Err(CliError::invalid(format!(
            "{name} = {value} is not a number (valid: {})",
            accepted.describe(&name)
        )));
    }
    if accepted.contains(value) {
        return Ok(false);
    }
    if !allow {
        return Err(CliError::invalid(format!(
            "{name} = {value} is outside the accepted range {} (--allow-extrapolation evaluates it where the \
             formula still holds: {})",
            accepted.describe(&name),
            meaningful.describe(&name)
        )));
    }
    if !meaningful.contains(value) {
        return Err(CliError::invalid(format!(
            "{name} = {value} is outside the range where eq. 14-19 mean anything, even extrapolated: {} \
             (accepted without extrapolation: {})",
            meaningful.describe(&name),
            accepted.describe(&name)
        )));
    }
    Ok(true)
}

fn load_params(path: &Option<PathBuf>) -> Result<EhaParams, CliError> {
    match path {
        None => Ok(EhaParams::nominal()),
        Some(p) => {
            let text = std::fs::read_to_string(p).map_err(|e| {
                CliError::invalid(format!("--params {}: cannot read: {e}", p.display()))
            })?;
            EhaParams::from_toml_with_overrides(DEFAULT_TOML, &text)
                .map_err(|e| CliError::invalid(format!("--params {}: {e}", p.display())))
        }
    }
}

/// The result of `eha aero` in SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AeroReport {
    pub rho_kg_m3: f64,
    pub load: AeroLoad,
    pub extrapolated: bool,
}

/// Checks the inputs and evaluates eq. 14-19.
pub fn evaluate(args: &AeroArgs, params: &EhaParams) -> Result<AeroReport, CliError> {
    let a = &params.aero;
    let e = &params.elevator;
    let z0 = a.density_law_altitude_m;
    let allow = args.allow_extrapolation;
    let mut extrapolated = check_input(
        "altitude-m",
        args.altitude_m,
        Range::within(0.0, a.altitude_max_m),
        Range::strictly(-z0, z0),
        allow,
    )?;
    extrapolated |= check_input(
        "speed-kmh",
        args.speed_kmh,
        Range::within(0.0, a.airspeed_max_kmh),
        Range::within(0.0, f64::MAX),
        allow,
    )?;
    extrapolated |= check_input(
        "deflection-deg",
        args.deflection_deg,
        Range::within(e.travel_min_deg, e.travel_max_deg),
        Range::strictly(-90.0, 90.0),
        allow,
    )?;
    let rho_kg_m3 = density_kg_m3(a, args.altitude_m);
    let load = load(
        a,
        rho_kg_m3,
        args.speed_kmh * KMH_TO_M_S,
        args.deflection_deg.to_radians(),
    );
    Ok(AeroReport {
        rho_kg_m3,
        load,
        extrapolated,
    })
}

fn to_json(r: &AeroReport) -> serde_json::Value {
    serde_json::json!({
        "rho_kg_m3": r.rho_kg_m3,
        "q_pa": r.load.q_pa,
        "lambda": r.load.lambda,
        "cz": r.load.cz,
        "cx": r.load.cx,
        "force_n": r.load.force_n,
        "hinge_torque_nm": r.load.hinge_torque_nm,
        "extrapolated": r.extrapolated,
    })
}

use crate::outputs::fixed;

fn to_text(args: &AeroArgs, r: &AeroReport) -> String {
    let l = &r.load;
    let mut s = format!(
        "flight condition: altitude {} m, airspeed {} km/h, deflection {} deg\n",
        args.altitude_m, args.speed_kmh, args.deflection_deg
    );
    // No `-0.000`: a value that rounds to zero prints unsigned.
    s += &format!(
        "air density rho        {} kg/m3   (eq. 17)\n",
        fixed(r.rho_kg_m3, 6)
    );
    s += &format!("dynamic pressure q     {} Pa\n", fixed(l.q_pa, 3));
    s += &format!("aspect ratio lambda    {}\n", fixed(l.lambda, 6));
    s += &format!("Cz                     {}\n", fixed(l.cz, 6));
    s += &format!("Cx                     {}\n", fixed(l.cx, 6));
    s += &format!(
        "resultant force F      {} N   (eq. 18, magnitude)\n",
        fixed(l.force_n, 3)
    );
    s += &format!(
        "hinge torque C         {} N m   (eq. 19; positive in the direction of positive deflection)\n",
        fixed(l.hinge_torque_nm, 3)
    );
    if r.extrapolated {
        s += "extrapolated: yes (an input is outside the accepted range; the law of eq. 17 and the lifting-line \
              theory are used beyond their stated validity)\n";
    }
    s
}

/// Runs `eha aero`.
pub fn run(args: &AeroArgs) -> CliResult {
    let params = load_params(&args.params)?;
    let report = evaluate(args, &params)?;
    if args.json {
        println!("{}", to_json(&report));
    } else {
        print!("{}", to_text(args, &report));
    }
    Ok(EXIT_OK)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(z: f64, v: f64, d: f64, allow: bool) -> AeroArgs {
        AeroArgs {
            altitude_m: z,
            speed_kmh: v,
            deflection_deg: d,
            json: true,
            allow_extrapolation: allow,
            params: None,
        }
    }

    #[test]
    fn paper_case_in_json_has_exactly_the_keys() {
        let p = EhaParams::nominal();
        let r = evaluate(&args(5000.0, 500.0, 13.5, false), &p).unwrap();
        let j = to_json(&r);
        let keys: Vec<&str> = j.as_object().unwrap().keys().map(|k| k.as_str()).collect();
        let mut want = [
            "rho_kg_m3",
            "q_pa",
            "lambda",
            "cz",
            "cx",
            "force_n",
            "hinge_torque_nm",
            "extrapolated",
        ];
        want.sort_unstable();
        let mut got = keys.clone();
        got.sort_unstable();
        assert_eq!(got, want);
        assert!((j["rho_kg_m3"].as_f64().unwrap() - 0.735).abs() < 1e-12);
        assert!((j["hinge_torque_nm"].as_f64().unwrap() + 6370.0).abs() < 5.0);
        assert_eq!(j["extrapolated"], false);
    }

    #[test]
    fn a_zero_torque_prints_without_a_sign() {
        let p = EhaParams::nominal();
        let a = args(5000.0, 500.0, 0.0, false);
        let r = evaluate(&a, &p).unwrap();
        assert!(
            r.load.hinge_torque_nm.abs() < 5e-4,
            "{}",
            r.load.hinge_torque_nm
        );
        let text = to_text(&a, &r);
        assert!(text.contains("hinge torque C         0.000 N m"), "{text}");
        assert!(!text.contains("-0.000"), "{text}");
    }

    #[test]
    fn out_of_range_is_invalid_and_names_the_flag_and_range() {
        let p = EhaParams::nominal();
        for (a, flag) in [
            (args(12000.0, 500.0, 5.0, false), "--altitude-m"),
            (args(-1.0, 500.0, 5.0, false), "--altitude-m"),
            (args(5000.0, 900.0, 5.0, false), "--speed-kmh"),
            (args(5000.0, 500.0, 31.0, false), "--deflection-deg"),
            (args(5000.0, 500.0, -18.0, false), "--deflection-deg"),
            (args(f64::NAN, 500.0, 5.0, true), "--altitude-m"),
            (args(5000.0, 500.0, f64::NAN, true), "--deflection-deg"),
            (args(25000.0, 500.0, 5.0, true), "--altitude-m"),
            (args(5000.0, -1.0, 5.0, true), "--speed-kmh"),
            (args(5000.0, 500.0, 95.0, true), "--deflection-deg"),
        ] {
            match evaluate(&a, &p) {
                Err(e @ CliError::Invalid(_)) => {
                    let m = e.to_string();
                    assert!(m.contains(flag) && m.contains("<="), "{m}");
                    assert_eq!(e.exit_code(), 2);
                }
                other => panic!("{flag}: {other:?}"),
            }
        }
    }

    #[test]
    fn extrapolation_is_stated() {
        let p = EhaParams::nominal();
        let r = evaluate(&args(15000.0, 1000.0, 40.0, true), &p).unwrap();
        assert!(r.extrapolated);
        assert!(r.rho_kg_m3 > 0.0 && r.load.hinge_torque_nm < 0.0);
        let r = evaluate(&args(11000.0, 800.0, 30.0, true), &p).unwrap();
        assert!(!r.extrapolated, "the range ends are accepted");
    }
}
