//! Tools: `eha doctor` (is this machine fit for real-time work), `eha bench` (the latency suite: loop, IPC,
//! end to end, under background load; cyclictest as a reference), `eha aero` (the hinge torque) and
//! `eha top` (the live view of a running `eha run`).

pub mod aero;
pub mod bench;
pub mod bench_cyclictest;
pub mod bench_e2e;
pub mod bench_files;
pub mod bench_ipc;
pub mod doctor;
pub mod load;
pub mod top;
