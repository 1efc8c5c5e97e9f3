//! Tools: doctor, bench, aero (and later soak, top).

pub mod aero;
pub mod bench;
pub mod doctor;
