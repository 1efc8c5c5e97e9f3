//! Gain design by pole placement from the controller's nominal model (no gain typed in), and the discrete
//! models that check the designs with the delays of the real-time exchange.
//!
//! The delays (docs/DESIGN.md section 2): the command computed from sample k is applied by the plant over
//! [t_{k+1}, t_{k+2}): one base period of LET transport plus the zero-order hold, 1.5 periods on average. The
//! discrete model of one current axis is therefore, with the exact ZOH discretisation of the R-L branch,
//! `i_{k+1} = a i_k + b u_{k-1}`, `a = exp(-R T / L)`, `b = (1 - a) / R`.
//!
//! - Current loops (docs/PARAMETERS.md "Control"): first-order design at `wc`, the PI zero cancelling the R-L pole:
//!   `Kp = L wc`, `Ki = R wc` (eq. 8-9: each axis is an R-L branch once the link terms of eq. 10-11 are
//!   compensated). With the delay above and the backward-Euler integrator of [`crate::current_loop`] the
//!   closed loop is `z^3 - (1 + a) z^2 + (a + b (Kp + Ki T)) z - b Kp = 0`: a near-cancelled pole close to `a`
//!   and a pair close to the roots of `z^2 - z + b (Kp + Ki T)`, 2.5 % overshoot, 90 % in 0.44 ms at 500 Hz.
//!   [`CurrentLoopModel`] is that model, sample by sample, the prediction the measured response is compared to.
//! - Speed loop (1 kHz, mechanical time constant): `J dOmega/dt = Cem - B Omega` placed on
//!   `s^2 + 2 zeta wn s + wn^2`: `Kp = 2 zeta wn J - B`, `Ki = wn^2 J`.
//! - Position loop (1 kHz): `K` 1/s on the surface angle (a first-order loop, the speed loop being ten times
//!   faster), plus a slow integral `Ki = ratio K^2` (its zero at `ratio K`) against the leakage-driven error.
//!
//! Each design is checked in discrete time with every delay: the lifted linear model of the loop (per period
//! of that loop, the inner loops at the base rate inside) is built, and its spectral radius `rho` must show a
//! decay rate `-ln(rho) / T` of at least [`MIN_DECAY_FRACTION`] of the slowest mode the continuous design
//! intended (a delay that destabilises a loop, or nearly, is refused).

use crate::nominal::NominalModel;
use std::f64::consts::PI;

/// A design is refused when its discrete closed loop with the delays decays slower than this fraction of the
/// slowest decay rate of the continuous design (an unstable loop has a negative rate).
pub const MIN_DECAY_FRACTION: f64 = 0.5;

/// Design targets: the only numbers typed in are these closed-loop specifications.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DesignTargets {
    /// Current loop bandwidth (first-order loop), Hz. docs/PARAMETERS.md: 500 Hz.
    pub current_bandwidth_hz: f64,
    /// Speed loop natural frequency, Hz. docs/PARAMETERS.md: 40 Hz.
    pub speed_natural_hz: f64,
    /// Speed loop damping ratio. docs/PARAMETERS.md: 0.7.
    pub speed_damping: f64,
    /// Position loop gain on the surface angle, 1/s. docs/PARAMETERS.md: 25 1/s (about 4 Hz).
    pub position_gain_per_s: f64,
    /// Position integral: its zero at `ratio * K`, i.e. `Ki = ratio * K^2`. 0 disables the integral.
    pub position_integral_ratio: f64,
    /// The position integral integrates only while |angle error| is below this band, rad (conditional
    /// integration: it captures the small leakage residual, not the transient of a step).
    pub position_integral_band_rad: f64,
}

impl Default for DesignTargets {
    fn default() -> Self {
        Self {
            current_bandwidth_hz: 500.0,
            speed_natural_hz: 40.0,
            speed_damping: 0.7,
            position_gain_per_s: 25.0,
            position_integral_ratio: 0.1,
            position_integral_band_rad: 0.5 * PI / 180.0,
        }
    }
}

