//! The plant / load emulator of the EHA, organised as the seed paper draws it: one file per component, each a
//! pure `rates = f(state, inputs, params)` (PMSM, inverter, DC bus, pump, hydraulic block, jack, linkage,
//! elevator, aerodynamic load, atmosphere); a fixed-step integrator kept apart from the models; sensors and
//! plant faults; [`plant::Plant`] composes them and advances one tick at a time. The code knows nothing about
//! processes or clocks (docs/DESIGN.md section 6). Transcendental functions come from `libm` (docs/DESIGN.md section 2,
//! contract 4).

pub mod aero;
pub mod atmosphere;
pub mod dc_bus;
pub mod elevator;
pub mod faults;
pub mod hydraulic_block;
pub mod integrator;
pub mod inverter;
pub mod jack;
pub mod linkage;
pub mod park;
pub mod plant;
pub mod pmsm;
pub mod pump;
pub mod rng;
pub mod sensors;
pub mod short_circuit;
pub mod side;
pub mod smooth;
pub mod state;
pub mod trim;

pub use faults::{FaultError, PlantFault};
pub use plant::{BegunTick, Diagnostics, Inputs, Plant, PlantError};
pub use sensors::SensorSample;
pub use state::{ContinuousState, PlantState};
