//! A small plant for the controller's closed-loop tests, written independently of the controller's code
//! (its own Park transform, its own inverter equation): PMSM in dq (paper eq. 1-4) fed from the inverter's
//! switching functions, the motor-pump inertia, a lumped oil column (differential pressure), the surface
//! on the lever with its hinge friction, the aerodynamic hinge torque of docs/PARAMETERS.md (paper eq. 19).
//! RK4 with 20 substeps per 100 us tick. The LET exchange is modelled by the caller: the command computed
//! from sample k is applied over [t_{k+1}, t_{k+2}).
#![allow(dead_code)]

use control_proc::{CommandOutput, OperatingPoint, SensorInput};
use std::f64::consts::PI;

pub const DEG: f64 = PI / 180.0;

#[derive(Debug, Clone, Copy)]
pub struct PlantParams {
    pub r: f64,
    pub l: f64,
    pub km: f64,
    pub p: f64,
    pub j: f64,
    pub b: f64,
    pub coulomb: f64,
    pub e_bus: f64,
    pub d_m3_rev: f64,
    pub area: f64,
    pub arm: f64,
    pub theta_n: f64,
    pub leak: f64,
    pub c_hyd: f64,
    pub i_surface: f64,
    pub b_surface: f64,
    pub p_low: f64,
    /// Dynamic pressure 0.5 rho V^2, Pa.
    pub q_dyn: f64,
    pub span: f64,
    pub chord: f64,
    pub damping_orifice: f64,
    pub period: f64,
    pub substeps: usize,
}

impl Default for PlantParams {
    fn default() -> Self {
        let area = PI / 4.0 * (0.1f64 * 0.1 - 0.05 * 0.05);
        let v_chamber = 0.12e-3 + area * 0.070;
        // Paper case: 5000 m, 500 km/h; rho = 1.225 (20000 - Z) / (20000 + Z).
        let rho = 1.225 * (20000.0 - 5000.0) / (20000.0 + 5000.0);
        let v = 500.0 / 3.6;
        Self {
            r: 0.06,
            l: 0.25e-3,
            km: 35.8e-3,
            p: 4.0,
            j: 1.2e-3,
            b: 2e-3,
            coulomb: 0.3,
            e_bus: 270.0,
            d_m3_rev: 4.8e-6,
            area,
            arm: 0.154,
            theta_n: 8.75 * DEG,
            leak: 1.45e-12,
            // Two chambers of volume V in series for the differential pressure: V / (2 beta).
            c_hyd: v_chamber / (2.0 * 700e6),
            i_surface: 8.8,
            // Hinge viscous friction plus the transmission damper seen at the hinge (c r^2).
            b_surface: 100.0 + 3.9e3 * 0.154 * 0.154,
            p_low: 10e5,
            q_dyn: 0.5 * rho * v * v,
            span: 5.0,
            chord: 0.8,
            damping_orifice: 1.16e-11,
            period: 1e-4,
            substeps: 20,
        }
    }
}

impl PlantParams {
    /// Hinge torque magnitude with the sign of theta (docs/PARAMETERS.md, paper eq. 19), N m.
    pub fn hinge_torque(&self, theta: f64) -> f64 {
        let s = self.span * self.chord;
        let lambda = self.span * self.span / s;
        let cz = 2.0 * PI * theta * lambda / (2.0 + lambda);
        let cx = cz * cz / (PI * lambda);
        let c = 0.25 * self.chord * self.q_dyn * s * libm::sqrt(cz * cz + cx * cx);
        if theta >= 0.0 {
            c
        } else {
            -c
        }
    }

    pub fn r_eff(&self, theta: f64) -> f64 {
        self.arm * libm::cos(theta - self.theta_n)
    }

    /// Jack velocity per motor speed, (m/s)/(rad/s).
    pub fn m_per_rad(&self) -> f64 {
        self.d_m3_rev / (2.0 * PI * self.area)
    }
}