/// Proportional and integral gains of a PI, with the period it runs at.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PiGains {
    /// Proportional gain (output unit per input unit).
    pub kp: f64,
    /// Integral gain (output unit per input unit per second).
    pub ki: f64,
    /// Sampling period, s.
    pub period_s: f64,
}

/// Current loop gains, d and q axes (V/A and V/(A s)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurrentGains {
    pub d: PiGains,
    pub q: PiGains,
    /// Spectral radius of the discrete closed loop with the 1.5-period delay (q axis; d is the same with Ld).
    pub spectral_radius: f64,
}

/// Speed loop gains (N m s/rad, N m/rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedGains {
    pub pi: PiGains,
    /// Spectral radius of the lifted discrete model (speed PI at the slow rate, current loop and its delay at
    /// the base rate, mechanical ZOH model), per slow period.
    pub spectral_radius: f64,
}

/// Position loop gains, on the surface angle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionGains {
    /// Proportional gain K, 1/s (angle rate per angle error).
    pub k_per_s: f64,
    /// Integral gain, 1/s^2.
    pub ki_per_s2: f64,
    /// Conditional-integration band, rad.
    pub integral_band_rad: f64,
    /// Period, s.
    pub period_s: f64,
    /// Spectral radius of the lifted discrete model of the whole cascade (linearised at theta_n), per slow
    /// period.
    pub spectral_radius: f64,
}

/// All gains of the cascade.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gains {
    pub current: CurrentGains,
    pub speed: SpeedGains,
    pub position: PositionGains,
}

/// Why a design was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DesignError {
    #[error("nominal model: {0} must be a finite positive number")]
    BadNominal(&'static str),
    #[error(
        "design target {0} must be a finite positive number (or non-negative where 0 disables)"
    )]
    BadTarget(&'static str),
    #[error("the slow period ({slow_ns} ns) must be an exact multiple of the base period ({base_ns} ns)")]
    PeriodRatio { base_ns: u64, slow_ns: u64 },
    #[error("speed loop: 2 zeta wn J = {two_zeta_wn_j} N m s/rad does not exceed the viscous friction B = {b}: Kp would be <= 0")]
    SpeedKpNotPositive { two_zeta_wn_j: f64, b: f64 },
    #[error("{loop_name} loop: the discrete closed loop with its delays is not stable enough (spectral radius {spectral_radius:.5} per period, at most {max_spectral_radius:.5} required)")]
    Unstable {
        loop_name: &'static str,
        spectral_radius: f64,
        max_spectral_radius: f64,
    },
}

/// Slowest decay rate (1/s) of the continuous poles of `s^2 + a1 s + a0` (a0 = 0: the single pole -a1).
fn slowest_decay(a1: f64, a0: f64) -> f64 {
    let disc = a1 * a1 - 4.0 * a0;
    if disc < 0.0 {
        0.5 * a1
    } else {
        0.5 * (a1 - libm::sqrt(disc))
    }
    .max(if a0 == 0.0 { a1 } else { 0.0 })
}

/// Refuses a design whose discrete spectral radius per `period_s` decays slower than
/// `MIN_DECAY_FRACTION * decay_design`.
fn check_decay(
    loop_name: &'static str,
    spectral_radius: f64,
    decay_design_per_s: f64,
    period_s: f64,
) -> Result<(), DesignError> {
    let max_spectral_radius = libm::exp(-MIN_DECAY_FRACTION * decay_design_per_s * period_s);
    if spectral_radius.is_nan() || spectral_radius > max_spectral_radius {
        return Err(DesignError::Unstable {
            loop_name,
            spectral_radius,
            max_spectral_radius,
        });
    }
    Ok(())
}

fn check_target(name: &'static str, v: f64, allow_zero: bool) -> Result<(), DesignError> {
    let ok = v.is_finite() && (v > 0.0 || (allow_zero && v == 0.0));
    if ok {
        Ok(())
    } else {
        Err(DesignError::BadTarget(name))
    }
}

