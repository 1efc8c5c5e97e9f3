//! The plant's state: the continuous part the integrator advances, and the discrete part (chopper, bridge
//! trip, jam angle, faults, sensor memories, tick). Plain `Copy` data, so a run is reproducible from its bytes.

use crate::faults::FaultSet;
use crate::sensors::Sensors;

crate::state_vector! {
    /// Every integrated quantity of the plant, SI units.
    pub struct ContinuousState {
        /// PMSM d-axis current (power-invariant), A.
        pub isd_a,
        /// PMSM q-axis current (power-invariant), A.
        pub isq_a,
        /// Motor-pump shaft speed, rad/s (mechanical).
        pub omega_m_rad_s,
        /// Shaft angle, rad (mechanical; wrapped to [0, 2 pi) after each tick).
        pub theta_m_rad,
        /// DC-link capacitor voltage, V.
        pub v_dc_v,
        /// Chamber 1 pressure (gauge), Pa. Chamber 1 extends the jack.
        pub p1_pa,
        /// Chamber 2 pressure (gauge), Pa.
        pub p2_pa,
        /// Accumulator gas pressure, absolute, Pa.
        pub acc_gas_abs_pa,
        /// Accumulator gas volume, m3.
        pub acc_gas_volume_m3,
        /// Mode valve spool position, 1 = active, 0 = damping.
        pub mode_valve_position,
        /// Jack body (envelope) position on its anchorage, m.
        pub x_body_m,
        /// Jack body speed, m/s.
        pub v_body_m_s,
        /// Jack rod (piston) position, absolute, m.
        pub x_rod_m,
        /// Jack rod speed, m/s.
        pub v_rod_m_s,
        /// Elevator deflection, rad.
        pub theta_el_rad,
        /// Elevator rate, rad/s.
        pub omega_el_rad_s,
        /// Current of an inter-turn short's loop (the shorted turns of phase a and the contact), A; 0 with
        /// no such fault or when its loop is fast enough to be taken quasi-statically (`crate::pmsm`).
        pub i_f_a,
    }
}

impl ContinuousState {
    /// The jack position the sensor measures (rod relative to body), m.
    #[inline]
    pub fn x_jack_m(&self) -> f64 {
        self.x_rod_m - self.x_body_m
    }
}

/// The whole plant state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantState {
    pub x: ContinuousState,
    /// Brake chopper on (hysteresis state).
    pub chopper_on: bool,
    /// Bridge tripped by its shoot-through or overcurrent (desaturation) protection, latched until the fault
    /// is cleared.
    pub bridge_tripped: bool,
    /// Angle at which a jammed hinge seized, rad.
    pub theta_jam_rad: f64,
    /// Ticks run since construction.
    pub tick: u64,
    pub faults: FaultSet,
    pub sensors: Sensors,
}

impl PlantState {
    /// Every bit of the state as little-endian bytes (for the determinism check; allocates).
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out =
            Vec::with_capacity(8 * (ContinuousState::LEN + 8 + crate::faults::FAULT_KINDS));
        for v in self.x.to_array() {
            out.extend_from_slice(&v.to_le_bytes());
        }
        out.push(u8::from(self.chopper_on));
        out.push(u8::from(self.bridge_tripped));
        out.extend_from_slice(&self.theta_jam_rad.to_le_bytes());
        out.extend_from_slice(&self.tick.to_le_bytes());
        out.extend_from_slice(&self.faults.mask().to_le_bytes());
        for (_, m) in self.faults.iter() {
            out.extend_from_slice(&m.to_le_bytes());
        }
        for w in self.sensors.state_words() {
            out.extend_from_slice(&w.to_le_bytes());
        }
        out
    }
}