/// State: id, iq (A), omega (rad/s), theta_m (rad), theta surface (rad), its rate, differential pressure.
#[derive(Debug, Clone, Copy)]
pub struct Plant {
    pub prm: PlantParams,
    pub id: f64,
    pub iq: f64,
    pub omega: f64,
    pub theta_m: f64,
    pub theta_s: f64,
    pub theta_s_dot: f64,
    pub dp: f64,
    pub valve_active: bool,
    /// Last electromagnetic torque, N m.
    pub cem: f64,
}

fn park(alpha: f64, beta: f64, th: f64) -> (f64, f64) {
    let (s, c) = (libm::sin(th), libm::cos(th));
    (alpha * c + beta * s, -alpha * s + beta * c)
}

impl Plant {
    /// The plant trimmed at `theta` (rad): holding pressure, leakage made up by the pump, motor torque.
    pub fn trimmed(prm: PlantParams, theta: f64) -> Self {
        let dp = prm.hinge_torque(theta) / (prm.area * prm.r_eff(theta));
        let omega = prm.leak * dp / (prm.area * prm.m_per_rad());
        let t_pump = dp * prm.d_m3_rev / (2.0 * PI);
        let cem = t_pump + prm.b * omega + prm.coulomb * libm::tanh(omega / 0.5);
        let iq = cem / (prm.p * prm.km);
        Self {
            prm,
            id: 0.0,
            iq,
            omega,
            theta_m: 0.0,
            theta_s: theta,
            theta_s_dot: 0.0,
            dp,
            valve_active: true,
            cem,
        }
    }

    pub fn operating_point(&self) -> OperatingPoint {
        let s = self.sample(0, self.theta_s);
        OperatingPoint {
            x_jack_m: s.x_jack_m,
            elevator_angle_rad: s.elevator_angle_rad,
            isq_a: self.iq,
            omega_motor_rad_s: self.omega,
            p1_pa: s.p1_pa,
            p2_pa: s.p2_pa,
        }
    }

    pub fn x_jack(&self) -> f64 {
        self.prm.arm * libm::sin(self.theta_s - self.prm.theta_n)
    }

    /// The sensor sample of tick `tick`, with the set point.
    pub fn sample(&self, tick: u64, setpoint_rad: f64) -> SensorInput {
        let th_e = self.prm.p * self.theta_m;
        // Inverse Park then inverse power-invariant Clarke.
        let (s, c) = (libm::sin(th_e), libm::cos(th_e));
        let alpha = self.id * c - self.iq * s;
        let beta = self.id * s + self.iq * c;
        let k = libm::sqrt(2.0 / 3.0);
        let ia = k * alpha;
        let ib = k * (-0.5 * alpha + libm::sqrt(3.0) / 2.0 * beta);
        SensorInput {
            tick,
            x_jack_m: self.x_jack(),
            omega_motor_rad_s: self.omega,
            rotor_angle_rad: th_e - 2.0 * PI * libm::floor(th_e / (2.0 * PI)),
            i_a_a: ia,
            i_b_a: ib,
            e_bus_v: self.prm.e_bus,
            p1_pa: self.prm.p_low + self.dp.max(0.0),
            p2_pa: self.prm.p_low + (-self.dp).max(0.0),
            elevator_angle_rad: self.theta_s,
            mode_valve_active: self.valve_active,
            mode_valve_position: if self.valve_active { 1.0 } else { 0.0 },
            status_flags: 0,
            setpoint_elevator_rad: setpoint_rad,
        }
    }

