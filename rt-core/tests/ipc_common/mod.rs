//! Helpers shared by the `ipc_*` tests: a run id per test, payloads with every byte set, bounded waits.

#![allow(dead_code)]

use rt_core::contract::channels::RunId;
use rt_core::contract::payloads::Payload;
use rt_core::ipc::wait::{wait_with, WaitPolicy};
use rt_core::ipc::{IpcError, Subscriber};

/// A run id unique to this test and process, so the tests run in parallel without seeing each other.
pub fn run_id(test: &str) -> RunId {
    RunId::unique(&format!("t-{test}"))
}

/// A payload whose every byte is `(i * 7 + seed) mod 251`: a round trip that loses or moves any byte shows.
pub fn patterned<T: Payload>(seed: u8) -> T {
    let mut v = T::default();
    // SAFETY: every payload is `repr(C)` plain data of u32/u64/f64 without padding (asserted by the
    // payloads' unit tests), so any byte pattern is a valid value and every byte is initialised.
    unsafe {
        let p = &mut v as *mut T as *mut u8;
        for i in 0..std::mem::size_of::<T>() {
            *p.add(i) = ((i * 7 + seed as usize) % 251) as u8;
        }
    }
    v
}

/// The bytes of a payload, for exact comparison (NaN-safe).
pub fn bytes<T: Payload>(v: &T) -> Vec<u8> {
    // SAFETY: as above, every byte of a payload is initialised.
    unsafe {
        std::slice::from_raw_parts(v as *const T as *const u8, std::mem::size_of::<T>()).to_vec()
    }
}

/// Waits for at most 10 s for one sample.
pub fn receive_within_10s<T: Payload>(sub: &mut Subscriber<T>) -> Result<Option<T>, IpcError> {
    let mut err = None;
    let (v, _) = wait_with(
        &WaitPolicy::spin_then_sleep(0, 100_000, 10_000_000_000),
        || match sub.receive() {
            Ok(v) => v,
            Err(e) => {
                err = Some(e);
                Some(T::default())
            }
        },
    );
    match err {
        Some(e) => Err(e),
        None => Ok(v),
    }
}

pub const TEN_S_NS: u64 = 10_000_000_000;
