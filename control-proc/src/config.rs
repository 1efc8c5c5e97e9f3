//! The controller's configuration: design targets and the choices of structure, apart from the nominal
//! model (which describes the plant as the controller believes it to be).

use crate::current_loop::VoltageLimit;
use crate::gains::DesignTargets;
use crate::monitors::MonitorConfig;
use crate::nominal::NominalModel;
use crate::position_loop::PositionFeedback;

/// What the resolver angle in the sensor sample is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ResolverAngle {
    /// Electrical angle (a resolver with the machine's pole-pair count): used as is.
    #[default]
    Electrical,
    /// Mechanical angle: multiplied by the pole pairs.
    Mechanical,
}

/// Configuration of the controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerConfig {
    /// Closed-loop specifications the gains are placed for.
    pub targets: DesignTargets,
    /// The speed and position loops run on the ticks where `tick % ratio == slow_phase`, ratio = slow
    /// period / base period of the nominal model. Must be below the ratio.
    pub slow_phase: u32,
    /// The sensor the position loop closes on.
    pub position_feedback: PositionFeedback,
    /// Leakage feed-forward from the measured chamber pressures.
    pub leakage_feedforward: bool,
    pub resolver: ResolverAngle,
    /// How the voltage vector is brought into the circle.
    pub voltage_limit: VoltageLimit,
    /// Link terms on the currents predicted over the interval the command acts on, rather than on the
    /// measured ones (see [`crate::current_loop`]).
    pub predictive_decoupling: bool,
    /// Fraction of the linear range E / sqrt(2) the current loop may use, in (0, 1].
    pub modulation_fraction: f64,
    /// Advance of the inverse-Park angle in base periods of electrical rotation (1.5: one tick of LET
    /// transport plus half a tick of hold), in [0, 4].
    pub angle_advance_periods: f64,
    /// Divide the voltage by the hold's sinc(omega_e T / 2) (see [`crate::modulator`]).
    pub zoh_compensation: bool,
    /// Fraction of the voltage limit the steady-state torque envelope may use (the rest is the current
    /// loop's headroom for transients), in (0, 1]; see [`crate::current_loop::isq_voltage_envelope`].
    pub envelope_voltage_fraction: f64,
    pub monitors: MonitorConfig,
}

impl ControllerConfig {
    /// The default configuration, monitors' thresholds derived from `nominal`.
    pub fn for_nominal(nominal: &NominalModel) -> Self {
        Self {
            targets: DesignTargets::default(),
            slow_phase: 0,
            position_feedback: PositionFeedback::JackPosition,
            leakage_feedforward: true,
            resolver: ResolverAngle::Electrical,
            voltage_limit: VoltageLimit::Proportional,
            predictive_decoupling: true,
            modulation_fraction: 1.0,
            angle_advance_periods: 1.5,
            zoh_compensation: true,
            envelope_voltage_fraction: 0.95,
            monitors: MonitorConfig::for_nominal(nominal),
        }
    }

    /// Checks the fields that are not design targets; returns the name of the first bad one.
    pub fn validate(&self, rate_ratio: u32) -> Result<(), &'static str> {
        if self.slow_phase >= rate_ratio {
            return Err("slow_phase");
        }
        if !(self.modulation_fraction > 0.0 && self.modulation_fraction <= 1.0) {
            return Err("modulation_fraction");
        }
        if !(self.envelope_voltage_fraction > 0.0 && self.envelope_voltage_fraction <= 1.0) {
            return Err("envelope_voltage_fraction");
        }
        if !(self.angle_advance_periods >= 0.0 && self.angle_advance_periods <= 4.0) {
            return Err("angle_advance_periods");
        }
        let m = &self.monitors;
        let positive = [
            ("monitors.jack_rate_max_m_s", m.jack_rate_max_m_s),
            ("monitors.motor_accel_max_rad_s2", m.motor_accel_max_rad_s2),
            (
                "monitors.rotor_angle_tolerance_rad",
                m.rotor_angle_tolerance_rad,
            ),
            ("monitors.rotor_angle_window_s", m.rotor_angle_window_s),
            (
                "monitors.elevator_rate_max_rad_s",
                m.elevator_rate_max_rad_s,
            ),
            (
                "monitors.position_disagreement_max_rad",
                m.position_disagreement_max_rad,
            ),
            ("monitors.overcurrent_a", m.overcurrent_a),
            ("monitors.overspeed_rad_s", m.overspeed_rad_s),
        ];
        for (name, v) in positive {
            // NaN fails; +infinity is allowed and disables the check.
            if v.is_nan() || v <= 0.0 {
                return Err(name);
            }
        }
        if m.stale_ticks == 0 {
            return Err("monitors.stale_ticks");
        }
        Ok(())
    }
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self::for_nominal(&NominalModel::default())
    }
}