/// The ratio slow period / base period, which must be an integer >= 1.
pub fn rate_ratio(nominal: &NominalModel) -> Result<u32, DesignError> {
    let (base_ns, slow_ns) = (nominal.base_period_ns, nominal.slow_period_ns);
    let err = DesignError::PeriodRatio { base_ns, slow_ns };
    if base_ns == 0 || slow_ns == 0 || slow_ns % base_ns != 0 {
        return Err(err);
    }
    u32::try_from(slow_ns / base_ns).map_err(|_| err)
}

/// Designs the whole cascade and checks every loop in discrete time with its delays.
pub fn design(nominal: &NominalModel, targets: &DesignTargets) -> Result<Gains, DesignError> {
    nominal.validate().map_err(DesignError::BadNominal)?;
    check_target("current_bandwidth_hz", targets.current_bandwidth_hz, false)?;
    check_target("speed_natural_hz", targets.speed_natural_hz, false)?;
    check_target("speed_damping", targets.speed_damping, false)?;
    check_target("position_gain_per_s", targets.position_gain_per_s, false)?;
    check_target(
        "position_integral_ratio",
        targets.position_integral_ratio,
        true,
    )?;
    check_target(
        "position_integral_band_rad",
        targets.position_integral_band_rad,
        true,
    )?;
    let ratio = rate_ratio(nominal)?;

    let current = design_current(nominal, targets.current_bandwidth_hz)?;
    let speed = design_speed(nominal, targets, &current, ratio)?;
    let position = design_position(nominal, targets, &current, &speed, ratio)?;
    Ok(Gains {
        current,
        speed,
        position,
    })
}

/// Current PI per axis: `Kp = L wc`, `Ki = R wc` (docs/PARAMETERS.md), checked with the 1.5-period delay.
pub fn design_current(
    nominal: &NominalModel,
    bandwidth_hz: f64,
) -> Result<CurrentGains, DesignError> {
    let wc = 2.0 * PI * bandwidth_hz;
    let t = nominal.base_period_s();
    let axis = |l_h: f64| PiGains {
        kp: l_h * wc,
        ki: nominal.ra_ohm * wc,
        period_s: t,
    };
    let (d, q) = (axis(nominal.ld_h), axis(nominal.lq_h));
    let rho = |g: &PiGains, l_h: f64| {
        let m = CurrentAxis::new(nominal.ra_ohm, l_h, t, g);
        spectral_radius(&lift::<3>(|x| m.advance_free(x), 1))
    };
    let spectral_radius = rho(&q, nominal.lq_h).max(rho(&d, nominal.ld_h));
    // Slowest intended mode: the loop at wc, or the R-L pole the PI zero cancels (it stays, with a tiny
    // residue, as the cancellation is never exact).
    let decay = wc.min(nominal.ra_ohm / nominal.ld_h.max(nominal.lq_h));
    check_decay("current", spectral_radius, decay, t)?;
    Ok(CurrentGains {
        d,
        q,
        spectral_radius,
    })
}

/// Speed PI: `Kp = 2 zeta wn J - B`, `Ki = wn^2 J`, checked on the lifted multi-rate model.
pub fn design_speed(
    nominal: &NominalModel,
    targets: &DesignTargets,
    current: &CurrentGains,
    ratio: u32,
) -> Result<SpeedGains, DesignError> {
    let wn = 2.0 * PI * targets.speed_natural_hz;
    let j = nominal.j_kg_m2;
    let b = nominal.viscous_nm_s_per_rad;
    let two_zeta_wn_j = 2.0 * targets.speed_damping * wn * j;
    if two_zeta_wn_j <= b {
        return Err(DesignError::SpeedKpNotPositive { two_zeta_wn_j, b });
    }
    let pi = PiGains {
        kp: two_zeta_wn_j - b,
        ki: wn * wn * j,
        period_s: nominal.slow_period_s(),
    };
    let cascade = LinearCascade::new(nominal, current, &pi, None, ratio);
    let spectral_radius = spectral_radius(&lift::<5>(|x| cascade.speed_period(x), 1));
    let decay = slowest_decay(2.0 * targets.speed_damping * wn, wn * wn)
        .min(current_decay(nominal, current));
    check_decay("speed", spectral_radius, decay, pi.period_s)?;
    Ok(SpeedGains {
        pi,
        spectral_radius,
    })
}

