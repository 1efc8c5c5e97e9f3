//! The PM QoS request of a real-time process: `/dev/cpu_dma_latency` held at 0 us while the guard lives.
//!
//! An idle CPU enters an idle state whose exit latency delays the next wake-up; the kernel's CPU latency QoS
//! (`/dev/cpu_dma_latency`) bounds that exit latency for the whole machine. [`PmQos::acquire`] opens the file
//! for writing, writes a native-endian 32-bit zero (4 bytes, as cyclictest does by default) and keeps the file
//! open: the request lasts while the file is open and the kernel drops it when the file is closed (the guard
//! dropped, or the process dead, however it died). The value in effect is read back from the same file: the
//! kernel returns the machine-wide effective value (the lowest of every open request) as 4 binary bytes; text
//! (hex, as the kernel accepts for writes, or decimal) is read too, defensively.
//!
//! What it costs: with the limit at 0 no CPU may enter an idle state with any exit latency, so idle CPUs poll
//! instead of halting: more power drawn, and no core ever really idles for as long as a run or bench holds
//! it (the limit is machine-wide, not per CPU). What it buys, measured on the project's 2-core VM: a bare 10 kHz loop's wake-up median from 33 to 19 us, p99 from 87-123 to 44-46
//! us, missed periods from 222-704 to 34-37 of 20,000.
//!
//! Acquiring never fails the caller: a refused request (no rights, file missing) is a report with the error
//! and a one-line [`PmQos::warning`] for the caller to print, and the run goes on without it.

use std::fs::File;
use std::io::Write;
use std::os::unix::fs::FileExt;
use std::path::Path;

use serde::{Deserialize, Serialize};

/// The kernel's CPU latency QoS file.
pub const CPU_DMA_LATENCY_PATH: &str = "/dev/cpu_dma_latency";
/// The limit requested, in microseconds: no idle state with any exit latency.
pub const REQUESTED_US: i32 = 0;

/// Why the request could not be made or read back.
#[derive(Debug, thiserror::Error)]
pub enum PmQosError {
    #[error("{path}: cannot open for writing: {source}")]
    Open {
        path: String,
        source: std::io::Error,
    },
    #[error("{path}: cannot write the request: {source}")]
    Write {
        path: String,
        source: std::io::Error,
    },
    #[error("{path}: cannot read the value in effect: {source}")]
    Read {
        path: String,
        source: std::io::Error,
    },
    #[error("{path}: unreadable value in effect ({bytes} bytes: {text:?})")]
    Format {
        path: String,
        bytes: usize,
        text: String,
    },
}

/// The request, as asked and as read back. Serialized into report.json, bench.json and the doctor's JSON.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct PmQosReport {
    /// The file of the request.
    pub path: String,
    /// The limit requested in us: `Some(0)`, or `None` when turned off (`--no-pm-qos`, the scenario's
    /// `[realtime] pm_qos = false`, lockstep).
    pub requested_us: Option<i32>,
    /// The machine-wide limit in effect, read back from the file, in us (the kernel's default, 2000000000,
    /// means no limit); `None` when it could not be read.
    pub in_effect_us: Option<i32>,
    /// Why the request was refused or the value could not be read; `None` when all went well.
    pub error: Option<String>,
}

impl PmQosReport {
    /// True when the request was made and the limit read back is at most what was requested.
    pub fn held(&self) -> bool {
        matches!((self.requested_us, self.in_effect_us), (Some(r), Some(e)) if e <= r)
    }

    /// One line: `PM QoS /dev/cpu_dma_latency: requested 0 us, in effect 0 us`, `... not requested (in
    /// effect 2000000000 us)`, or with the error.
    pub fn line(&self) -> String {
        let effect = self
            .in_effect_us
            .map_or("unknown".to_string(), |v| format!("{v} us"));
        let mut s = match self.requested_us {
            Some(r) => format!("PM QoS {}: requested {r} us, in effect {effect}", self.path),
            None => format!("PM QoS {}: not requested (in effect {effect})", self.path),
        };
        if let Some(e) = &self.error {
            s.push_str(&format!(" ({e})"));
        }
        s
    }
}

