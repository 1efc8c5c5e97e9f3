//! Tracking metrics of a controlled variable against its set point (`setpoints` of `report.json`),
//! computed from a time series `(t_s, target, measured)` (e.g. columns of the in-memory trace), in the units
//! of the series (degrees for the report). Errors are signed, measured minus target.
//!
//! **Steps.** A step segment starts at a set-point change at `t_s` to `target` and lasts until the next
//! change or the end of the data. With Δ = target - previous target and the normalised progress
//! p(t) = (measured - previous target) / Δ (so the definitions hold for steps down as for steps up):
//! - `final_deg`: the mean measured value, and `steady_state_error_deg` the mean error, over the last
//!   [`STEADY_WINDOW_S`] (50 ms) of the segment: samples at or after (next change - 50 ms), or for the last
//!   segment (end - 50 ms) with end = last sample + one sample interval (so that window holds 50 ms of
//!   samples either way); the whole segment if it is shorter;
//! - `rise_time_s`: from the first time p reaches 0.1 to the first time after it that p reaches 0.9;
//! - `settling_time_s`: from the step until the error stays within [`SETTLING_BAND`] (2 %) of |Δ|, i.e. the
//!   time after the step at which the error last enters the band; the band must hold to the segment's end;
//! - `overshoot_pct`: the peak of p beyond 1, in % of the step (0 if the response never passes the target).
//!
//! Crossing times are linearly interpolated between samples. A metric that is not reached in the segment
//! (90 % never reached, still outside the band at the segment's end) is `None` (JSON null); all three are
//! `None` for the initial (trimmed) segment, which has no step, and for a zero step.
//!
//! **Ramps, sines, chirps.** [`tracking_error`]: RMS, mean and largest error over a time range.
//!
//! **Chirp gain and phase** ([`chirp_response`]): the chirp's phase law φ(t) is known ([`Chirp`]); the
//! sweep is cut into windows of whole cycles of φ ([`ChirpWindows`]: at least 2 cycles and a tenth of a
//! decade of frequency by default), and in each window both the target
//! and the measured series are fitted by least squares with `c0 + c1 (t - t_mid) + a sin φ(t) + b cos φ(t)`
//! (the constant and the slope absorb offset and drift). Each fit gives an amplitude R = hypot(a, b) and a
//! phase θ = atan2(b, a) of R sin(φ + θ); the window reports gain = R_measured / R_target and phase =
//! θ_measured - θ_target in degrees (negative = lag), unwrapped from window to window, at the window's mean
//! instantaneous frequency (cycles / duration). Fitting against the target's own fit (rather than against
//! the nominal amplitude) makes the result independent of the chirp's amplitude and phase origin. It is a
//! quasi-static estimate: valid while the sweep is slow against the system's dynamics (a window of a few
//! cycles, little change of frequency within it). Windows with fewer than [`MIN_SAMPLES_PER_CYCLE`]
//! samples per cycle are skipped.

use serde::{Deserialize, Serialize};

use crate::error::CliError;

/// Length of the steady-state window before the next set-point change (or the end), s.
pub const STEADY_WINDOW_S: f64 = 0.05;
/// Settling band, as a fraction of the step size.
pub const SETTLING_BAND: f64 = 0.02;
/// Rise-time levels, as fractions of the step.
pub const RISE_FROM: f64 = 0.1;
pub const RISE_TO: f64 = 0.9;
/// Samples per cycle below which a chirp window is not fitted.
pub const MIN_SAMPLES_PER_CYCLE: f64 = 8.0;
/// Time tolerance when placing samples in segments and windows, s.
const T_EPS_S: f64 = 1e-9;

/// A time series of a controlled variable and its set point, equal lengths, time strictly increasing.
#[derive(Debug, Clone, Copy)]
pub struct Series<'a> {
    pub t_s: &'a [f64],
    pub target: &'a [f64],
    pub measured: &'a [f64],
}