/// Position loop: K on the surface angle, integral `ratio K^2`, checked on the lifted model of the cascade.
pub fn design_position(
    nominal: &NominalModel,
    targets: &DesignTargets,
    current: &CurrentGains,
    speed: &SpeedGains,
    ratio: u32,
) -> Result<PositionGains, DesignError> {
    let k = targets.position_gain_per_s;
    let gains = PositionGains {
        k_per_s: k,
        ki_per_s2: targets.position_integral_ratio * k * k,
        integral_band_rad: targets.position_integral_band_rad,
        period_s: nominal.slow_period_s(),
        spectral_radius: 0.0,
    };
    let cascade = LinearCascade::new(nominal, current, &speed.pi, Some(&gains), ratio);
    let spectral_radius = spectral_radius(&lift::<7>(|x| cascade.position_period(x), 1));
    let wn = 2.0 * PI * targets.speed_natural_hz;
    let decay = slowest_decay(k, gains.ki_per_s2)
        .min(slowest_decay(2.0 * targets.speed_damping * wn, wn * wn))
        .min(current_decay(nominal, current));
    check_decay("position", spectral_radius, decay, gains.period_s)?;
    Ok(PositionGains {
        spectral_radius,
        ..gains
    })
}

/// The slowest intended decay of the current loop, 1/s (see [`design_current`]).
fn current_decay(nominal: &NominalModel, current: &CurrentGains) -> f64 {
    let l = nominal.ld_h.max(nominal.lq_h);
    (current.q.kp / nominal.lq_h).min(nominal.ra_ohm / l)
}

/// One current axis of the discrete model: R-L branch (exact ZOH), one period of transport delay, the
/// backward-Euler PI of [`crate::current_loop`].
#[derive(Debug, Clone, Copy)]
struct CurrentAxis {
    a: f64,
    b: f64,
    kp: f64,
    ki_t: f64,
}

impl CurrentAxis {
    fn new(r_ohm: f64, l_h: f64, t_s: f64, g: &PiGains) -> Self {
        let a = libm::exp(-r_ohm * t_s / l_h);
        Self {
            a,
            b: (1.0 - a) / r_ohm,
            kp: g.kp,
            ki_t: g.ki * t_s,
        }
    }

    /// One base tick with reference `i_ref`; state `[i, integrator, u_prev]`. Returns the PI output.
    fn tick(&self, x: &mut [f64; 3], i_ref: f64) -> f64 {
        let e = i_ref - x[0];
        x[1] += self.ki_t * e;
        let u = self.kp * e + x[1];
        x[0] = self.a * x[0] + self.b * x[2];
        x[2] = u;
        u
    }

    fn advance_free(&self, x: [f64; 3]) -> [f64; 3] {
        let mut y = x;
        self.tick(&mut y, 0.0);
        y
    }
}

/// The linearised cascade for the discrete checks: position (as an angle, linearised at theta_n), speed PI at
/// the slow rate, current loop (q axis) with its delay and the mechanical ZOH model at the base rate. Leakage,
/// load and saturations are left out (they do not move the poles of the linear loop).
struct LinearCascade {
    axis: CurrentAxis,
    speed: PiGains,
    position: Option<PositionGains>,
    kt: f64,
    alpha: f64,
    beta: f64,
    t_s: f64,
    ratio: u32,
    /// Angle rate of the surface per unit of motor speed, (rad/s)/(rad/s), at theta_n.
    theta_per_omega: f64,
}

