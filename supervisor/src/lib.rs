//! The supervisor crate's library: everything the `eha` binary (`main.rs`, its command line) runs, so that
//! benches and tests can reach the same code: the real-time processes' supervision (`running`), the
//! in-process studies (`studies`), the run's records (`outputs`) and the tools (`tools`).

pub mod error;
pub mod machine;
pub mod outputs;
pub mod running;
pub mod studies;
pub mod tools;
