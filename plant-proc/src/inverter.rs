//! Three-leg voltage-source inverter on the DC bus (paper eq. 5).
//!
//! Leg voltages are measured from the negative rail: leg k sits at `K_k E` on average (switching function
//! `K_k` in [0, 1], the averaged model), or at 0 / E between the carrier's edges (the switching model). The
//! motor's star point removes the common mode, so the phase voltages are eq. 5:
//! `[Van Vbn Vcn] = E/3 [[2,-1,-1],[-1,2,-1],[-1,-1,2]] [Ka Kb Kc]`, and the dq voltage is the Park transform of
//! the leg voltages (the common mode vanishes in it).
//!
//! Bridge off (drive disabled or tripped): every switch open, a leg conducts only through its diodes. A diode
//! leg sits anywhere in [0, E] while its current is zero and is clamped to a rail when the motor's EMF would
//! push it beyond ([`bridge_off_legs`]): below that threshold the currents decay and the motor free-wheels;
//! above it the diodes rectify the EMF into the bus. The decay itself is regularised through
//! `off_state_decay_ohm` (exact diode commutation would be infinitely stiff).
//!
//! One switch open ([`leg_with_open_switch`]): the leg's current passes the diode instead of the missing
//! switch whenever it flows in that switch's direction, smoothed over `diode_smoothing_a`.
//!
//! Switching model: a symmetric triangle carrier at `pwm_frequency_hz`, phase-locked to the tick; leg k is
//! high while `K_k` exceeds the carrier, i.e. for `K_k T` centred on the carrier's peak. [`carrier_edges`]
//! gives the exact edge times inside an interval so the integrator can stop on them.

use crate::smooth;

/// Phase voltages of eq. 5 (the averaged model), V.
pub fn phase_voltages(k: &[f64; 3], e_bus_v: f64) -> [f64; 3] {
    let e3 = e_bus_v / 3.0;
    [
        e3 * (2.0 * k[0] - k[1] - k[2]),
        e3 * (-k[0] + 2.0 * k[1] - k[2]),
        e3 * (-k[0] - k[1] + 2.0 * k[2]),
    ]
}

/// Leg voltage of a leg with one switch open, V. `upper`: the high-side switch is the open one.
/// Upper open: `K E` only while the current flows back to the bus (`i < 0`, upper diode), else 0 (lower
/// diode). Lower open: `E` while `i < 0` (the upper diode takes the current the lower switch cannot), else
/// `K E`.
#[inline]
pub fn leg_with_open_switch(k: f64, e_bus_v: f64, i_out_a: f64, upper: bool, eps_a: f64) -> f64 {
    let negative = 0.5 * (1.0 - smooth::sign(i_out_a, eps_a));
    if upper {
        k * e_bus_v * negative
    } else {
        e_bus_v * (k + (1.0 - k) * negative)
    }
}

/// Leg voltages of the bridge with every switch open, V.
///
/// Each phase asks for the terminal voltage `u_k = e_k - r_off i_k` (relative to the star point) that lets
/// its current decay; the star point is placed mid-bus, `v_n = E/2 - (max u + min u)/2`, and each leg is
/// clamped to the rails. While the spread of `u` fits in E the legs float and the currents decay with
/// `L / (R + r_off)`; beyond, the extreme legs sit on the rails and the diodes conduct.
#[inline]
pub fn bridge_off_legs(emf_v: &[f64; 3], i_a: &[f64; 3], e_bus_v: f64, r_off_ohm: f64) -> [f64; 3] {
    let u = [
        emf_v[0] - r_off_ohm * i_a[0],
        emf_v[1] - r_off_ohm * i_a[1],
        emf_v[2] - r_off_ohm * i_a[2],
    ];
    let hi = u[0].max(u[1]).max(u[2]);
    let lo = u[0].min(u[1]).min(u[2]);
    let vn = 0.5 * e_bus_v - 0.5 * (hi + lo);
    [
        smooth::clamp(u[0] + vn, 0.0, e_bus_v),
        smooth::clamp(u[1] + vn, 0.0, e_bus_v),
        smooth::clamp(u[2] + vn, 0.0, e_bus_v),
    ]
}