impl LinearCascade {
    fn new(
        n: &NominalModel,
        current: &CurrentGains,
        speed: &PiGains,
        position: Option<&PositionGains>,
        ratio: u32,
    ) -> Self {
        let t_s = n.base_period_s();
        let (j, b) = (n.j_kg_m2, n.viscous_nm_s_per_rad);
        let alpha = libm::exp(-b * t_s / j);
        let beta = if b > 0.0 { (1.0 - alpha) / b } else { t_s / j };
        Self {
            axis: CurrentAxis::new(n.ra_ohm, n.lq_h, t_s, &current.q),
            speed: *speed,
            position: position.copied(),
            kt: n.torque_constant_nm_per_a(),
            alpha,
            beta,
            t_s,
            ratio,
            theta_per_omega: 1.0 / (n.pump_rad_per_m() * n.lever_arm_m),
        }
    }

    /// One slow period of the speed loop: state `[omega, speed integrator, i, current integrator, u_prev]`.
    fn speed_period(&self, x: [f64; 5]) -> [f64; 5] {
        let mut y = [0.0; 7];
        y[2..].copy_from_slice(&x);
        let y = self.run_period(y, false);
        let mut out = [0.0; 5];
        out.copy_from_slice(&y[2..]);
        out
    }

    /// One slow period of the cascade: state `[theta, position integrator, omega, ...speed state]`.
    fn position_period(&self, x: [f64; 7]) -> [f64; 7] {
        self.run_period(x, true)
    }

    fn run_period(&self, mut x: [f64; 7], with_position: bool) -> [f64; 7] {
        // Slow loops, from the sample at the start of the period (reference 0).
        let omega_ref = match (&self.position, with_position) {
            (Some(p), true) => {
                let e = -x[0];
                if p.ki_per_s2 > 0.0 {
                    x[1] += p.ki_per_s2 * p.period_s * e;
                } else {
                    x[1] = 0.0; // no integral: not a mode of the loop
                }
                (p.k_per_s * e + x[1]) / self.theta_per_omega
            }
            _ => 0.0,
        };
        let e = omega_ref - x[2];
        x[3] += self.speed.ki * self.speed.period_s * e;
        let i_ref = (self.speed.kp * e + x[3]) / self.kt;
        // Base ticks: current loop and mechanics (sample, compute, then the plant advances).
        for _ in 0..self.ratio {
            let mut c = [x[4], x[5], x[6]];
            let i_now = c[0];
            self.axis.tick(&mut c, i_ref);
            let omega = x[2];
            x[2] = self.alpha * omega + self.beta * self.kt * i_now;
            x[0] += self.t_s * self.theta_per_omega * omega;
            x[4..7].copy_from_slice(&c);
        }
        x
    }
}

/// The matrix of a linear map on R^N, applied `times` times, built column by column.
fn lift<const N: usize>(f: impl Fn([f64; N]) -> [f64; N], times: usize) -> [[f64; N]; N] {
    let mut m = [[0.0; N]; N];
    for col in 0..N {
        let mut x = [0.0; N];
        x[col] = 1.0;
        for _ in 0..times {
            x = f(x);
        }
        for (row, v) in x.iter().enumerate() {
            m[row][col] = *v;
        }
    }
    m
}

fn frobenius<const N: usize>(m: &[[f64; N]; N]) -> f64 {
    libm::sqrt(m.iter().flatten().map(|v| v * v).sum::<f64>())
}

/// Spectral radius by Gelfand's formula `rho = lim ||M^(2^k)||^(1/2^k)`, with renormalisation at each
/// squaring so nothing under- or overflows.
fn spectral_radius<const N: usize>(m: &[[f64; N]; N]) -> f64 {
    let n0 = frobenius(m);
    if !n0.is_finite() {
        return f64::NAN;
    }
    if n0 == 0.0 {
        return 0.0;
    }
    let mut p = *m;
    p.iter_mut().flatten().for_each(|v| *v /= n0);
    let mut log_c = libm::log(n0);
    let mut pow = 1.0;
    for _ in 0..40 {
        let mut sq = [[0.0; N]; N];
        for (i, row) in sq.iter_mut().enumerate() {
            for (j, cell) in row.iter_mut().enumerate() {
                *cell = (0..N).map(|k| p[i][k] * p[k][j]).sum();
            }
        }
        let n = frobenius(&sq);
        if n == 0.0 {
            return 0.0;
        }
        sq.iter_mut().flatten().for_each(|v| *v /= n);
        p = sq;
        log_c = 2.0 * log_c + libm::log(n);
        pow *= 2.0;
    }
    libm::exp(log_c / pow)
}