impl<'a> Series<'a> {
    /// Checks lengths (equal, at least one sample), finiteness of time and its strict increase.
    pub fn new(
        t_s: &'a [f64],
        target: &'a [f64],
        measured: &'a [f64],
    ) -> Result<Series<'a>, CliError> {
        if t_s.is_empty() || t_s.len() != target.len() || t_s.len() != measured.len() {
            return Err(CliError::invalid(format!(
                "metrics: series of {} times, {} targets, {} measurements (need equal, non-zero lengths)",
                t_s.len(),
                target.len(),
                measured.len()
            )));
        }
        if let Some(i) =
            (0..t_s.len()).find(|&i| !t_s[i].is_finite() || (i > 0 && t_s[i] <= t_s[i - 1]))
        {
            return Err(CliError::invalid(format!(
                "metrics: time must be finite and strictly increasing (sample {i}: {} s)",
                t_s[i]
            )));
        }
        Ok(Series {
            t_s,
            target,
            measured,
        })
    }

    fn len(&self) -> usize {
        self.t_s.len()
    }

    /// First sample index at or after `t` (within tolerance).
    fn index_at(&self, t: f64) -> usize {
        self.t_s.partition_point(|&x| x < t - T_EPS_S)
    }
}

/// One set-point segment: from `t_s` on the set point is `target`; `previous_target` is the set point
/// before the change (`None` for the initial, trimmed segment).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepSegment {
    pub t_s: f64,
    pub target: f64,
    pub previous_target: Option<f64>,
}

/// The step metrics of one segment, with the key names of `report.json`'s `setpoints`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepMetrics {
    /// Time of the set-point change (the start of the data for the initial segment), s.
    pub t_s: f64,
    pub target_deg: f64,
    /// Mean measured value over the steady-state window; `None` if the segment has no sample.
    pub final_deg: Option<f64>,
    /// Mean error (measured - target) over the steady-state window; `None` if the segment has no sample.
    pub steady_state_error_deg: Option<f64>,
    pub rise_time_s: Option<f64>,
    pub settling_time_s: Option<f64>,
    pub overshoot_pct: Option<f64>,
    /// The elevator's own error (the caller fills it; `None` here).
    pub surface_error_deg: Option<f64>,
}

impl StepMetrics {
    /// A segment with nothing measured (yet, or at all: a diverged run): every metric null.
    pub fn unmeasured(t_s: f64, target_deg: f64) -> StepMetrics {
        StepMetrics {
            t_s,
            target_deg,
            final_deg: None,
            steady_state_error_deg: None,
            rise_time_s: None,
            settling_time_s: None,
            overshoot_pct: None,
            surface_error_deg: None,
        }
    }
}

/// Step metrics of each segment (in time order; the caller gives them sorted). See the module documentation
/// for the definitions.
pub fn step_metrics(series: &Series, segments: &[StepSegment]) -> Vec<StepMetrics> {
    let n = series.len();
    let t = series.t_s;
    // End of the data: one sample interval after the last sample.
    let t_end_data = if n > 1 {
        2.0 * t[n - 1] - t[n - 2]
    } else {
        t[n - 1]
    };
    segments
        .iter()
        .enumerate()
        .map(|(k, seg)| {
            let t_next = segments.get(k + 1).map_or(t_end_data, |s| s.t_s);
            let i0 = series.index_at(seg.t_s);
            let i1 = series.index_at(t_next).max(i0);
            segment_metrics(series, seg, i0, i1, t_next)
        })
        .collect()
}

fn segment_metrics(
    series: &Series,
    seg: &StepSegment,
    i0: usize,
    i1: usize,
    t_next: f64,
) -> StepMetrics {
    let (t, m) = (series.t_s, series.measured);
    let mut out = StepMetrics::unmeasured(seg.t_s, seg.target);
    if i0 >= i1 {
        return out;
    }
    let w0 = series.index_at(t_next - STEADY_WINDOW_S).clamp(i0, i1 - 1);
    let count = (i1 - w0) as f64;
    out.final_deg = Some(m[w0..i1].iter().sum::<f64>() / count);
    out.steady_state_error_deg =
        Some((w0..i1).map(|i| m[i] - series.target[i]).sum::<f64>() / count);
    let Some(prev) = seg.previous_target else {
        return out;
    };
    let delta = seg.target - prev;
    if delta == 0.0 || !delta.is_finite() {
        return out;
    }
    let p = |i: usize| (m[i] - prev) / delta;
    // Rise: first reach of 10 %, then first reach of 90 % after it.
    let crossing = |from: usize, level: f64| -> Option<(usize, f64)> {
        (from..i1).find(|&i| p(i) >= level).map(|i| {
            if i == i0 {
                (i, t[i])
            } else {
                let (pa, pb) = (p(i - 1), p(i));
                (i, t[i - 1] + (level - pa) / (pb - pa) * (t[i] - t[i - 1]))
            }
        })
    };
    if let Some((i10, t10)) = crossing(i0, RISE_FROM) {
        if let Some((_, t90)) = crossing(i10, RISE_TO) {
            out.rise_time_s = Some(t90 - t10);
        }
    }
    let peak = (i0..i1).map(p).fold(f64::NEG_INFINITY, f64::max);
    out.overshoot_pct = Some(100.0 * (peak - 1.0).max(0.0));
    // Settling: the last sample outside the band; the crossing into the band after it.
    let e = |i: usize| p(i) - 1.0;
    out.settling_time_s = match (i0..i1).rev().find(|&i| e(i).abs() > SETTLING_BAND) {
        None => Some((t[i0] - seg.t_s).max(0.0)),
        Some(j) if j + 1 >= i1 => None,
        Some(j) => {
            let level = SETTLING_BAND.copysign(e(j));
            let frac = (e(j) - level) / (e(j) - e(j + 1));
            Some(t[j] + frac * (t[j + 1] - t[j]) - seg.t_s)
        }
    };
    out
}