/// Holds the PM QoS request while it lives (the open file is the request).
#[derive(Debug)]
pub struct PmQos {
    file: Option<File>,
    report: PmQosReport,
}

impl PmQos {
    /// Requests [`REQUESTED_US`] on [`CPU_DMA_LATENCY_PATH`] when `requested`; otherwise only reads the value
    /// in effect. Never fails: see [`PmQos::report`].
    pub fn acquire(requested: bool) -> PmQos {
        PmQos::acquire_at(Path::new(CPU_DMA_LATENCY_PATH), requested)
    }

    /// [`PmQos::acquire`] on another file (tests use one that cannot be opened).
    pub fn acquire_at(path: &Path, requested: bool) -> PmQos {
        let name = path.display().to_string();
        if !requested {
            let (in_effect_us, error) = match read_in_effect(path) {
                Ok(v) => (Some(v), None),
                Err(e) => (None, Some(e.to_string())),
            };
            return PmQos {
                file: None,
                report: PmQosReport {
                    path: name,
                    requested_us: None,
                    in_effect_us,
                    error,
                },
            };
        }
        match request(path, REQUESTED_US) {
            Ok(file) => {
                let mut q = PmQos {
                    file: Some(file),
                    report: PmQosReport {
                        path: name,
                        requested_us: Some(REQUESTED_US),
                        in_effect_us: None,
                        error: None,
                    },
                };
                q.refresh();
                q
            }
            Err(e) => PmQos {
                file: None,
                report: PmQosReport {
                    path: name,
                    requested_us: Some(REQUESTED_US),
                    in_effect_us: read_in_effect(path).ok(),
                    error: Some(e.to_string()),
                },
            },
        }
    }

    /// Reads the value in effect again (e.g. once other processes' requests are in) and returns the report.
    pub fn refresh(&mut self) -> &PmQosReport {
        let path = Path::new(&self.report.path);
        // The held file when it was opened for reading too, else a fresh read-only open.
        let got = match self.file.as_ref().map(|f| read_value(f, path)) {
            Some(Ok(v)) => Ok(v),
            _ => read_in_effect(path),
        };
        match got {
            Ok(v) => self.report.in_effect_us = Some(v),
            Err(e) => {
                self.report.in_effect_us = None;
                if self.report.error.is_none() {
                    self.report.error = Some(e.to_string());
                }
            }
        }
        &self.report
    }

    /// The request as asked and as read back.
    pub fn report(&self) -> &PmQosReport {
        &self.report
    }

    /// The one-line warning to print when the request was asked for but not obtained (or not read back).
    pub fn warning(&self) -> Option<String> {
        (self.report.requested_us.is_some() && !self.report.held()).then(|| self.report.line())
    }
}

/// Opens `path` read-write and writes `limit_us` as a native-endian i32; the open file is the request.
fn request(path: &Path, limit_us: i32) -> Result<File, PmQosError> {
    let name = || path.display().to_string();
    let mut f = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(path)
        .or_else(|_| std::fs::OpenOptions::new().write(true).open(path))
        .map_err(|source| PmQosError::Open {
            path: name(),
            source,
        })?;
    f.write_all(&limit_us.to_ne_bytes())
        .map_err(|source| PmQosError::Write {
            path: name(),
            source,
        })?;
    Ok(f)
}

/// The machine-wide value in effect, from a fresh read-only open (which registers a request at the kernel's
/// default, no limit, for as long as it is open: it changes nothing).
pub fn read_in_effect(path: &Path) -> Result<i32, PmQosError> {
    let f = File::open(path).map_err(|source| PmQosError::Read {
        path: path.display().to_string(),
        source,
    })?;
    read_value(&f, path)
}