/// The discrete model of the closed current loop (one axis), sample by sample, with the delay of the LET
/// exchange: the prediction a measured response is compared to.
///
/// Sample numbering: `step(r)` is called once per base tick with the reference the controller uses at that
/// tick, and returns the current the sensor sample of that tick shows (taken before the controller ran).
/// A reference changed at tick k0 therefore first shows in the sample of tick k0 + 2.
#[derive(Debug, Clone, Copy)]
pub struct CurrentLoopModel {
    axis: CurrentAxis,
    state: [f64; 3],
}

impl CurrentLoopModel {
    /// The q-axis model of the nominal R-Lq branch with the given gains, at rest at `i0_a` (the steady state
    /// of the loop at that current: integrator at `R i0`, previous command `R i0`).
    pub fn new_q(nominal: &NominalModel, gains: &CurrentGains, i0_a: f64) -> Self {
        Self::new(
            nominal.ra_ohm,
            nominal.lq_h,
            nominal.base_period_s(),
            &gains.q,
            i0_a,
        )
    }

    /// The model of an R-L branch with a PI, at rest at `i0_a`.
    pub fn new(r_ohm: f64, l_h: f64, period_s: f64, gains: &PiGains, i0_a: f64) -> Self {
        let axis = CurrentAxis::new(r_ohm, l_h, period_s, gains);
        let u0 = r_ohm * i0_a;
        Self {
            axis,
            state: [i0_a, u0, u0],
        }
    }

    /// One tick: returns the current of this tick's sample, then runs the PI on `i_ref_a` and the plant.
    pub fn step(&mut self, i_ref_a: f64) -> f64 {
        let i = self.state[0];
        self.axis.tick(&mut self.state, i_ref_a);
        i
    }
}

