//! The EHA controller: the seed paper's cascade (position -> speed -> dq currents), designed by pole
//! placement from the controller's own nominal model, with SVPWM and sensor monitors.
//!
//! - [`nominal`]: the controller's nominal model of the plant (docs/PARAMETERS.md defaults);
//! - [`transforms`]: power-invariant Clarke / Park;
//! - [`gains`]: the pole-placement designs, their discrete checks with the LET delays, and the discrete
//!   model of the current loop the measured response is compared against;
//! - [`current_loop`], [`speed_loop`], [`position_loop`]: the three loops;
//! - [`modulator`], [`svpwm`]: angle-advanced inverse Park and min-max SVPWM;
//! - [`monitors`]: plausibility, staleness, overcurrent, overspeed -> latched fault codes, policy as data;
//! - [`controller`]: the 10 kHz tick; [`signals`]: its input and output; [`config`]: its configuration.
//!
//! Transcendental functions come from `libm` (bit-reproducible across machines, docs/DESIGN.md section 2).

pub mod config;
pub mod controller;
pub mod current_loop;
pub mod gains;
pub mod modulator;
pub mod monitors;
pub mod nominal;
pub mod position_loop;
pub mod side;
pub mod signals;
pub mod speed_loop;
pub mod svpwm;
pub mod transforms;

pub use config::{ControllerConfig, ResolverAngle};
pub use controller::{Controller, ControllerError, OperatingPoint};
pub use current_loop::VoltageLimit;
pub use gains::{predict_current_step, CurrentLoopModel, DesignTargets, Gains};
pub use monitors::{Decision, FaultCode, MonitorConfig, Policy};
pub use nominal::NominalModel;
pub use position_loop::PositionFeedback;
pub use signals::{CommandOutput, SensorInput};