/// Error statistics over a time range (ramps, sines, chirps), signed errors measured - target.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrackingError {
    /// First and last sample times of the range, s.
    pub t_s: f64,
    pub t_end_s: f64,
    pub rms_error_deg: f64,
    pub mean_error_deg: f64,
    /// The error of largest magnitude, with its sign.
    pub max_error_deg: f64,
    /// When it occurred, s.
    pub t_max_error_s: f64,
}

/// RMS, mean and largest error of the samples with `t_from <= t < t_to`; `None` if there are none.
pub fn tracking_error(series: &Series, t_from: f64, t_to: f64) -> Option<TrackingError> {
    let i0 = series.index_at(t_from);
    let i1 = series.index_at(t_to).max(i0);
    if i0 >= i1 {
        return None;
    }
    let (mut sum, mut sum2, mut worst, mut t_worst) = (0.0, 0.0, 0.0_f64, series.t_s[i0]);
    for i in i0..i1 {
        let e = series.measured[i] - series.target[i];
        sum += e;
        sum2 += e * e;
        if e.abs() > worst.abs() {
            worst = e;
            t_worst = series.t_s[i];
        }
    }
    let n = (i1 - i0) as f64;
    Some(TrackingError {
        t_s: series.t_s[i0],
        t_end_s: series.t_s[i1 - 1],
        rms_error_deg: (sum2 / n).sqrt(),
        mean_error_deg: sum / n,
        max_error_deg: worst,
        t_max_error_s: t_worst,
    })
}

/// How a chirp's frequency goes from `f0_hz` to `f1_hz`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Sweep {
    /// f(τ) = f0 + (f1 - f0) τ / T.
    Linear,
    /// f(τ) = f0 (f1 / f0)^(τ / T) (exponential in time: equal time per octave).
    Logarithmic,
}

/// A chirp's phase law: φ(t_start) = 0, frequency from `f0_hz` at `t_start_s` to `f1_hz` at
/// `t_start_s + duration_s`. `f0_hz == f1_hz` is a plain sine.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Chirp {
    pub t_start_s: f64,
    pub duration_s: f64,
    pub f0_hz: f64,
    pub f1_hz: f64,
    pub sweep: Sweep,
}

impl Chirp {
    fn check(&self) -> Result<(), CliError> {
        let ok = self.t_start_s.is_finite()
            && self.duration_s.is_finite()
            && self.duration_s > 0.0
            && self.f0_hz.is_finite()
            && self.f1_hz.is_finite()
            && self.f0_hz > 0.0
            && self.f1_hz > 0.0;
        if ok {
            Ok(())
        } else {
            Err(CliError::invalid(format!(
                "chirp: need a positive duration and positive frequencies, got {self:?}"
            )))
        }
    }

    /// Phase in cycles (φ / 2π) at time `t` (τ = t - t_start clamped to the sweep).
    pub fn cycles(&self, t: f64) -> f64 {
        let tau = (t - self.t_start_s).clamp(0.0, self.duration_s);
        let (f0, f1, big_t) = (self.f0_hz, self.f1_hz, self.duration_s);
        match self.sweep {
            _ if f0 == f1 => f0 * tau,
            Sweep::Linear => f0 * tau + (f1 - f0) * tau * tau / (2.0 * big_t),
            Sweep::Logarithmic => {
                let ln_k = (f1 / f0).ln();
                f0 * big_t / ln_k * ((ln_k * tau / big_t).exp() - 1.0)
            }
        }
    }