/// Predicted isq, sample by sample, for a step of isq_ref from `i0_a` to `i0_a + step_a` taken by the
/// controller at the tick of sample 0: element k is the isq of sample k (k = 0 and 1 still show `i0_a`:
/// one tick of transport, one of hold). Uses the nominal R and Lq, the q gains and the base period.
pub fn predict_current_step(
    nominal: &NominalModel,
    gains: &CurrentGains,
    i0_a: f64,
    step_a: f64,
    samples: usize,
) -> Vec<f64> {
    let mut m = CurrentLoopModel::new_q(nominal, gains, i0_a);
    (0..samples).map(|_| m.step(i0_a + step_a)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gains() -> Gains {
        design(&NominalModel::default(), &DesignTargets::default()).unwrap()
    }

    #[test]
    fn current_gains_are_parameters_md_formulas() {
        let g = gains();
        // Kp = L wc = 0.25e-3 * 2 pi 500 = pi / 4 = 0.785 V/A, Ki = R wc = 0.06 * 2 pi 500 = 188.5 V/(A s).
        assert!(
            (g.current.q.kp - std::f64::consts::FRAC_PI_4).abs() < 1e-5,
            "{}",
            g.current.q.kp
        );
        assert!(
            (g.current.q.ki - 188.4956).abs() < 1e-3,
            "{}",
            g.current.q.ki
        );
        assert_eq!(g.current.d, g.current.q);
        assert!((g.current.q.kp - 0.79).abs() < 0.01 && (g.current.q.ki - 188.0).abs() < 1.0);
        assert_eq!(g.current.q.period_s, 1e-4);
    }

    #[test]
    fn speed_gains_are_parameters_md_formulas() {
        let g = gains();
        let wn = 2.0 * PI * 40.0;
        assert!((g.speed.pi.kp - (2.0 * 0.7 * wn * 1.2e-3 - 2e-3)).abs() < 1e-12);
        assert!((g.speed.pi.kp - 0.42).abs() < 0.005, "{}", g.speed.pi.kp);
        assert!((g.speed.pi.ki - 75.8).abs() < 0.05, "{}", g.speed.pi.ki);
        assert_eq!(g.speed.pi.period_s, 1e-3);
    }

    #[test]
    fn position_gains() {
        let g = gains();
        assert_eq!(g.position.k_per_s, 25.0);
        assert!((g.position.ki_per_s2 - 62.5).abs() < 1e-12);
        assert_eq!(g.position.period_s, 1e-3);
    }

    #[test]
    fn gains_follow_the_nominal_model() {
        let n = NominalModel {
            lq_h: 0.5e-3,
            ra_ohm: 0.12,
            j_kg_m2: 2.4e-3,
            ..NominalModel::default()
        };
        let g = design(&n, &DesignTargets::default()).unwrap();
        assert!((g.current.q.kp - 2.0 * std::f64::consts::FRAC_PI_4).abs() < 1e-5);
        assert!((g.current.q.ki - 2.0 * 188.4956).abs() < 1e-3);
        assert!((g.current.d.kp - std::f64::consts::FRAC_PI_4).abs() < 1e-5);
        let wn = 2.0 * PI * 40.0;
        assert!((g.speed.pi.ki - wn * wn * 2.4e-3).abs() < 1e-9);
    }

    #[test]
    fn spectral_radius_of_known_matrices() {
        let m = [[0.5, 1.0], [0.0, 0.25]];
        assert!((spectral_radius(&m) - 0.5).abs() < 1e-6);
        // Rotation scaled by 0.9: complex pair of modulus 0.9.
        let (s, c) = libm::sincos(0.3);
        let m = [[0.9 * c, -0.9 * s], [0.9 * s, 0.9 * c]];
        assert!((spectral_radius(&m) - 0.9).abs() < 1e-6);
        let m = [[0.0, 1.0], [0.0, 0.0]];
        assert_eq!(spectral_radius(&m), 0.0);
        let m = [[1.1, 0.0], [0.0, 0.2]];
        assert!((spectral_radius(&m) - 1.1).abs() < 1e-6);
    }

    #[test]
    fn current_loop_spectral_radius_matches_the_characteristic_polynomial() {
        // The dominant pair of z^3 - (1+a) z^2 + (a + b K1) z - b Kp: compare with a polynomial root
        // search (evaluate |P(z)| on the complex pair the lifted model's radius gives).
        let n = NominalModel::default();
        let g = gains();
        let t = n.base_period_s();
        let a = libm::exp(-n.ra_ohm * t / n.lq_h);
        let b = (1.0 - a) / n.ra_ohm;
        let k1 = g.current.q.kp + g.current.q.ki * t;
        // Durand-Kerner on the monic cubic.
        let c = [-(1.0 + a), a + b * k1, -b * g.current.q.kp];
        let mut roots = [(1.0, 0.0), (0.4, 0.9), (-0.65, 0.72)]; // powers of 0.4 + 0.9i
        let eval = |z: (f64, f64)| {
            let mul = |x: (f64, f64), y: (f64, f64)| (x.0 * y.0 - x.1 * y.1, x.0 * y.1 + x.1 * y.0);
            let z2 = mul(z, z);
            let z3 = mul(z2, z);
            (
                z3.0 + c[0] * z2.0 + c[1] * z.0 + c[2],
                z3.1 + c[0] * z2.1 + c[1] * z.1,
            )
        };
        for _ in 0..500 {
            for i in 0..3 {
                let mut den = (1.0, 0.0);
                for j in 0..3 {
                    if i != j {
                        let d = (roots[i].0 - roots[j].0, roots[i].1 - roots[j].1);
                        den = (den.0 * d.0 - den.1 * d.1, den.0 * d.1 + den.1 * d.0);
                    }
                }
                let p = eval(roots[i]);
                let m2 = den.0 * den.0 + den.1 * den.1;
                let q = (
                    (p.0 * den.0 + p.1 * den.1) / m2,
                    (p.1 * den.0 - p.0 * den.1) / m2,
                );
                roots[i] = (roots[i].0 - q.0, roots[i].1 - q.1);
            }
        }
        let rho = roots
            .iter()
            .map(|r| libm::sqrt(r.0 * r.0 + r.1 * r.1))
            .fold(0.0, f64::max);
        assert!(
            (rho - g.current.spectral_radius).abs() < 1e-6,
            "{rho} vs {}",
            g.current.spectral_radius
        );
        assert!(rho < 1.0);
    }

    #[test]
    fn loops_are_stable_with_their_delays() {
        let g = gains();
        // Per period of each loop; the slowest modes are the cancelled R-L pole (L/R = 4.2 ms) for the
        // current loop and the position integral's pole (about -2.8 1/s) for the cascade.
        assert!(g.current.spectral_radius < 0.98, "{g:?}");
        assert!(g.speed.spectral_radius < 0.9, "{g:?}");
        let slow = libm::exp(-2.5 * 1e-3);
        assert!(g.position.spectral_radius < slow, "{g:?}");
    }

    #[test]
    fn a_too_fast_current_loop_is_refused() {
        // 3 kHz at a 10 kHz sampling with 1.5 periods of delay is unstable (K = b Kp > 1).
        let t = DesignTargets {
            current_bandwidth_hz: 3000.0,
            ..DesignTargets::default()
        };
        match design(&NominalModel::default(), &t) {
            Err(DesignError::Unstable { loop_name, .. }) => assert_eq!(loop_name, "current"),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn a_continuous_1khz_speed_design_with_the_one_tick_delay_is_refused() {
        // docs/PARAMETERS.md: a continuous design much faster than the 1 kHz loop allows fails with the delay.
        let t = DesignTargets {
            speed_natural_hz: 400.0,
            ..DesignTargets::default()
        };
        assert!(matches!(
            design(&NominalModel::default(), &t),
            Err(DesignError::Unstable {
                loop_name: "speed",
                ..
            })
        ));
    }

    #[test]
    fn bad_inputs_are_errors() {
        let n = NominalModel {
            slow_period_ns: 1_050_000,
            ..NominalModel::default()
        };
        assert!(matches!(
            design(&n, &DesignTargets::default()),
            Err(DesignError::PeriodRatio { .. })
        ));
        let t = DesignTargets {
            speed_damping: f64::NAN,
            ..DesignTargets::default()
        };
        assert_eq!(
            design(&NominalModel::default(), &t),
            Err(DesignError::BadTarget("speed_damping"))
        );
        let n = NominalModel {
            j_kg_m2: 0.0,
            ..NominalModel::default()
        };
        assert_eq!(
            design(&n, &DesignTargets::default()),
            Err(DesignError::BadNominal("j_kg_m2"))
        );
    }

    #[test]
    fn predicted_step_has_the_delay_and_the_documented_shape() {
        let n = NominalModel::default();
        let g = gains();
        let y = predict_current_step(&n, &g.current, 10.0, 20.0, 60);
        assert_eq!(y[0], 10.0);
        assert_eq!(y[1], 10.0);
        assert!(y[2] > 10.0);
        let unit: Vec<f64> = y.iter().map(|v| (v - 10.0) / 20.0).collect();
        let peak = unit.iter().cloned().fold(f64::MIN, f64::max);
        // docs/PARAMETERS.md: 2.5 % overshoot; 90 % between samples 4 and 5 (0.44 ms).
        assert!(peak > 1.015 && peak < 1.035, "{peak}");
        assert!(unit[4] < 0.9 && unit[5] > 0.9, "{:?}", &unit[..8]);
        assert!((unit[59] - 1.0).abs() < 2e-3);
    }
}