/// Loop voltage between two terminals of a diode-only bridge, V: `e_m - e_n - r_off (i_m - i_n)` clamped to
/// +-E (the pair of legs can offer at most the bus voltage).
#[inline]
pub fn bridge_off_loop_voltage(
    emf_diff_v: f64,
    i_diff_a: f64,
    e_bus_v: f64,
    r_off_ohm: f64,
) -> f64 {
    smooth::clamp(emf_diff_v - r_off_ohm * i_diff_a, -e_bus_v, e_bus_v)
}

/// DC current drawn from the bus by the legs, A: `sum v_k i_k / E` (power conservation of an ideal bridge).
#[inline]
pub fn bus_current_a(v_legs_v: &[f64; 3], i_out_a: &[f64; 3], e_bus_v: f64) -> f64 {
    if e_bus_v > 1e-9 {
        (v_legs_v[0] * i_out_a[0] + v_legs_v[1] * i_out_a[1] + v_legs_v[2] * i_out_a[2]) / e_bus_v
    } else {
        0.0
    }
}

/// The carrier's switching edges of the three legs inside `[t0, t1)` (seconds from the start of a carrier
/// period), written into `out` in increasing order; returns how many. The carrier falls 1 -> 0 over the
/// first half period and rises back; leg k is high on `|t - T/2| < K_k T / 2` within each period.
pub fn carrier_edges(duties: &[f64; 3], period_s: f64, t0: f64, t1: f64, out: &mut [f64]) -> usize {
    let mut n = 0;
    let first = libm::floor(t0 / period_s) as i64;
    let last = libm::floor(t1 / period_s) as i64;
    for c in first..=last {
        let base = c as f64 * period_s;
        for k in duties {
            let k = smooth::clamp(*k, 0.0, 1.0);
            for t in [
                base + 0.5 * period_s * (1.0 - k),
                base + 0.5 * period_s * (1.0 + k),
            ] {
                if t > t0 && t < t1 && n < out.len() {
                    out[n] = t;
                    n += 1;
                }
            }
        }
    }
    // Insertion sort: a handful of edges.
    for i in 1..n {
        let mut j = i;
        while j > 0 && out[j - 1] > out[j] {
            out.swap(j - 1, j);
            j -= 1;
        }
    }
    n
}

