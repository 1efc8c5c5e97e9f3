//! Reading a `trace.csv` back ([`read_trace_csv`]): the header of names, then rows of numbers, into a
//! [`TraceData`] that holds the recorded values. Every field parses as an `f64` (integers, `NaN` and `inf`
//! included); the time column `t_s`, printed as the exact decimal of tick x period, is turned back into the
//! recorded `f64` ([`super::csv_format::seconds_of_ns`]), so a trace read back equals the one recorded. (A
//! `t_s` of at most 9 decimals that is not a tick time, in a hand-made file, reads within an ulp or two of
//! its decimal.)

use std::fs::File;
use std::io::{BufRead, BufReader};
use std::path::Path;

use super::csv_format::{parse_exact_seconds, seconds_of_ns};
use super::memory::TraceData;
use super::schema::TIME_COLUMN;
use crate::error::CliError;

/// Reads a `trace.csv` (header of names, then rows of numbers) back into memory.
pub fn read_trace_csv(path: &Path) -> Result<TraceData, CliError> {
    let f = File::open(path).map_err(|e| CliError::invalid(format!("{}: {e}", path.display())))?;
    let mut lines = BufReader::new(f).lines();
    let header = match lines.next() {
        Some(Ok(h)) => h,
        Some(Err(e)) => return Err(CliError::invalid(format!("{}: {e}", path.display()))),
        None => return Err(CliError::invalid(format!("{}: empty file", path.display()))),
    };
    let names: Vec<String> = header.split(',').map(|s| s.trim().to_owned()).collect();
    let time_col = names.iter().position(|n| n == TIME_COLUMN);
    let mut columns: Vec<Vec<f64>> = vec![Vec::new(); names.len()];
    for (i, line) in lines.enumerate() {
        let line = line.map_err(|e| CliError::invalid(format!("{}: {e}", path.display())))?;
        if line.trim().is_empty() {
            continue;
        }
        let mut n = 0;
        for (j, field) in line.split(',').enumerate() {
            let field = field.trim();
            let exact_time = if Some(j) == time_col {
                parse_exact_seconds(field).map(seconds_of_ns)
            } else {
                None
            };
            let v: f64 = match exact_time {
                Some(t) => t,
                None => field.parse().map_err(|_| {
                    CliError::invalid(format!(
                        "{}: line {}: column {}: {field:?} is not a number",
                        path.display(),
                        i + 2,
                        names.get(j).map_or("?", String::as_str)
                    ))
                })?,
            };
            match columns.get_mut(j) {
                Some(c) => c.push(v),
                None => {
                    return Err(CliError::invalid(format!(
                        "{}: line {}: more fields than the {} columns of the header",
                        path.display(),
                        i + 2,
                        names.len()
                    )))
                }
            }
            n += 1;
        }
        if n != names.len() {
            return Err(CliError::invalid(format!(
                "{}: line {}: {n} fields, the header has {}",
                path.display(),
                i + 2,
                names.len()
            )));
        }
    }
    TraceData::from_columns(names, columns)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn read_trace_csv_names_the_bad_field_and_reads_integers_and_exact_times() {
        let dir = std::env::temp_dir().join(format!("eha-trace-read-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("t.csv");
        std::fs::write(&p, "t_s,x_m\n0,1\n0.1,oops\n").unwrap();
        let e = read_trace_csv(&p).unwrap_err().to_string();
        assert!(e.contains("line 3") && e.contains("x_m"), "{e}");
        std::fs::write(&p, "t_s,x_m\n0,1,2\n").unwrap();
        assert!(read_trace_csv(&p).is_err());
        std::fs::write(&p, "t_s,x_m\n0\n").unwrap();
        assert!(read_trace_csv(&p).is_err());
        std::fs::write(
            &p,
            "t_s,tick,flag\n0.99,9900,-1\n0.9900000000000001,9900,NaN\n",
        )
        .unwrap();
        let d = read_trace_csv(&p).unwrap();
        let t = d.column("t_s").unwrap();
        assert_eq!(t[0].to_bits(), (9900.0_f64 * 100_000.0 * 1e-9).to_bits());
        assert_eq!(t[0].to_bits(), t[1].to_bits());
        assert_eq!(d.column("tick").unwrap(), &[9900.0, 9900.0]);
        assert_eq!(d.column("flag").unwrap()[0], -1.0);
        assert!(d.column("flag").unwrap()[1].is_nan());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
