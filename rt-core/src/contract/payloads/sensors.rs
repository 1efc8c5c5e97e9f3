//! The sensor sample `eha::SensorsV1` (plant -> controller, 10 kHz) and the bits of its `status_flags`.

use iceoryx2::prelude::ZeroCopySend;

use super::Ticked;

/// Bits of [`SensorsV1::status_flags`]. Bits 0-7 come from the plant's model and sensors (the same values as
/// `plant-proc`'s `sensors::FLAG_*`), bits 8 and up from the plant process. Unknown bits are reserved (0).
pub mod plant_flags {
    /// The inverter bridge has tripped (shoot-through protection).
    pub const BRIDGE_TRIPPED: u32 = 1 << 0;
    /// The DC bus brake chopper is conducting.
    pub const CHOPPER_ON: u32 = 1 << 1;
    /// The jack position reading is lost (`x_jack_m` is NaN).
    pub const POSITION_LOST: u32 = 1 << 2;
    /// The resolver reading is lost (`theta_resolver_rad`, and the speed derived from it, NaN).
    pub const RESOLVER_LOST: u32 = 1 << 3;
    /// The plant's command watchdog has tripped (N consecutive late commands, docs/DESIGN.md section 4).
    pub const WATCHDOG_TRIPPED: u32 = 1 << 8;
    /// The plant is in the safe state (mode valve de-energised, inverter off), whatever the cause.
    pub const SAFE_STATE: u32 = 1 << 9;
    /// At least one plant fault of the scenario is active at this tick.
    pub const FAULT_INJECTED: u32 = 1 << 10;
    /// The plant sees the supervisor's interlock latched.
    pub const INTERLOCK_LATCHED: u32 = 1 << 11;
    /// The command due for the interval that ends at this tick was late: the plant held an older one.
    pub const COMMAND_LATE: u32 = 1 << 12;
    /// The plant woke a period or more late before this tick (a host stall; its policy was applied).
    pub const STALLED: u32 = 1 << 13;
    /// The watchdog is armed (the plant has received its first command).
    pub const WATCHDOG_ARMED: u32 = 1 << 14;
}

payload! {
    /// `eha/<run>/sensors`, plant -> controller, 10 kHz: the sensor sample y_k, the state at t_k, tagged k and
    /// published at the release of tick k (docs/DESIGN.md section 2). Carries the scenario's set point and flight
    /// condition at t_k so that the controller needs no scenario of its own. Readings are as the plant's
    /// sensor model produces them (gain, bias, noise, quantisation, faults): a lost reading is NaN.
    #[derive(Default)]
    type_name = "eha::SensorsV1";
    pub struct SensorsV1 {
        /// Logical tick k of the sample.
        pub tick: u64,
        /// Release time of tick k as the plant scheduled it (anchor + k T, after any re-anchor), CLOCK_MONOTONIC
        /// ns. The controller derives its own release from it (`release_ns + T + phase` for tick k+1).
        pub release_ns: u64,
        /// When the plant wrote the sample, just before publishing it, CLOCK_MONOTONIC ns.
        pub publish_ns: u64,
        /// Jack position sensor, m: rod relative to body, 0 at mid-stroke, positive extending.
        pub x_jack_m: f64,
        /// Motor (and pump) shaft speed sensor, rad/s, mechanical.
        pub omega_motor_rad_s: f64,
        /// Resolver angle, rad: the MECHANICAL shaft angle, wrapped into [0, 2 pi). The controller multiplies
        /// by the machine's pole pairs for the electrical angle of its Park transform.
        pub theta_resolver_rad: f64,
        /// Phase-a current at the inverter output, A (phase c = -a - b).
        pub i_a_a: f64,
        /// Phase-b current at the inverter output, A.
        pub i_b_a: f64,
        /// DC bus voltage, V.
        pub v_bus_v: f64,
        /// Chamber 1 pressure (the chamber that extends the jack), Pa gauge.
        pub p1_pa: f64,
        /// Chamber 2 pressure, Pa gauge.
        pub p2_pa: f64,
        /// Elevator (control surface) angle sensor, rad, positive trailing edge down.
        pub elevator_angle_rad: f64,
        /// Mode valve spool position sensor: 1 = active (energised, pump to chambers), 0 = damping (the
        /// fail-safe, chambers joined through the damping orifice); in between while the spool travels.
        pub mode_valve_position: f64,
        /// Elevator angle set point of the scenario at t_k, rad (what the controller should track).
        pub elevator_ref_rad: f64,
        /// Altitude of the scenario's flight condition at t_k, m (sets the air density of the aero load).
        pub altitude_m: f64,
        /// True airspeed of the scenario's flight condition at t_k, m/s.
        pub airspeed_m_s: f64,
        /// Status bits, [`plant_flags`].
        pub status_flags: u32,
        /// Reserved, written 0 (fills the struct to a multiple of 8 bytes).
        pub reserved: u32,
    }
}

impl Ticked for SensorsV1 {
    fn tick(&self) -> u64 {
        self.tick
    }
}

const _: () = assert!(core::mem::size_of::<SensorsV1>() == 136);
const _: () = assert!(core::mem::align_of::<SensorsV1>() == 8);
