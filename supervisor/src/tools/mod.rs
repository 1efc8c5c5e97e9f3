//! Tools: doctor, bench (loop and IPC), aero (and later soak, top).

pub mod aero;
pub mod bench;
pub mod bench_files;
pub mod bench_ipc;
pub mod doctor;