    /// Advances one tick applying `u` (held over the whole tick).
    pub fn advance(&mut self, u: &CommandOutput) {
        let prm = self.prm;
        self.valve_active = u.mode_valve_active;
        // Inverter equation (paper eq. 5) then power-invariant Clarke.
        let e3 = prm.e_bus / 3.0;
        let van = e3 * (2.0 * u.ka - u.kb - u.kc);
        let vbn = e3 * (-u.ka + 2.0 * u.kb - u.kc);
        let vcn = e3 * (-u.ka - u.kb + 2.0 * u.kc);
        let k = libm::sqrt(2.0 / 3.0);
        let v_alpha = k * (van - 0.5 * vbn - 0.5 * vcn);
        let v_beta = k * (libm::sqrt(3.0) / 2.0) * (vbn - vcn);
        let drive = u.drive_enable;
        let h = prm.period / prm.substeps as f64;
        for _ in 0..prm.substeps {
            let x0 = self.state();
            let f = |x: &[f64; 7]| self.rates(x, v_alpha, v_beta, drive);
            let k1 = f(&x0);
            let k2 = f(&add(&x0, &k1, h / 2.0));
            let k3 = f(&add(&x0, &k2, h / 2.0));
            let k4 = f(&add(&x0, &k3, h));
            let mut x = x0;
            for i in 0..7 {
                x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
            self.set_state(&x);
        }
        if !drive {
            self.id = 0.0;
            self.iq = 0.0;
        }
        self.cem = prm.p * prm.km * self.iq;
    }

    fn state(&self) -> [f64; 7] {
        [
            self.id,
            self.iq,
            self.omega,
            self.theta_m,
            self.theta_s,
            self.theta_s_dot,
            self.dp,
        ]
    }

    fn set_state(&mut self, x: &[f64; 7]) {
        self.id = x[0];
        self.iq = x[1];
        self.omega = x[2];
        self.theta_m = x[3];
        self.theta_s = x[4];
        self.theta_s_dot = x[5];
        self.dp = x[6];
    }

    fn rates(&self, x: &[f64; 7], v_alpha: f64, v_beta: f64, drive: bool) -> [f64; 7] {
        let prm = &self.prm;
        let [id, iq, w, th_m, th_s, th_s_dot, dp] = *x;
        let we = prm.p * w;
        let (did, diq) = if drive {
            let (vd, vq) = park(v_alpha, v_beta, prm.p * th_m);
            // Paper eq. 1-2 (Ld = Lq = L).
            (
                (vd - prm.r * id + we * prm.l * iq) / prm.l,
                (vq - prm.r * iq - we * prm.l * id - prm.p * prm.km * w) / prm.l,
            )
        } else {
            (0.0, 0.0)
        };
        let cem = if drive { prm.p * prm.km * iq } else { 0.0 };
        let t_pump = dp * prm.d_m3_rev / (2.0 * PI);
        let dw = (cem - t_pump - prm.b * w - prm.coulomb * libm::tanh(w / 0.5)) / prm.j;
        let r_eff = prm.r_eff(th_s);
        let xdot = r_eff * th_s_dot;
        let q_pump = if self.valve_active {
            prm.d_m3_rev * w / (2.0 * PI)
        } else {
            0.0
        };
        let bypass = if self.valve_active {
            0.0
        } else {
            prm.damping_orifice * dp
        };
        let ddp = (q_pump - prm.area * xdot - prm.leak * dp - bypass) / prm.c_hyd;
        let th_s_ddot = (dp * prm.area * r_eff - prm.hinge_torque(th_s) - prm.b_surface * th_s_dot)
            / prm.i_surface;
        [did, diq, dw, w, th_s_dot, th_s_ddot, ddp]
    }
}

fn add(x: &[f64; 7], k: &[f64; 7], h: f64) -> [f64; 7] {
    let mut y = *x;
    for i in 0..7 {
        y[i] += h * k[i];
    }
    y
}

/// One recorded tick.
#[derive(Debug, Clone, Copy)]
pub struct Row {
    pub tick: u64,
    pub setpoint: f64,
    pub theta_s: f64,
    pub theta_jack: f64,
    pub omega: f64,
    pub out: CommandOutput,
    pub iq: f64,
    pub id: f64,
}