    /// Instantaneous frequency at time `t`, Hz.
    pub fn frequency_hz(&self, t: f64) -> f64 {
        let x = ((t - self.t_start_s) / self.duration_s).clamp(0.0, 1.0);
        match self.sweep {
            Sweep::Linear => self.f0_hz + (self.f1_hz - self.f0_hz) * x,
            Sweep::Logarithmic => self.f0_hz * (self.f1_hz / self.f0_hz).powf(x),
        }
    }
}

/// Gain and phase of the measured series against the target at one frequency.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrequencyPoint {
    /// The window's mean instantaneous frequency, Hz.
    pub f_hz: f64,
    /// The window's middle, s.
    pub t_s: f64,
    pub gain: f64,
    pub gain_db: f64,
    /// Phase of measured relative to target, degrees (negative = lag).
    pub phase_deg: f64,
    /// Fitted amplitudes of target and measured, in the series' unit.
    pub target_amplitude: f64,
    pub measured_amplitude: f64,
}

/// The chirp's error statistics and its frequency response.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChirpMetrics {
    pub error: Option<TrackingError>,
    pub response: Vec<FrequencyPoint>,
}

/// How a chirp is cut into analysis windows: each window spans a whole number of cycles of the chirp's
/// phase, at least `min_cycles`, and (for a sweep) at least 1/`points_per_decade` of a decade of frequency,
/// so that the points are about evenly spaced on a log-frequency axis where cycles allow.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ChirpWindows {
    pub min_cycles: u32,
    pub points_per_decade: f64,
}

impl Default for ChirpWindows {
    fn default() -> Self {
        ChirpWindows {
            min_cycles: 2,
            points_per_decade: 10.0,
        }
    }
}

/// Error statistics over the sweep and gain/phase per window (see the module documentation).
pub fn chirp_response(
    series: &Series,
    chirp: &Chirp,
    windows: &ChirpWindows,
) -> Result<ChirpMetrics, CliError> {
    chirp.check()?;
    if windows.min_cycles == 0
        || !(windows.points_per_decade.is_finite() && windows.points_per_decade > 0.0)
    {
        return Err(CliError::invalid(format!(
            "chirp windows: need at least 1 cycle and a positive number of points per decade, got {windows:?}"
        )));
    }
    let t_end = chirp.t_start_s + chirp.duration_s;
    let error = tracking_error(series, chirp.t_start_s, t_end);
    let i0 = series.index_at(chirp.t_start_s);
    // Samples up to and including the chirp's end.
    let i1 = series.t_s.partition_point(|&x| x <= t_end + T_EPS_S);
    let min_cycles = f64::from(windows.min_cycles);
    let band_decades = 1.0 / windows.points_per_decade;
    let sweeping = chirp.f0_hz != chirp.f1_hz;
    let full_cycles =
        |i: usize, c_start: f64| (chirp.cycles(series.t_s[i]) - c_start + 1e-9).floor();

    // Window boundaries: [start, end) sample ranges with their whole-cycle counts.
    let mut bounds: Vec<(usize, usize, f64)> = Vec::new();
    let (mut start, mut c_start, mut prev_full) = (i0, 0.0, 0.0);
    let mut f_a = chirp.frequency_hz(chirp.t_start_s);
    for i in i0..i1 {
        let full = full_cycles(i, c_start);
        let band_ok = !sweeping
            || (chirp.frequency_hz(series.t_s[i]) / f_a).log10().abs() >= band_decades - 1e-12;
        if full > prev_full && full >= min_cycles && band_ok {
            bounds.push((start, i, full));
            start = i;
            c_start += full;
            f_a = chirp.frequency_hz(series.t_s[i]);
            prev_full = 0.0;
        } else {
            prev_full = full;
        }
    }
    // The last window ends at the chirp's end, when it holds enough whole cycles.
    if start < i1 {
        let full = full_cycles(i1 - 1, c_start);
        if full >= min_cycles {
            let end = (start..i1)
                .find(|&i| full_cycles(i, c_start) >= full)
                .unwrap_or(i1);
            bounds.push((start, end, full));
        }
    }

    let mut response: Vec<FrequencyPoint> = Vec::new();
    for (a, b, cycles_in) in bounds {
        if b - a < 2 || ((b - a) as f64) < MIN_SAMPLES_PER_CYCLE * cycles_in {
            continue;
        }
        let (ta, tb) = (series.t_s[a], series.t_s[b - 1]);
        let t_mid = 0.5 * (ta + tb);
        let basis = |i: usize| {
            let ph = 2.0 * std::f64::consts::PI * chirp.cycles(series.t_s[i]);
            [1.0, series.t_s[i] - t_mid, ph.sin(), ph.cos()]
        };
        let (Some(ft), Some(fm)) = (
            least_squares(a..b, &basis, series.target),
            least_squares(a..b, &basis, series.measured),
        ) else {
            continue;
        };
        let (rt, th_t) = (ft[2].hypot(ft[3]), ft[3].atan2(ft[2]));
        let (rm, th_m) = (fm[2].hypot(fm[3]), fm[3].atan2(fm[2]));
        if rt == 0.0 {
            continue;
        }
        let mut phase = wrap_deg((th_m - th_t).to_degrees());
        if let Some(last) = response.last() {
            phase += 360.0 * ((last.phase_deg - phase) / 360.0).round();
        }
        let gain = rm / rt;
        let cycles = chirp.cycles(tb) - chirp.cycles(ta);
        response.push(FrequencyPoint {
            f_hz: if tb > ta && cycles > 0.0 {
                cycles / (tb - ta)
            } else {
                chirp.frequency_hz(t_mid)
            },
            t_s: t_mid,
            gain,
            gain_db: 20.0 * gain.log10(),
            phase_deg: phase,
            target_amplitude: rt,
            measured_amplitude: rm,
        });
    }
    Ok(ChirpMetrics { error, response })
}

