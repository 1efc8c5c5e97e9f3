//! Whether a fault is detectable, defined without the monitors that are to detect it (docs/FAULTS.md,
//! "Coverage"): with every monitor off, does the fault drive the surface away from where it would have been
//! without the fault by more than the tolerated bound, within the run?
//!
//! Two runs in process, on the logical clock, with every detecting layer off (the controller's monitors
//! only report, the plant's command watchdog and supervisor watch never latch, the supervisor twin trips
//! nothing): the scenario with its faults, and the same scenario without them (the reference). The fault's
//! surface error is max |surface angle with the fault - surface angle of the reference| from the injection
//! tick to the end. Taking the difference of two runs removes what is not the fault's doing: the compliance
//! offset of the surface under its hinge torque (up to 0.55 deg at the envelope's corner) and the set
//! point's own transients. A run whose plant diverges with monitors off is detectable (the fault destroyed
//! the state the surface error would be measured on).
//!
//! A run with monitors on that tripped nothing is the monitors-off run (a monitor that only reports
//! changes no command), so its recorded surface angles can stand in for the first run.

use super::scenarios::Loaded;
use super::sim::{resolve_timing, InProcess, PLANT_OFFSET, ROW_LEN};
use crate::error::CliError;
use plant_proc::side::PLANT_COLUMNS;

/// What the monitors-off runs found for one fault entry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Detectability {
    /// Max |surface angle - reference surface angle| from the injection to the end, deg (None when the
    /// monitors-off run diverged).
    pub surface_error_deg: Option<f64>,
    /// The fault drove the surface error above the bound (or the plant diverged) with every monitor off.
    pub detectable: bool,
}

/// The surface angle (deg) of every tick of `l` run in process with every detecting layer off, and the
/// tick its plant diverged at, if it did.
pub fn surface_angles_monitors_off(l: &Loaded) -> Result<(Vec<f64>, Option<u64>), CliError> {
    let mut l = l.clone();
    let timing = resolve_timing(&mut l)?;
    let mut sim = InProcess::new(&l, &timing)?.monitors_off();
    let col = PLANT_OFFSET
        + PLANT_COLUMNS
            .iter()
            .position(|c| *c == "elevator_angle_deg")
            .ok_or_else(|| CliError::infra("the plant records no elevator_angle_deg"))?;
    let mut row = [0.0f64; ROW_LEN];
    let mut out = Vec::with_capacity(timing.ticks as usize);
    for _ in 0..timing.ticks {
        sim.step(timing.period_ns, &mut row);
        out.push(row[col]);
    }
    Ok((out, sim.plant.divergence().map(|d| d.tick)))
}

/// The fault's surface error and whether it is detectable: `l` is the entry's scenario (with its fault),
/// `inject_tick` the fault's first tick, `untripped` the surface angles of its own run, every tick, when
/// that run tripped nothing (then it is the monitors-off run; a decimated trace is not used), `bound_deg` the tolerated bound.
pub fn detectability(
    l: &Loaded,
    inject_tick: u64,
    untripped: Option<&[f64]>,
    bound_deg: f64,
) -> Result<Detectability, CliError> {
    let mut reference = l.clone();
    reference.scenario.faults.clear();
    let (reference, _) = surface_angles_monitors_off(&reference)?;
    let (with_fault, diverged) = match untripped.filter(|s| s.len() == reference.len()) {
        Some(s) => (s.to_vec(), None),
        None => surface_angles_monitors_off(l)?,
    };
    Ok(judge(
        &with_fault,
        &reference,
        inject_tick,
        diverged.is_some(),
        bound_deg,
    ))
}

/// The verdict from the two trajectories (deg per tick), compared from `inject_tick` on.
pub fn judge(
    with_fault: &[f64],
    reference: &[f64],
    inject_tick: u64,
    diverged: bool,
    bound_deg: f64,
) -> Detectability {
    if diverged {
        return Detectability {
            surface_error_deg: None,
            detectable: true,
        };
    }
    let from = usize::try_from(inject_tick).unwrap_or(usize::MAX);
    let err = with_fault
        .iter()
        .zip(reference)
        .skip(from)
        .map(|(a, b)| (a - b).abs())
        .fold(None, |m: Option<f64>, x| {
            // A non-finite sample is a divergence the plant's check did not flag: it counts as unbounded.
            let x = if x.is_finite() { x } else { f64::INFINITY };
            Some(m.map_or(x, |m| m.max(x)))
        });
    Detectability {
        surface_error_deg: err.filter(|x| x.is_finite()),
        detectable: err.is_some_and(|x| x > bound_deg),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_verdict_compares_from_the_injection_on() {
        let reference = [8.0, 8.0, 8.0, 8.0];
        // Before the injection the runs may differ (they do not here); only ticks >= 2 count.
        let d = judge(&[9.0, 8.0, 8.2, 8.6], &reference, 2, false, 0.5);
        assert!((d.surface_error_deg.unwrap() - 0.6).abs() < 1e-12);
        assert!(d.detectable);
        let d = judge(&[9.0, 8.0, 8.2, 8.4], &reference, 2, false, 0.5);
        assert!(!d.detectable, "0.4 deg is within the 0.5 deg bound");
        // At the bound is not above it.
        assert!(!judge(&[8.0, 8.5], &[8.0, 8.0], 0, false, 0.5).detectable);
    }

    #[test]
    fn a_divergence_is_detectable_and_has_no_error() {
        let d = judge(&[8.0], &[8.0], 0, true, 0.5);
        assert_eq!(
            d,
            Detectability {
                surface_error_deg: None,
                detectable: true
            }
        );
        let d = judge(&[8.0, f64::NAN], &[8.0, 8.0], 0, false, 0.5);
        assert!(d.detectable && d.surface_error_deg.is_none());
    }

    #[test]
    fn an_injection_after_the_end_is_not_detectable() {
        let d = judge(&[8.0, 9.0], &[8.0, 8.0], 5, false, 0.5);
        assert_eq!(d.surface_error_deg, None);
        assert!(!d.detectable);
    }
}
