//! Run directories: `runs/<UTC time to the millisecond>-<name>` by default, made unique; an explicit `--out`
//! that already exists is refused before anything runs, so no earlier result is ever overwritten.

use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use crate::error::CliError;

/// The wall-clock time as `YYYYMMDDTHHMMSS.mmmZ` (UTC). The wall clock is only ever written into names and
/// reports, never read for timing.
pub fn utc_stamp_ms() -> String {
    let d = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap_or_default();
    let secs = d.as_secs();
    let (y, mo, da) = civil_from_days((secs / 86_400) as i64);
    let s = secs % 86_400;
    format!(
        "{y:04}{mo:02}{da:02}T{:02}{:02}{:02}.{:03}Z",
        s / 3600,
        (s / 60) % 60,
        s % 60,
        d.subsec_millis()
    )
}

/// Days since 1970-01-01 to (year, month, day), proleptic Gregorian (H. Hinnant's civil_from_days).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    let y = yoe + era * 400 + i64::from(m <= 2);
    (y, m, d)
}

/// Creates the output directory of a run: `out` if given (it must not exist yet), else a new
/// `runs/<stamp>-<name>` (suffixed `-2`, `-3`, ... if taken).
pub fn create_run_dir(out: Option<&Path>, name: &str) -> Result<PathBuf, CliError> {
    match out {
        Some(dir) => {
            if dir.exists() {
                return Err(CliError::invalid(format!(
                    "--out {}: already exists; give a new directory (nothing was written)",
                    dir.display()
                )));
            }
            std::fs::create_dir_all(dir).map_err(|e| {
                CliError::infra(format!("--out {}: cannot create: {e}", dir.display()))
            })?;
            Ok(dir.to_path_buf())
        }
        None => {
            let base = PathBuf::from("runs");
            std::fs::create_dir_all(&base)
                .map_err(|e| CliError::infra(format!("runs/: cannot create: {e}")))?;
            let stem = format!("{}-{}", utc_stamp_ms(), sanitize(name));
            for i in 1..1000 {
                let dir = if i == 1 {
                    base.join(&stem)
                } else {
                    base.join(format!("{stem}-{i}"))
                };
                match std::fs::create_dir(&dir) {
                    Ok(()) => return Ok(dir),
                    Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
                    Err(e) => {
                        return Err(CliError::infra(format!(
                            "{}: cannot create: {e}",
                            dir.display()
                        )))
                    }
                }
            }
            Err(CliError::infra(format!("runs/{stem}: no free name")))
        }
    }
}

fn sanitize(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn civil_dates() {
        assert_eq!(civil_from_days(0), (1970, 1, 1));
        assert_eq!(civil_from_days(11_016), (2000, 2, 29));
        assert_eq!(civil_from_days(20_436), (2025, 12, 14));
    }

    #[test]
    fn existing_out_is_refused_and_untouched() {
        let dir = std::env::temp_dir().join(format!("eha-rundir-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("keep"), b"x").unwrap();
        let err = create_run_dir(Some(&dir), "t").unwrap_err();
        assert!(err.to_string().contains("already exists"));
        assert_eq!(std::fs::read(dir.join("keep")).unwrap(), b"x");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
