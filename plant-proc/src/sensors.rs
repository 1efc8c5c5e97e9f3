//! The plant's sensors: jack position, motor speed, resolver angle, phase currents a and b, DC bus voltage,
//! chamber pressures, elevator angle (and the mode valve's position). Each reading is
//! `gain * truth + bias + fault bias + noise`, then quantised; sensor faults of the catalogue act on top
//! (bias, drift, stuck, noise, loss; resolver fault or angle offset; current offset or gain).
//!
//! Noise is Gaussian from one deterministic stream per channel ([`crate::rng::Gaussian`], seeded from
//! `sensors.seed`), drawn only when the channel's noise is non-zero, so enabling noise on one sensor never
//! shifts another's sequence. A lost reading is NaN and sets a status flag.

use crate::faults::{FaultSet, PlantFault};
use crate::rng::Gaussian;
use rt_core::contract::params::{SensorChannelParams, SensorParams};
use std::f64::consts::TAU;

/// Status flag: the bridge has tripped (shoot-through protection).
pub const FLAG_BRIDGE_TRIPPED: u32 = 1 << 0;
/// Status flag: the brake chopper is on.
pub const FLAG_CHOPPER_ON: u32 = 1 << 1;
/// Status flag: the jack position reading is lost.
pub const FLAG_POSITION_LOST: u32 = 1 << 2;
/// Status flag: the resolver readings are lost.
pub const FLAG_RESOLVER_LOST: u32 = 1 << 3;

/// One sample of every sensor, taken at a tick's release (the state at t_k).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SensorSample {
    /// Tick index of the sample.
    pub tick: u64,
    /// Jack position (rod relative to body), m, 0 at mid-stroke, positive extending.
    pub jack_position_m: f64,
    /// Motor shaft speed, rad/s (mechanical).
    pub motor_speed_rad_s: f64,
    /// Resolver angle of the shaft, rad (mechanical), in [0, 2 pi).
    pub rotor_angle_rad: f64,
    /// Phase-a current at the inverter output, A.
    pub phase_current_a_a: f64,
    /// Phase-b current at the inverter output, A.
    pub phase_current_b_a: f64,
    /// DC bus voltage, V.
    pub dc_bus_voltage_v: f64,
    /// Chamber 1 pressure (gauge), Pa.
    pub chamber1_pressure_pa: f64,
    /// Chamber 2 pressure (gauge), Pa.
    pub chamber2_pressure_pa: f64,
    /// Elevator angle (surface sensor), rad.
    pub elevator_angle_rad: f64,
    /// Mode valve spool position, 1 = active, 0 = damping.
    pub mode_valve_position: f64,
    /// Status flags (`FLAG_*`).
    pub flags: u32,
}

/// The true values the sensors look at.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SensorTruth {
    pub jack_position_m: f64,
    pub motor_speed_rad_s: f64,
    pub rotor_angle_rad: f64,
    pub phase_current_a_a: f64,
    pub phase_current_b_a: f64,
    pub dc_bus_voltage_v: f64,
    pub chamber1_pressure_pa: f64,
    pub chamber2_pressure_pa: f64,
    pub elevator_angle_rad: f64,
    pub mode_valve_position: f64,
}

const CHANNELS: usize = 9;

/// The sensors' own state: noise streams and what the faults remember.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensors {
    params: SensorParams,
    noise: [Gaussian; CHANNELS],
    /// Reading the stuck position sensor holds.
    stuck_position_m: f64,
    /// Time the drift fault started, s.
    drift_start_s: f64,
    last: SensorSample,
}

#[inline]
fn read(
    c: &SensorChannelParams,
    g: &mut Gaussian,
    truth: f64,
    extra_bias: f64,
    extra_noise_std: f64,
) -> f64 {
    let mut y = truth + c.bias + extra_bias;
    if c.noise_std > 0.0 {
        y += c.noise_std * g.normal();
    }
    if extra_noise_std > 0.0 {
        y += extra_noise_std * g.normal();
    }
    if c.quantum > 0.0 {
        y = c.quantum * libm::round(y / c.quantum);
    }
    y
}

