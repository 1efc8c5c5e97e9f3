//! Tools: doctor, bench (suite: loop, IPC, end to end; background load), aero (and later soak, top).

pub mod aero;
pub mod bench;
pub mod bench_cyclictest;
pub mod bench_e2e;
pub mod bench_files;
pub mod bench_ipc;
pub mod doctor;
pub mod doctor_host;
pub mod load;
pub mod top;