/// Wraps degrees into (-180, 180].
fn wrap_deg(x: f64) -> f64 {
    let y = x - 360.0 * (x / 360.0).round();
    if y <= -180.0 {
        y + 360.0
    } else {
        y
    }
}

/// Least-squares coefficients of `y ≈ Σ c_j basis_j` over the samples `range`, by the normal equations
/// (4 unknowns, Gaussian elimination with partial pivoting). `None` if singular.
fn least_squares(
    range: std::ops::Range<usize>,
    basis: &dyn Fn(usize) -> [f64; 4],
    y: &[f64],
) -> Option<[f64; 4]> {
    let mut a = [[0.0_f64; 5]; 4];
    for i in range {
        let b = basis(i);
        for r in 0..4 {
            for c in 0..4 {
                a[r][c] += b[r] * b[c];
            }
            a[r][4] += b[r] * y[i];
        }
    }
    let scale = (0..4).map(|r| a[r][r].abs()).fold(0.0, f64::max);
    for col in 0..4 {
        let piv = (col..4).max_by(|&x, &y| a[x][col].abs().total_cmp(&a[y][col].abs()))?;
        if a[piv][col].abs() <= 1e-12 * scale {
            return None;
        }
        a.swap(col, piv);
        let pivot_row = a[col];
        for (r, row) in a.iter_mut().enumerate() {
            if r != col {
                let f = row[col] / pivot_row[col];
                for (x, p) in row.iter_mut().zip(pivot_row).skip(col) {
                    *x -= f * p;
                }
            }
        }
    }
    Some([
        a[0][4] / a[0][0],
        a[1][4] / a[1][1],
        a[2][4] / a[2][2],
        a[3][4] / a[3][3],
    ])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The segments of a piecewise-constant target: the initial one, then one at every sample where the
    /// target's value changes (the change's time is that sample's time).
    fn step_segments(series: &Series) -> Vec<StepSegment> {
        let mut segs = vec![StepSegment {
            t_s: series.t_s[0],
            target: series.target[0],
            previous_target: None,
        }];
        for i in 1..series.len() {
            let (prev, now) = (series.target[i - 1], series.target[i]);
            if now.to_bits() != prev.to_bits() {
                segs.push(StepSegment {
                    t_s: series.t_s[i],
                    target: now,
                    previous_target: Some(prev),
                });
            }
        }
        segs
    }

    const DT: f64 = 1e-3;

    fn times(n: usize) -> Vec<f64> {
        (0..n).map(|k| k as f64 * DT).collect()
    }

    /// First-order response to one set-point step at `ts` from `from` (settled) to `to`.
    fn first_order(t: &[f64], ts: f64, from: f64, to: f64, tau: f64) -> (Vec<f64>, Vec<f64>) {
        t.iter()
            .map(|&x| {
                if x < ts - 1e-12 {
                    (from, from)
                } else {
                    (to, from + (to - from) * (1.0 - (-(x - ts) / tau).exp()))
                }
            })
            .unzip()
    }

    #[test]
    fn first_order_step_rise_is_ln9_tau_and_settling_ln50_tau() {
        let tau = 0.05;
        let t = times(3000);
        // Trimmed at 4 with a 0.01 offset, step to 13.5 at 0.2 s, step to 8 at 1.6 s.
        let mut target: Vec<f64> = Vec::new();
        let mut m: Vec<f64> = Vec::new();
        for &tt in &t {
            let (r, y) = if tt < 0.2 - 1e-12 {
                (4.0, 4.01)
            } else if tt < 1.6 - 1e-12 {
                (13.5, 4.0 + 9.5 * (1.0 - (-(tt - 0.2) / tau).exp()))
            } else {
                let y_at = 4.0 + 9.5 * (1.0 - (-1.4_f64 / tau).exp());
                (8.0, 8.0 + (y_at - 8.0) * (-(tt - 1.6) / tau).exp())
            };
            target.push(r);
            m.push(y);
        }
        let s = Series::new(&t, &target, &m).unwrap();
        let segs = step_segments(&s);
        assert_eq!(segs.len(), 3);
        assert!((segs[1].t_s - 0.2).abs() < 1e-12 && segs[1].previous_target == Some(4.0));
        let r = step_metrics(&s, &segs);
        // Initial segment: error only.
        assert!((r[0].steady_state_error_deg.unwrap() - 0.01).abs() < 1e-12);
        assert!((r[0].final_deg.unwrap() - 4.01).abs() < 1e-12);
        assert_eq!(
            (r[0].rise_time_s, r[0].settling_time_s, r[0].overshoot_pct),
            (None, None, None)
        );
        for seg in &r[1..] {
            let rise = seg.rise_time_s.unwrap();
            // Linear interpolation of an exponential sampled at 1 ms (τ = 50 ms): error < 1e-4 s.
            assert!((rise - tau * 9_f64.ln()).abs() < 1e-4, "{rise}");
            let settle = seg.settling_time_s.unwrap();
            assert!((settle - tau * 50_f64.ln()).abs() < 1e-4, "{settle}");
            assert_eq!(seg.overshoot_pct, Some(0.0));
            assert!(seg.steady_state_error_deg.unwrap().abs() < 1e-9);
        }
        assert_eq!(r[2].target_deg, 8.0);
        // The last segment's window: 50 samples.
        let tail: f64 = m[2950..].iter().sum::<f64>() / 50.0;
        assert_eq!(r[2].final_deg.unwrap(), tail);
        let json = serde_json::to_value(&r[0]).unwrap();
        for key in [
            "t_s",
            "target_deg",
            "final_deg",
            "steady_state_error_deg",
            "rise_time_s",
            "settling_time_s",
            "overshoot_pct",
            "surface_error_deg",
        ] {
            assert!(json.get(key).is_some(), "{key} missing in {json}");
        }
        assert!(json["rise_time_s"].is_null());
    }

    /// Unit step response of ω²/(s² + 2ζω s + ω²).
    fn second_order(tt: f64, zeta: f64, wn: f64) -> f64 {
        if tt <= 0.0 {
            return 0.0;
        }
        let wd = wn * (1.0 - zeta * zeta).sqrt();
        1.0 - (-zeta * wn * tt).exp() / (1.0 - zeta * zeta).sqrt() * (wd * tt + zeta.acos()).sin()
    }

    /// Brute force on a 1 us grid: first time y reaches `level`, and last time |y - 1| > band.
    fn brute(zeta: f64, wn: f64, tmax: f64) -> (f64, f64, f64) {
        let n = (tmax / 1e-6) as usize;
        let y = |k: usize| second_order(k as f64 * 1e-6, zeta, wn);
        let first = |lvl: f64| (0..n).find(|&k| y(k) >= lvl).unwrap() as f64 * 1e-6;
        let last_out = (0..n).rev().find(|&k| (y(k) - 1.0).abs() > 0.02).unwrap() as f64 * 1e-6;
        (first(0.1), first(0.9), last_out)
    }

    #[test]
    fn second_order_overshoot_rise_and_settling_down_and_up() {
        let (zeta, wn) = (0.4_f64, 30.0);
        let t = times(1500);
        let ts = 0.1;
        for (from, to) in [(2.0, 7.0), (7.0, 2.0)] {
            let target: Vec<f64> = t
                .iter()
                .map(|&x| if x < ts - 1e-12 { from } else { to })
                .collect();
            let m: Vec<f64> = t
                .iter()
                .map(|&x| from + (to - from) * second_order(x - ts, zeta, wn))
                .collect();
            let s = Series::new(&t, &target, &m).unwrap();
            let r = step_metrics(&s, &step_segments(&s));
            let expect_os =
                100.0 * (-zeta * std::f64::consts::PI / (1.0 - zeta * zeta).sqrt()).exp();
            let os = r[1].overshoot_pct.unwrap();
            // The sampled peak is within (1 ms)^2 curvature of the true one.
            assert!((os - expect_os).abs() < 0.05, "{os} vs {expect_os}");
            let (t10, t90, settle) = brute(zeta, wn, 1.3);
            assert!((r[1].rise_time_s.unwrap() - (t90 - t10)).abs() < 2e-4);
            assert!(
                (r[1].settling_time_s.unwrap() - settle).abs() < 2e-4,
                "{:?} vs {settle}",
                r[1].settling_time_s
            );
        }
    }

    #[test]
    fn unreached_metrics_are_none() {
        // A slow first-order response that reaches neither 90 % nor the 2 % band before the end.
        let t = times(500);
        let (target, m) = first_order(&t, 0.1, 0.0, 10.0, 1.0);
        let s = Series::new(&t, &target, &m).unwrap();
        let r = step_metrics(&s, &step_segments(&s));
        assert_eq!(r[1].rise_time_s, None);
        assert_eq!(r[1].settling_time_s, None);
        assert_eq!(r[1].overshoot_pct, Some(0.0));
        // A zero step: defined segment, no step metrics.
        let segs = [
            StepSegment {
                t_s: 0.0,
                target: 0.0,
                previous_target: None,
            },
            StepSegment {
                t_s: 0.2,
                target: 0.0,
                previous_target: Some(0.0),
            },
        ];
        let flat = vec![0.0; 500];
        let s = Series::new(&t, &flat, &flat).unwrap();
        let r = step_metrics(&s, &segs);
        assert_eq!(r[1].rise_time_s, None);
        assert_eq!(r[1].steady_state_error_deg, Some(0.0));
        // A segment after the data.
        let late = [StepSegment {
            t_s: 9.0,
            target: 1.0,
            previous_target: Some(0.0),
        }];
        assert_eq!(step_metrics(&s, &late)[0].final_deg, None);
    }

    #[test]
    fn bad_series_are_errors() {
        assert!(Series::new(&[], &[], &[]).is_err());
        assert!(Series::new(&[0.0, 1.0], &[0.0], &[0.0, 1.0]).is_err());
        assert!(Series::new(&[0.0, 0.0], &[0.0, 0.0], &[0.0, 1.0]).is_err());
        assert!(Series::new(&[0.0, f64::NAN], &[0.0, 0.0], &[0.0, 1.0]).is_err());
    }

    #[test]
    fn tracking_error_of_a_ramp_with_a_lag() {
        // Ramp 10 deg/s, measured lags by 20 ms: constant error -0.2 deg.
        let t = times(1000);
        let target: Vec<f64> = t.iter().map(|x| 10.0 * x).collect();
        let m: Vec<f64> = t.iter().map(|x| 10.0 * (x - 0.02)).collect();
        let s = Series::new(&t, &target, &m).unwrap();
        let e = tracking_error(&s, 0.1, 0.9).unwrap();
        assert!((e.rms_error_deg - 0.2).abs() < 1e-9);
        assert!((e.mean_error_deg + 0.2).abs() < 1e-9);
        assert!((e.max_error_deg + 0.2).abs() < 1e-9);
        assert!((e.t_s - 0.1).abs() < 1e-12 && (e.t_end_s - 0.899).abs() < 1e-12);
        assert_eq!(tracking_error(&s, 5.0, 6.0), None);
    }

    #[test]
    fn pure_sine_gain_and_phase_are_recovered() {
        // 4 s at 2.5 Hz: 10 cycles, the last sample at 4 s closing the fifth window of 2.
        let t = times(4001);
        let f = 2.5;
        let (g, lag_deg) = (0.7, -30.0_f64);
        let w = 2.0 * std::f64::consts::PI * f;
        let target: Vec<f64> = t.iter().map(|x| 5.0 + 2.0 * (w * x).sin()).collect();
        let m: Vec<f64> = t
            .iter()
            .map(|x| 5.1 + 0.01 * x + g * 2.0 * (w * x + lag_deg.to_radians()).sin())
            .collect();
        let s = Series::new(&t, &target, &m).unwrap();
        let chirp = Chirp {
            t_start_s: 0.0,
            duration_s: 4.0,
            f0_hz: f,
            f1_hz: f,
            sweep: Sweep::Linear,
        };
        let two = ChirpWindows {
            min_cycles: 2,
            ..ChirpWindows::default()
        };
        let r = chirp_response(&s, &chirp, &two).unwrap();
        assert_eq!(r.response.len(), 5);
        for p in &r.response {
            assert!((p.f_hz - f).abs() < 1e-9, "{p:?}");
            assert!((p.gain - g).abs() < 1e-9, "{p:?}");
            assert!((p.phase_deg - lag_deg).abs() < 1e-7, "{p:?}");
            assert!((p.target_amplitude - 2.0).abs() < 1e-9);
            assert!((p.gain_db - 20.0 * g.log10()).abs() < 1e-7);
        }
    }

    #[test]
    fn slow_chirp_through_a_first_order_lag_gives_its_bode_plot() {
        // y' = (u - y)/τ, simulated exactly for piecewise-constant u at 10 us, sampled at 1 kHz.
        let tau = 0.02_f64;
        let chirp = Chirp {
            t_start_s: 0.5,
            duration_s: 30.0,
            f0_hz: 0.5,
            f1_hz: 20.0,
            sweep: Sweep::Logarithmic,
        };
        let dt = 1e-5;
        let a = (-dt / tau).exp();
        let n = 31_000 * 100;
        let (mut t, mut target, mut m) = (Vec::new(), Vec::new(), Vec::new());
        let mut y = 0.0;
        for k in 0..n {
            let tt = k as f64 * dt;
            let u = if tt < chirp.t_start_s {
                0.0
            } else {
                3.0 * (2.0 * std::f64::consts::PI * chirp.cycles(tt)).sin()
            };
            if k % 100 == 0 {
                t.push(tt);
                target.push(u);
                m.push(y);
            }
            y = a * y + (1.0 - a) * u;
        }
        let s = Series::new(&t, &target, &m).unwrap();
        let r = chirp_response(&s, &chirp, &ChirpWindows::default()).unwrap();
        // 0.5 to 20 Hz is 1.6 decades: about 16 points at 10 per decade, fewer where 2 cycles span
        // more than a tenth of a decade (below 1 Hz here).
        assert!((14..=16).contains(&r.response.len()), "{:?}", r.response);
        assert!(
            (0.5..0.7).contains(&r.response[0].f_hz),
            "{:?}",
            r.response[0]
        );
        for w in r.response.windows(2) {
            let ratio = w[1].f_hz / w[0].f_hz;
            assert!((1.1..1.45).contains(&ratio), "{ratio}");
        }
        for p in &r.response {
            let wt = 2.0 * std::f64::consts::PI * p.f_hz * tau;
            let gain = 1.0 / (1.0 + wt * wt).sqrt();
            // The hold of the simulation delays by dt/2.
            let phase = -wt.atan().to_degrees() - 180.0 * p.f_hz * dt;
            assert!((p.gain - gain).abs() < 0.01, "{p:?} expected gain {gain}");
            assert!((p.phase_deg - phase).abs() < 1.0, "{p:?} expected {phase}");
        }
        assert!(r.error.unwrap().rms_error_deg > 0.1);
    }

    #[test]
    fn chirp_rejects_bad_parameters() {
        let t = times(10);
        let z = vec![0.0; 10];
        let s = Series::new(&t, &z, &z).unwrap();
        let mut c = Chirp {
            t_start_s: 0.0,
            duration_s: 1.0,
            f0_hz: 0.0,
            f1_hz: 1.0,
            sweep: Sweep::Logarithmic,
        };
        let w = ChirpWindows::default();
        assert!(chirp_response(&s, &c, &w).is_err());
        c.f0_hz = 1.0;
        let zero = ChirpWindows { min_cycles: 0, ..w };
        assert!(chirp_response(&s, &c, &zero).is_err());
        // 10 samples of 1 ms: no window has 2 cycles.
        assert!(chirp_response(&s, &c, &w).unwrap().response.is_empty());
    }
}