impl Sensors {
    pub fn new(params: &SensorParams) -> Self {
        let mut noise = [Gaussian::new(params.seed, 0); CHANNELS];
        for (i, g) in noise.iter_mut().enumerate() {
            *g = Gaussian::new(params.seed, i as u64 + 1);
        }
        Sensors {
            params: *params,
            noise,
            stuck_position_m: 0.0,
            drift_start_s: 0.0,
            last: SensorSample::default(),
        }
    }

    /// Called when a sensor fault is injected at time `t_s`: a stuck sensor keeps its last reading, a drift
    /// starts from zero.
    pub fn on_inject(&mut self, fault: PlantFault, t_s: f64) {
        match fault {
            PlantFault::PositionSensorStuck => self.stuck_position_m = self.last.jack_position_m,
            PlantFault::PositionSensorDrift => self.drift_start_s = t_s,
            _ => {}
        }
    }

    /// The newest sample.
    pub fn last(&self) -> &SensorSample {
        &self.last
    }

    /// Takes a sample of `truth` at tick `tick`, time `t_s`, with the active `faults`; `flags` are the plant's
    /// status flags (bridge, chopper) to which the sensor flags are added.
    pub fn sample(
        &mut self,
        tick: u64,
        t_s: f64,
        truth: &SensorTruth,
        faults: &FaultSet,
        flags: u32,
    ) -> SensorSample {
        let p = self.params;
        let n = &mut self.noise;
        let mut flags = flags;

        let pos_bias = faults.get(PlantFault::PositionSensorBias).unwrap_or(0.0)
            + faults
                .get(PlantFault::PositionSensorDrift)
                .map_or(0.0, |rate| rate * (t_s - self.drift_start_s));
        let pos_noise = faults.get(PlantFault::PositionSensorNoise).unwrap_or(0.0);
        let mut jack = read(
            &p.jack_position,
            &mut n[0],
            truth.jack_position_m,
            pos_bias,
            pos_noise,
        );
        if faults.is_active(PlantFault::PositionSensorStuck) {
            jack = self.stuck_position_m;
        }
        if faults.is_active(PlantFault::PositionSensorLoss) {
            jack = f64::NAN;
            flags |= FLAG_POSITION_LOST;
        }

        let mut speed = read(&p.motor_speed, &mut n[1], truth.motor_speed_rad_s, 0.0, 0.0);
        let offset = faults.get(PlantFault::ResolverAngleOffset).unwrap_or(0.0);
        let mut angle = read(
            &p.rotor_angle,
            &mut n[2],
            truth.rotor_angle_rad,
            offset,
            0.0,
        );
        angle -= TAU * libm::floor(angle / TAU);
        if faults.is_active(PlantFault::ResolverFault) {
            speed = f64::NAN;
            angle = f64::NAN;
            flags |= FLAG_RESOLVER_LOST;
        }

        let gain = faults.get(PlantFault::CurrentSensorGain).unwrap_or(1.0);
        let ia_offset = faults.get(PlantFault::CurrentSensorOffset).unwrap_or(0.0);
        let ia = read(
            &p.phase_current,
            &mut n[3],
            gain * truth.phase_current_a_a,
            ia_offset,
            0.0,
        );
        let ib = read(
            &p.phase_current,
            &mut n[4],
            truth.phase_current_b_a,
            0.0,
            0.0,
        );
        let vdc = read(
            &p.dc_bus_voltage,
            &mut n[5],
            truth.dc_bus_voltage_v,
            0.0,
            0.0,
        );
        let p1 = read(
            &p.chamber_pressure,
            &mut n[6],
            truth.chamber1_pressure_pa,
            0.0,
            0.0,
        );
        let p2 = read(
            &p.chamber_pressure,
            &mut n[7],
            truth.chamber2_pressure_pa,
            0.0,
            0.0,
        );
        let el = read(
            &p.elevator_angle,
            &mut n[8],
            truth.elevator_angle_rad,
            0.0,
            0.0,
        );

        self.last = SensorSample {
            tick,
            jack_position_m: jack,
            motor_speed_rad_s: speed,
            rotor_angle_rad: angle,
            phase_current_a_a: ia,
            phase_current_b_a: ib,
            dc_bus_voltage_v: vdc,
            chamber1_pressure_pa: p1,
            chamber2_pressure_pa: p2,
            elevator_angle_rad: el,
            mode_valve_position: truth.mode_valve_position,
            flags,
        };
        self.last
    }

