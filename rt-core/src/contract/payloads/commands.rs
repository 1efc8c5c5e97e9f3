//! The command `eha::CommandsV2` (controller -> plant, 10 kHz), the bits of its `flags` and its fail-safe
//! boolean readers.

use iceoryx2::prelude::ZeroCopySend;

use super::Ticked;

/// Bits of [`CommandsV2::flags`]. Unknown bits are reserved (0).
pub mod command_flags {
    /// The controller is in its safe state (drive disabled, mode valve to damping) after a fault it latched.
    pub const SAFE_STATE: u32 = 1 << 0;
    /// The controller skipped one or more samples just before this one (it answers the newest).
    pub const SKIPPED_BEFORE: u32 = 1 << 1;
    /// The controller sees the supervisor's interlock latched.
    pub const INTERLOCK_LATCHED: u32 = 1 << 2;
    /// This tick ran the 1 kHz speed and position loops (every 10th base tick).
    pub const OUTER_LOOPS_RAN: u32 = 1 << 3;
}

payload! {
    /// `eha/<run>/commands`, controller -> plant, 10 kHz: the command u_k answering sample y_k, which the plant
    /// applies for the whole interval [t_{k+1}, t_{k+2}) (one period of transport delay, docs/DESIGN.md section 2).
    /// Besides the inverter's switching functions and the mode valve, it carries the controller's set points and
    /// internals so that the plant's record holds them.
    #[derive(Default)]
    type_name = "eha::CommandsV2";
    pub struct CommandsV2 {
        /// Tick k of the sensor sample this command answers.
        pub tick: u64,
        /// When the controller wrote the command, just before publishing it, CLOCK_MONOTONIC ns: the end of its
        /// compute.
        pub publish_ns: u64,
        /// When the controller started computing it (it had y_k), CLOCK_MONOTONIC ns. With `publish_ns` the
        /// plant sees whether the controller was executing when the plant should have woken: a plant stall
        /// that overlaps it is the controller's overrun, not a host stall (docs/DESIGN.md section 2).
        pub compute_start_ns: u64,
        /// Switching function (duty cycle) of inverter leg a, in [0, 1].
        pub ka: f64,
        /// Switching function of leg b, in [0, 1].
        pub kb: f64,
        /// Switching function of leg c, in [0, 1].
        pub kc: f64,
        /// Elevator angle set point in use, rad.
        pub theta_ref_rad: f64,
        /// Jack position set point (the angle set point through the linkage kinematics), m.
        pub x_jack_ref_m: f64,
        /// The angle the position loop closes on (from the sensor it uses), rad.
        pub theta_controlled_rad: f64,
        /// Motor speed set point from the position loop, rad/s, mechanical.
        pub omega_ref_rad_s: f64,
        /// Electromagnetic torque set point from the speed loop, N m.
        pub cem_ref_nm: f64,
        /// d-axis current set point, A.
        pub isd_ref_a: f64,
        /// q-axis current set point, A.
        pub isq_ref_a: f64,
        /// Measured d-axis current (Park of the measured phase currents at the measured angle), A.
        pub isd_a: f64,
        /// Measured q-axis current, A.
        pub isq_a: f64,
        /// d-axis voltage command after decoupling and limit, V.
        pub vsd_v: f64,
        /// q-axis voltage command after decoupling and limit, V.
        pub vsq_v: f64,
        /// Mode valve command: 1 = active (energise); any other value = damping (de-energised, the fail-safe).
        pub mode_valve_cmd: u32,
        /// Inverter enable: 1 = switching; any other value = inverter off, motor free-wheeling (the fail-safe).
        pub drive_enable: u32,
        /// The controller's latched fault, 0 = none (control-proc's `FaultCode` discriminant).
        pub fault_code: u32,
        /// Status bits, [`command_flags`].
        pub flags: u32,
    }
}

impl CommandsV2 {
    /// True only for the exact value 1: any other value means damping, the fail-safe.
    pub fn mode_valve_active(&self) -> bool {
        self.mode_valve_cmd == 1
    }
    /// True only for the exact value 1: any other value means inverter off, the fail-safe.
    pub fn drive_enabled(&self) -> bool {
        self.drive_enable == 1
    }
}

impl Ticked for CommandsV2 {
    fn tick(&self) -> u64 {
        self.tick
    }
}

const _: () = assert!(core::mem::size_of::<CommandsV2>() == 152);
const _: () = assert!(core::mem::align_of::<CommandsV2>() == 8);