/// The legs' states (0 or 1) at time `t` (seconds from the start of a carrier period).
#[inline]
pub fn leg_states(duties: &[f64; 3], period_s: f64, t: f64) -> [f64; 3] {
    let phase = t / period_s - libm::floor(t / period_s);
    // Carrier value: triangle 1 -> 0 -> 1.
    let carrier = (2.0 * phase - 1.0).abs();
    let high = |k: f64| {
        if smooth::clamp(k, 0.0, 1.0) > carrier {
            1.0
        } else {
            0.0
        }
    };
    [high(duties[0]), high(duties[1]), high(duties[2])]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eq5_matches_the_legs_less_their_common_mode() {
        let k = [0.9, 0.2, 0.4];
        let v = phase_voltages(&k, 270.0);
        let legs = [k[0] * 270.0, k[1] * 270.0, k[2] * 270.0];
        let mean = (legs[0] + legs[1] + legs[2]) / 3.0;
        for i in 0..3 {
            assert!((v[i] - (legs[i] - mean)).abs() < 1e-12);
        }
        assert!((v[0] + v[1] + v[2]).abs() < 1e-12);
    }

    #[test]
    fn open_switch_blocks_its_current_direction() {
        // Upper switch open, leg commanded fully high: positive current finds only the lower diode (0 V).
        assert!(leg_with_open_switch(1.0, 270.0, 50.0, true, 1.0) < 0.1);
        assert!((leg_with_open_switch(1.0, 270.0, -50.0, true, 1.0) - 270.0).abs() < 0.1);
        // Lower switch open, leg commanded low: negative current goes through the upper diode (E).
        assert!((leg_with_open_switch(0.0, 270.0, -50.0, false, 1.0) - 270.0).abs() < 0.1);
        assert!(leg_with_open_switch(0.0, 270.0, 50.0, false, 1.0) < 0.1);
    }

    #[test]
    fn bridge_off_floats_below_the_bus_and_clamps_above() {
        // Small EMF, zero current: legs float, no voltage across the phases other than the EMF itself.
        let e = [50.0, -20.0, -30.0];
        let v = bridge_off_legs(&e, &[0.0; 3], 270.0, 5.0);
        let mean = (v[0] + v[1] + v[2]) / 3.0;
        for i in 0..3 {
            assert!((v[i] - mean - e[i]).abs() < 1e-12);
        }
        // EMF spread above E: the extreme legs sit on the rails.
        let e = [200.0, -150.0, -50.0];
        let v = bridge_off_legs(&e, &[0.0; 3], 270.0, 5.0);
        assert_eq!(v[0], 270.0);
        assert_eq!(v[1], 0.0);
        // A large positive current out of leg a drives it to the lower rail (lower diode).
        let v = bridge_off_legs(&[0.0; 3], &[100.0, -50.0, -50.0], 270.0, 5.0);
        assert_eq!(v[0], 0.0);
    }

    #[test]
    fn carrier_edges_give_the_duty() {
        let period = 50e-6;
        let duties = [0.3, 0.5, 0.8];
        let mut edges = [0.0; 32];
        let n = carrier_edges(&duties, period, 0.0, 100e-6, &mut edges);
        assert_eq!(n, 12);
        assert!(edges[..n].windows(2).all(|w| w[0] <= w[1]));
        // Time high per leg over two periods, by sampling segment midpoints.
        let mut high = [0.0; 3];
        let mut t = 0.0;
        for &b in edges[..n].iter().chain([100e-6].iter()) {
            let s = leg_states(&duties, period, 0.5 * (t + b));
            for k in 0..3 {
                high[k] += s[k] * (b - t);
            }
            t = b;
        }
        for k in 0..3 {
            assert!(
                (high[k] / 100e-6 - duties[k]).abs() < 1e-12,
                "{k}: {}",
                high[k]
            );
        }
    }

    /// Time each leg is high over `[t0, t1)`, integrated the way the plant's switching tick does it.
    fn high_time(duties: &[f64; 3], period: f64, t0: f64, t1: f64) -> [f64; 3] {
        let mut edges = [0.0; 128];
        let n = carrier_edges(duties, period, t0, t1, &mut edges);
        let (mut high, mut t) = ([0.0; 3], t0);
        for &b in edges[..n].iter().chain([t1].iter()) {
            let s = leg_states(duties, period, 0.5 * (t + b));
            for k in 0..3 {
                high[k] += s[k] * (b - t);
            }
            t = b;
        }
        high
    }

    #[test]
    fn a_tick_as_long_as_the_carrier_or_shorter_keeps_the_duty() {
        let period = 50e-6;
        // 0 and 1 put both edges of a leg on the period's ends or its middle.
        let duties = [0.0, 0.37, 1.0];
        // Tick = carrier period (20 kHz ticks at the default 20 kHz carrier): one period per tick.
        let h = high_time(&duties, period, 0.0, period);
        for k in 0..3 {
            assert!((h[k] / period - duties[k]).abs() < 1e-12, "{k}: {h:?}");
        }
        // 20 us ticks (50 kHz): the carrier phase moves 0.4 period per tick; five ticks are two periods.
        let tick = 20e-6;
        let mut total = [0.0; 3];
        for j in 0..5u32 {
            let t0 = (f64::from(j) * tick) % period;
            let h = high_time(&duties, period, t0, t0 + tick);
            for k in 0..3 {
                total[k] += h[k];
            }
        }
        for k in 0..3 {
            assert!(
                (total[k] / (5.0 * tick) - duties[k]).abs() < 1e-9,
                "{k}: {total:?}"
            );
        }
    }
}