    /// The noise generators' and fault memories' bits, for the determinism check.
    pub fn state_words(&self) -> [u64; 3] {
        let mut h = 0u64;
        for g in &self.noise {
            let mut c = *g;
            h = h.rotate_left(7) ^ c.next_u64();
        }
        [
            h,
            self.stuck_position_m.to_bits(),
            self.drift_start_s.to_bits(),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rt_core::contract::params::EhaParams;

    fn truth() -> SensorTruth {
        SensorTruth {
            jack_position_m: 0.01,
            motor_speed_rad_s: 100.0,
            rotor_angle_rad: 1.0,
            phase_current_a_a: 10.0,
            phase_current_b_a: -5.0,
            dc_bus_voltage_v: 270.0,
            chamber1_pressure_pa: 50e5,
            chamber2_pressure_pa: 10e5,
            elevator_angle_rad: 0.2,
            mode_valve_position: 1.0,
        }
    }

    #[test]
    fn clean_sensors_read_the_truth() {
        let mut s = Sensors::new(&EhaParams::nominal().sensors);
        let y = s.sample(3, 0.0, &truth(), &FaultSet::default(), 0);
        assert_eq!(y.tick, 3);
        assert_eq!(y.jack_position_m, 0.01);
        assert_eq!(y.phase_current_a_a, 10.0);
        assert_eq!(y.flags, 0);
    }

    #[test]
    fn bias_quantisation_and_noise() {
        let mut p = EhaParams::nominal().sensors;
        p.jack_position = SensorChannelParams {
            noise_std: 0.0,
            quantum: 1e-3,
            bias: 2e-4,
        };
        p.motor_speed.noise_std = 1.0;
        let mut s = Sensors::new(&p);
        let y = s.sample(0, 0.0, &truth(), &FaultSet::default(), 0);
        assert!((y.jack_position_m - 0.010).abs() < 1e-15);
        assert_ne!(y.motor_speed_rad_s, 100.0);
        let mut t = Sensors::new(&p);
        assert_eq!(t.sample(0, 0.0, &truth(), &FaultSet::default(), 0), y);
    }

    #[test]
    fn sensor_faults_act() {
        let mut s = Sensors::new(&EhaParams::nominal().sensors);
        let mut f = FaultSet::default();
        s.sample(0, 0.0, &truth(), &f, 0);
        f.insert(PlantFault::PositionSensorStuck, 1.0).unwrap();
        s.on_inject(PlantFault::PositionSensorStuck, 0.0);
        let mut tr = truth();
        tr.jack_position_m = 0.05;
        assert_eq!(s.sample(1, 0.1, &tr, &f, 0).jack_position_m, 0.01);
        f.remove(PlantFault::PositionSensorStuck);
        f.insert(PlantFault::PositionSensorDrift, 1e-3).unwrap();
        s.on_inject(PlantFault::PositionSensorDrift, 1.0);
        assert!((s.sample(2, 3.0, &tr, &f, 0).jack_position_m - 0.052).abs() < 1e-15);
        f.insert(PlantFault::PositionSensorLoss, 1.0).unwrap();
        f.insert(PlantFault::ResolverFault, 1.0).unwrap();
        f.insert(PlantFault::CurrentSensorGain, 1.5).unwrap();
        f.insert(PlantFault::CurrentSensorOffset, 2.0).unwrap();
        let y = s.sample(3, 3.0, &tr, &f, 0);
        assert!(
            y.jack_position_m.is_nan()
                && y.rotor_angle_rad.is_nan()
                && y.motor_speed_rad_s.is_nan()
        );
        assert_eq!(y.flags, FLAG_POSITION_LOST | FLAG_RESOLVER_LOST);
        assert_eq!(y.phase_current_a_a, 17.0);
        assert_eq!(y.phase_current_b_a, -5.0);
        let mut f = FaultSet::default();
        f.insert(PlantFault::ResolverAngleOffset, 6.0).unwrap();
        let y = s.sample(4, 3.0, &tr, &f, 0);
        assert!((y.rotor_angle_rad - (7.0 - TAU)).abs() < 1e-12);
    }
}
