//! `records.bin`: the full-rate binary trace of a run (every tick, every column), kept for replay's search of
//! the first tick and signal at which two runs differ (docs/DESIGN.md sections 2 and 5); its rows hash to the
//! run's trace hash (the tests check it with `hash::hash_records_file`).
//!
//! Layout, all integers little-endian:
//!
//! ```text
//! offset  size  field
//!      0     8  magic "EHAREC01"
//!      8     4  header_len: bytes before the first row (a multiple of 8)
//!     12     4  n_cols
//!     16     8  n_rows; u64::MAX while the writer runs (a crashed run: rows = whole rows in the file)
//!     24     .  per column: u8 flags (bit 0 wall-clock, bit 1 integer), u8 0, u16 name_len, name (UTF-8)
//!      .     .  zero padding to header_len
//! header_len    rows: n_cols f64 (IEEE 754 binary64, little-endian) per row, in column order
//! ```

use std::fs::File;
use std::io::{BufReader, BufWriter, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use super::trace::{Column, TraceSchema};
use crate::error::CliError;

/// The file's magic bytes (format version 01).
pub const MAGIC: [u8; 8] = *b"EHAREC01";
const ROWS_OFFSET: u64 = 16;
const FIXED_HEADER: usize = 24;
const ROWS_UNKNOWN: u64 = u64::MAX;
const FLAG_WALL: u8 = 1;
const FLAG_INTEGER: u8 = 2;
/// A header larger than this is refused as corrupt.
const MAX_HEADER_LEN: u32 = 1 << 24;

/// Writes `records.bin`; [`RecordsWriter::finish`] writes the row count into the header.
pub struct RecordsWriter {
    path: PathBuf,
    w: BufWriter<File>,
    row_bytes: usize,
    rows: u64,
}

impl RecordsWriter {
    /// Creates the file and writes the header.
    pub fn create(path: &Path, schema: &TraceSchema) -> Result<RecordsWriter, CliError> {
        let f = File::create(path)
            .map_err(|e| CliError::infra(format!("{}: cannot create: {e}", path.display())))?;
        let mut w = BufWriter::with_capacity(1 << 18, f);
        let header = encode_header(schema);
        w.write_all(&header)
            .map_err(|e| CliError::infra(format!("{}: cannot write: {e}", path.display())))?;
        Ok(RecordsWriter {
            path: path.to_path_buf(),
            w,
            row_bytes: 8 * schema.len(),
            rows: 0,
        })
    }

    /// Appends one row given as its little-endian bytes (8 per column).
    #[inline]
    pub fn write_row_le_bytes(&mut self, bytes: &[u8]) -> Result<(), CliError> {
        if bytes.len() != self.row_bytes {
            return Err(CliError::infra(format!(
                "{}: row of {} bytes, expected {}",
                self.path.display(),
                bytes.len(),
                self.row_bytes
            )));
        }
        self.w.write_all(bytes).map_err(|e| self.err(&e))?;
        self.rows += 1;
        Ok(())
    }

    /// Flushes, writes the row count into the header and returns it.
    pub fn finish(mut self) -> Result<u64, CliError> {
        self.w.flush().map_err(|e| self.err(&e))?;
        let rows = self.rows;
        let f = self.w.get_mut();
        f.seek(SeekFrom::Start(ROWS_OFFSET))
            .and_then(|_| f.write_all(&rows.to_le_bytes()))
            .and_then(|_| f.flush())
            .map_err(|e| CliError::infra(format!("{}: cannot write: {e}", self.path.display())))?;
        Ok(rows)
    }

    fn err(&self, e: &std::io::Error) -> CliError {
        CliError::infra(format!("{}: cannot write: {e}", self.path.display()))
    }
}

fn encode_header(schema: &TraceSchema) -> Vec<u8> {
    let mut cols = Vec::new();
    for c in schema.columns() {
        let mut flags = 0;
        if c.is_wall() {
            flags |= FLAG_WALL;
        }
        if c.is_integer() {
            flags |= FLAG_INTEGER;
        }
        cols.push(flags);
        cols.push(0);
        // Names are at most 255 bytes (TraceSchema::new checks).
        cols.extend_from_slice(&(c.name().len() as u16).to_le_bytes());
        cols.extend_from_slice(c.name().as_bytes());
    }
    let header_len = (FIXED_HEADER + cols.len()).next_multiple_of(8);
    let mut h = Vec::with_capacity(header_len);
    h.extend_from_slice(&MAGIC);
    h.extend_from_slice(&(header_len as u32).to_le_bytes());
    h.extend_from_slice(&(schema.len() as u32).to_le_bytes());
    h.extend_from_slice(&ROWS_UNKNOWN.to_le_bytes());
    h.extend_from_slice(&cols);
    h.resize(header_len, 0);
    h
}

/// Reads `records.bin` row by row.
pub struct RecordsReader {
    path: PathBuf,
    r: BufReader<File>,
    schema: TraceSchema,
    rows: u64,
    read: u64,
    /// One row of bytes, reused by [`RecordsReader::read_row`].
    scratch: Vec<u8>,
}

impl RecordsReader {
    /// Opens the file and checks its header. A file whose writer did not finish (a crashed run) reads as
    /// the whole rows it holds.
    pub fn open(path: &Path) -> Result<RecordsReader, CliError> {
        let bad = |what: &str| CliError::invalid(format!("{}: {what}", path.display()));
        let f = File::open(path).map_err(|e| bad(&format!("cannot open: {e}")))?;
        let file_len = f
            .metadata()
            .map_err(|e| bad(&format!("cannot stat: {e}")))?
            .len();
        let mut r = BufReader::with_capacity(1 << 18, f);
        let mut fixed = [0_u8; FIXED_HEADER];
        r.read_exact(&mut fixed)
            .map_err(|_| bad("too short for a records header"))?;
        if fixed[..8] != MAGIC {
            return Err(bad("not a records file (bad magic; expected EHAREC01)"));
        }
        let header_len = u32_at(&fixed, 8);
        let n_cols = u32_at(&fixed, 12) as usize;
        let declared = u64::from_le_bytes(fixed[16..24].try_into().unwrap_or([0; 8]));
        if !header_len.is_multiple_of(8)
            || (header_len as usize) < FIXED_HEADER
            || header_len > MAX_HEADER_LEN
            || u64::from(header_len) > file_len
        {
            return Err(bad(&format!("corrupt header length {header_len}")));
        }
        if n_cols == 0 || 4 * n_cols > header_len as usize - FIXED_HEADER {
            return Err(bad(&format!("corrupt column count {n_cols}")));
        }
        let mut rest = vec![0_u8; header_len as usize - FIXED_HEADER];
        r.read_exact(&mut rest)
            .map_err(|_| bad("header cut short"))?;
        let mut columns = Vec::with_capacity(n_cols);
        let mut at = 0;
        for i in 0..n_cols {
            let corrupt = || bad(&format!("corrupt header at column {i}"));
            let head = rest.get(at..at + 4).ok_or_else(corrupt)?;
            let (flags, len) = (head[0], usize::from(u16::from_le_bytes([head[2], head[3]])));
            if flags & !(FLAG_WALL | FLAG_INTEGER) != 0 || head[1] != 0 {
                return Err(corrupt());
            }
            let name = rest.get(at + 4..at + 4 + len).ok_or_else(corrupt)?;
            let name = std::str::from_utf8(name).map_err(|_| corrupt())?;
            let col = if flags & FLAG_INTEGER != 0 {
                Column::integer(name)
            } else {
                Column::new(name)
            };
            if col.is_wall() != (flags & FLAG_WALL != 0) {
                return Err(corrupt());
            }
            columns.push(col);
            at += 4 + len;
        }
        let schema = TraceSchema::new(columns).map_err(|e| bad(&e.to_string()))?;
        let row_bytes = 8 * n_cols as u64;
        let in_file = (file_len - u64::from(header_len)) / row_bytes;
        let complete = declared != ROWS_UNKNOWN;
        let rows = if complete {
            if declared > in_file {
                return Err(bad(&format!(
                    "truncated: the header declares {declared} rows, the file holds {in_file}"
                )));
            }
            declared
        } else {
            in_file
        };
        Ok(RecordsReader {
            path: path.to_path_buf(),
            r,
            schema,
            rows,
            read: 0,
            scratch: vec![0; row_bytes as usize],
        })
    }

    /// The columns the header declares (the tests hash the file by it).
    #[cfg(test)]
    pub fn schema(&self) -> &TraceSchema {
        &self.schema
    }

    /// Reads the next row's bytes (8 per column) into `out`; false at the end.
    pub fn read_row_le_bytes(&mut self, out: &mut [u8]) -> Result<bool, CliError> {
        if out.len() != 8 * self.schema.len() {
            return Err(CliError::infra(format!(
                "{}: row buffer of {} bytes, rows have {}",
                self.path.display(),
                out.len(),
                8 * self.schema.len()
            )));
        }
        if self.read >= self.rows {
            return Ok(false);
        }
        self.r.read_exact(out).map_err(|e| {
            CliError::invalid(format!(
                "{}: row {}: cannot read: {e}",
                self.path.display(),
                self.read
            ))
        })?;
        self.read += 1;
        Ok(true)
    }

    /// Reads the next row's values into `out` (one per column); false at the end.
    pub fn read_row(&mut self, out: &mut [f64]) -> Result<bool, CliError> {
        let mut bytes = std::mem::take(&mut self.scratch);
        bytes.resize(8 * out.len(), 0);
        let more = self.read_row_le_bytes(&mut bytes);
        self.scratch = bytes;
        if !more? {
            return Ok(false);
        }
        for (v, b) in out.iter_mut().zip(self.scratch.chunks_exact(8)) {
            *v = f64::from_le_bytes(b.try_into().unwrap_or([0; 8]));
        }
        Ok(true)
    }
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("eha-records-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d.join(format!("{tag}.bin"))
    }

    fn schema() -> TraceSchema {
        TraceSchema::new(vec![
            Column::integer("tick"),
            Column::new("x_jack_m"),
            Column::new("wall_exec_ns"),
            Column::new("p1_pa"),
        ])
        .unwrap()
    }

    fn write(path: &Path, rows: u64, change: Option<(u64, usize)>, finish: bool) {
        let mut w = RecordsWriter::create(path, &schema()).unwrap();
        for k in 0..rows {
            let mut r = [k as f64, k as f64 * 1e-3, (k * 17) as f64, 1e5 + k as f64];
            if let Some((ck, col)) = change {
                if ck == k {
                    r[col] = f64::from_bits(r[col].to_bits() ^ 1); // the last bit
                }
            }
            let bytes: Vec<u8> = r.iter().flat_map(|v| v.to_le_bytes()).collect();
            w.write_row_le_bytes(&bytes).unwrap();
        }
        if finish {
            assert_eq!(w.finish().unwrap(), rows);
        } else {
            // Flushed but never finished, as a crashed writer leaves it.
            w.w.flush().unwrap();
        }
    }

    #[test]
    fn round_trip_of_header_and_rows() {
        let p = tmp("rt");
        write(&p, 100, None, true);
        let mut r = RecordsReader::open(&p).unwrap();
        assert_eq!(r.schema(), &schema());
        let mut v = [0.0; 4];
        for k in 0..100 {
            assert!(r.read_row(&mut v).unwrap());
            assert_eq!(
                v,
                [k as f64, k as f64 * 1e-3, (k * 17) as f64, 1e5 + k as f64]
            );
        }
        assert!(!r.read_row(&mut v).unwrap());
        let len = std::fs::metadata(&p).unwrap().len();
        assert_eq!(len % 8, 0);
        assert_eq!(len, encode_header(&schema()).len() as u64 + 100 * 32);
    }

    #[test]
    fn unfinished_file_reads_its_whole_rows() {
        let p = tmp("crash");
        write(&p, 50, None, false);
        // A torn last row.
        let mut f = std::fs::OpenOptions::new().append(true).open(&p).unwrap();
        f.write_all(&[1, 2, 3]).unwrap();
        let mut r = RecordsReader::open(&p).unwrap();
        let mut v = [0.0; 4];
        let mut rows = 0;
        while r.read_row(&mut v).unwrap() {
            assert_eq!(v[0], rows as f64);
            rows += 1;
        }
        assert_eq!(rows, 50);
    }

    #[test]
    fn garbage_is_an_error_naming_the_file_not_a_panic() {
        let p = tmp("garbage");
        for bytes in [
            &b""[..],
            &b"EHAREC01"[..],
            &b"not a records file at all, just text...."[..],
            &[0xff; 64][..],
        ] {
            std::fs::write(&p, bytes).unwrap();
            let e = RecordsReader::open(&p).err().unwrap().to_string();
            assert!(e.contains("garbage.bin"), "{e}");
        }
        // A valid header with a corrupt column count.
        let good = tmp("good");
        write(&good, 3, None, true);
        let mut bytes = std::fs::read(&good).unwrap();
        bytes[12] = 200;
        std::fs::write(&p, &bytes).unwrap();
        assert!(RecordsReader::open(&p).is_err());
        // Declared rows beyond the file.
        let mut bytes = std::fs::read(&good).unwrap();
        bytes[16] = 9;
        std::fs::write(&p, &bytes).unwrap();
        assert!(RecordsReader::open(&p)
            .err()
            .unwrap()
            .to_string()
            .contains("truncated"));
    }
}