fn read_value(f: &File, path: &Path) -> Result<i32, PmQosError> {
    let mut buf = [0u8; 64];
    let n = f.read_at(&mut buf, 0).map_err(|source| PmQosError::Read {
        path: path.display().to_string(),
        source,
    })?;
    parse_value(&buf[..n]).ok_or_else(|| PmQosError::Format {
        path: path.display().to_string(),
        bytes: n,
        text: String::from_utf8_lossy(&buf[..n]).into_owned(),
    })
}

/// The value as the kernel returns it: 4 bytes, a native-endian i32. Defensively, text: `0x`-prefixed hex, or
/// decimal digits (the kernel accepts hex text on write; a text read-back is not known to exist).
pub fn parse_value(bytes: &[u8]) -> Option<i32> {
    if let Ok(b) = <[u8; 4]>::try_from(bytes) {
        let text_like = b.iter().all(|c| c.is_ascii_alphanumeric() || *c == b'\n');
        if !text_like || parse_text(bytes).is_none() {
            return Some(i32::from_ne_bytes(b));
        }
    }
    parse_text(bytes)
}

fn parse_text(bytes: &[u8]) -> Option<i32> {
    let t = std::str::from_utf8(bytes).ok()?.trim();
    if t.is_empty() {
        return None;
    }
    match t.strip_prefix("0x").or_else(|| t.strip_prefix("0X")) {
        Some(hex) => i32::from_str_radix(hex, 16).ok(),
        None => t.parse().ok(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_parse_binary_and_text() {
        assert_eq!(parse_value(&0i32.to_ne_bytes()), Some(0));
        assert_eq!(
            parse_value(&2_000_000_000i32.to_ne_bytes()),
            Some(2_000_000_000)
        );
        assert_eq!(parse_value(&(-1i32).to_ne_bytes()), Some(-1));
        assert_eq!(parse_value(b"0x0\n"), Some(0));
        assert_eq!(parse_value(b"0x77359400"), Some(2_000_000_000));
        assert_eq!(parse_value(b"2000000000\n"), Some(2_000_000_000));
        assert_eq!(parse_value(b"12\n"), Some(12));
        assert_eq!(parse_value(b""), None);
        assert_eq!(parse_value(b"zz\n"), None);
    }

    #[test]
    fn a_refused_request_is_a_report_with_the_error_not_a_failure() {
        let path = Path::new("/nonexistent-eha-dir/cpu_dma_latency");
        let q = PmQos::acquire_at(path, true);
        let r = q.report();
        assert_eq!(r.requested_us, Some(0));
        assert_eq!(r.in_effect_us, None);
        let e = r.error.as_deref().expect("the error is reported");
        assert!(e.contains("cannot open for writing"), "{e}");
        assert!(!r.held());
        let w = q.warning().expect("a warning line");
        assert!(
            !w.contains('\n') && w.contains("requested 0 us, in effect unknown"),
            "{w}"
        );

        let off = PmQos::acquire_at(path, false);
        assert_eq!(off.report().requested_us, None);
        assert!(off.report().error.is_some());
        assert!(off.warning().is_none(), "nothing asked, nothing to warn of");
    }

    #[test]
    fn the_report_serializes_requested_in_effect_and_error() {
        let r = PmQosReport {
            path: CPU_DMA_LATENCY_PATH.into(),
            requested_us: Some(0),
            in_effect_us: Some(0),
            error: None,
        };
        let v = serde_json::to_value(&r).unwrap();
        assert_eq!(
            v,
            serde_json::json!({
                "path": "/dev/cpu_dma_latency",
                "requested_us": 0,
                "in_effect_us": 0,
                "error": null,
            })
        );
        assert!(r.held());
        assert_eq!(
            r.line(),
            "PM QoS /dev/cpu_dma_latency: requested 0 us, in effect 0 us"
        );
        let off = PmQosReport {
            requested_us: None,
            in_effect_us: Some(2_000_000_000),
            ..r
        };
        assert_eq!(
            serde_json::to_value(&off).unwrap()["requested_us"],
            serde_json::Value::Null
        );
        assert!(!off.held());
    }
}
