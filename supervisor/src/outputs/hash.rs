//! The trace hash of docs/DESIGN.md section 2, the determinism contract: BLAKE3 over the little-endian bytes
//! of the `f64` value of every recorded signal at every tick, in column order. Wall-clock columns (`wall_...`)
//! are left out; nothing else goes in (no names, no row count, no separators), so the hash does not depend on
//! the CSV's formatting or decimation, only on the values. Printed as 64 lowercase hex digits (report.json
//! `trace_blake3`).
//!
//! BLAKE3 rather than SHA-256 (which eha used up to 0ffb8ad, under the key `trace_blake3`): the hash sees every
//! tick, 544 bytes a tick at 10 kHz, and on this project's machines (no SHA extensions) SHA-256 ran at about
//! 90-400 MB/s, the slowest thing in a run. BLAKE3 is as strong, and fed whole blocks it uses the CPU's vector
//! units: about 19 times faster here (docs/DESIGN.md section 8). The bytes hashed are defined per row; the
//! hasher buffers them into blocks of [`HASH_BLOCK_BYTES`] only for speed: the hash is the same however the
//! rows are fed.

use std::ops::Range;

use super::trace::TraceSchema;

/// Bytes gathered before one call into BLAKE3: enough for 64 of its 1 KiB chunks, hashed in parallel lanes.
pub const HASH_BLOCK_BYTES: usize = 64 * 1024;

/// Incremental trace hash: one call per tick.
#[derive(Debug, Clone)]
pub struct TraceHasher {
    blake: blake3::Hasher,
    /// The hashed bytes not yet given to `blake`, fewer than [`HASH_BLOCK_BYTES`] plus a row.
    pending: Vec<u8>,
    /// Byte ranges of a row's little-endian image that enter the hash: the runs of consecutive non-wall
    /// columns, merged.
    runs: Vec<Range<usize>>,
    row_bytes: usize,
}

impl TraceHasher {
    /// A hasher for rows of `schema`.
    pub fn new(schema: &TraceSchema) -> TraceHasher {
        let hashed: Vec<bool> = schema.columns().iter().map(|c| !c.is_wall()).collect();
        TraceHasher::from_mask(&hashed)
    }

    /// A hasher for rows of `hashed.len()` columns, hashing those marked true.
    pub fn from_mask(hashed: &[bool]) -> TraceHasher {
        let mut runs: Vec<Range<usize>> = Vec::new();
        for (i, &h) in hashed.iter().enumerate() {
            if !h {
                continue;
            }
            let r = 8 * i..8 * (i + 1);
            match runs.last_mut() {
                Some(last) if last.end == r.start => last.end = r.end,
                _ => runs.push(r),
            }
        }
        let row_bytes = 8 * hashed.len();
        TraceHasher {
            blake: blake3::Hasher::new(),
            pending: Vec::with_capacity(HASH_BLOCK_BYTES + row_bytes),
            runs,
            row_bytes,
        }
    }

    /// Adds one row given as the little-endian bytes of all its columns (8 per column, schema order).
    /// Allocates nothing.
    #[inline]
    pub fn update_row_le_bytes(&mut self, bytes: &[u8]) {
        debug_assert_eq!(bytes.len(), self.row_bytes);
        for r in &self.runs {
            if let Some(b) = bytes.get(r.clone()) {
                self.pending.extend_from_slice(b);
            }
        }
        self.flush_full();
    }

    /// Adds one row of values (all columns, schema order). Allocates nothing.
    #[inline]
    pub fn update_row(&mut self, row: &[f64]) {
        debug_assert_eq!(8 * row.len(), self.row_bytes);
        for r in &self.runs {
            for v in row.get(r.start / 8..r.end / 8).unwrap_or(&[]) {
                self.pending.extend_from_slice(&v.to_le_bytes());
            }
        }
        self.flush_full();
    }

    #[inline]
    fn flush_full(&mut self) {
        if self.pending.len() >= HASH_BLOCK_BYTES {
            self.blake.update(&self.pending);
            self.pending.clear();
        }
    }

    /// The hash, 64 lowercase hex digits.
    pub fn finish_hex(mut self) -> String {
        self.blake.update(&self.pending);
        to_hex(self.blake.finalize().as_bytes())
    }
}

/// Lowercase hex of `bytes`.
pub fn to_hex(bytes: &[u8]) -> String {
    const DIGITS: &[u8; 16] = b"0123456789abcdef";
    let mut s = String::with_capacity(2 * bytes.len());
    for b in bytes {
        s.push(char::from(DIGITS[usize::from(b >> 4)]));
        s.push(char::from(DIGITS[usize::from(b & 15)]));
    }
    s
}

/// The trace hash of a `records.bin` file (its wall-clock columns left out, as its header marks them): the
/// tests' cross-check of the live hash against the file.
#[cfg(test)]
pub fn hash_records_file(path: &std::path::Path) -> Result<String, crate::error::CliError> {
    let mut r = super::records::RecordsReader::open(path)?;
    let mut h = TraceHasher::new(r.schema());
    let mut bytes = vec![0_u8; 8 * r.schema().len()];
    while r.read_row_le_bytes(&mut bytes)? {
        h.update_row_le_bytes(&bytes);
    }
    Ok(h.finish_hex())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::outputs::records::RecordsWriter;
    use crate::outputs::trace::{Column, TraceFiles, TraceOptions, TraceWriter};

    fn schema(names: &[&str]) -> TraceSchema {
        TraceSchema::new(names.iter().map(|n| Column::new(*n)).collect()).unwrap()
    }

    fn hash_of(schema: &TraceSchema, rows: &[Vec<f64>], decimate: u32) -> String {
        let opts = TraceOptions {
            decimate,
            memory_decimate: decimate,
            threaded: false,
            ..TraceOptions::default()
        };
        let mut w = TraceWriter::create(schema.clone(), &TraceFiles::none(), &opts).unwrap();
        for r in rows {
            w.push(r).unwrap();
        }
        w.finish().unwrap().trace_blake3
    }

    fn rows() -> Vec<Vec<f64>> {
        (0..1234)
            .map(|k| vec![k as f64 * 1e-4, (k as f64).sqrt(), -(k as f64) / 3.0])
            .collect()
    }

    #[test]
    fn empty_trace_is_the_hash_of_nothing() {
        let h = TraceHasher::new(&schema(&["a_m"]));
        // BLAKE3 of the empty input, from the BLAKE3 specification's test vectors.
        assert_eq!(
            h.finish_hex(),
            "af1349b9f5f9a1a6a0404dea36dcc9499bcb25c9adc112b7cc9a93cae41f3262"
        );
    }

    #[test]
    fn known_vector_is_blake3_of_the_le_bytes() {
        // 1.0 is 0x3FF0000000000000: LE bytes 00 00 00 00 00 00 F0 3F.
        let mut h = TraceHasher::new(&schema(&["a_m"]));
        h.update_row(&[1.0]);
        let expect = to_hex(blake3::hash(&[0, 0, 0, 0, 0, 0, 0xF0, 0x3F]).as_bytes());
        assert_eq!(h.finish_hex(), expect);
    }

    #[test]
    fn the_hash_does_not_depend_on_the_blocks_it_is_fed_in() {
        // Rows of 3 columns: 24 bytes, so a block boundary falls inside a row and many rows span blocks.
        let s = schema(&["t_s", "a_m", "b_v"]);
        let r: Vec<Vec<f64>> = (0..3 * HASH_BLOCK_BYTES / 24 + 7)
            .map(|k| vec![k as f64, (k as f64).sin(), -(k as f64)])
            .collect();
        let mut h = TraceHasher::new(&s);
        let mut all = Vec::new();
        for v in &r {
            h.update_row(v);
            all.extend(v.iter().flat_map(|x| x.to_le_bytes()));
        }
        assert_eq!(h.finish_hex(), to_hex(blake3::hash(&all).as_bytes()));
    }

    #[test]
    fn decimation_does_not_change_the_hash() {
        let s = schema(&["t_s", "a_m", "b_v"]);
        let r = rows();
        let h1 = hash_of(&s, &r, 1);
        assert_eq!(h1, hash_of(&s, &r, 10));
        assert_eq!(h1, hash_of(&s, &r, 1000));
    }

    #[test]
    fn a_changed_value_changes_the_hash_even_in_the_last_bit_or_sign_of_zero() {
        let s = schema(&["t_s", "a_m", "b_v"]);
        let r = rows();
        let h = hash_of(&s, &r, 10);
        // A row that no decimation of 10 writes to the CSV still counts.
        let mut r2 = r.clone();
        r2[777][1] = f64::from_bits(r2[777][1].to_bits() ^ 1);
        assert_ne!(h, hash_of(&s, &r2, 10));
        let mut r3 = r.clone();
        r3[0][2] = 0.0; // was -0.0
        assert_ne!(h, hash_of(&s, &r3, 10));
    }

    #[test]
    fn column_order_matters() {
        let r = rows();
        let swapped: Vec<Vec<f64>> = r.iter().map(|v| vec![v[0], v[2], v[1]]).collect();
        assert_ne!(
            hash_of(&schema(&["t_s", "a_m", "b_v"]), &r, 1),
            hash_of(&schema(&["t_s", "b_v", "a_m"]), &swapped, 1)
        );
    }

    #[test]
    fn wall_columns_are_left_out_wherever_they_are() {
        let plain = schema(&["t_s", "a_m", "b_v"]);
        let walled = schema(&["wall_t_ns", "t_s", "a_m", "wall_x_ns", "b_v", "wall_y_ns"]);
        let r = rows();
        let with_wall: Vec<Vec<f64>> = r
            .iter()
            .enumerate()
            .map(|(k, v)| vec![k as f64 * 7.0, v[0], v[1], -1.0, v[2], 1e9])
            .collect();
        assert_eq!(hash_of(&plain, &r, 1), hash_of(&walled, &with_wall, 1));
        // update_row and update_row_le_bytes agree.
        let mut a = TraceHasher::new(&walled);
        let mut b = TraceHasher::new(&walled);
        for v in &with_wall {
            a.update_row(v);
            let bytes: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
            b.update_row_le_bytes(&bytes);
        }
        assert_eq!(a.finish_hex(), b.finish_hex());
    }

    #[test]
    fn records_file_hash_equals_the_live_hash() {
        let dir = std::env::temp_dir().join(format!("eha-hash-rec-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("records.bin");
        let s = schema(&["t_s", "wall_w_ns", "a_m", "b_v"]);
        let mut w = RecordsWriter::create(&p, &s).unwrap();
        let mut live = TraceHasher::new(&s);
        for (k, v) in rows().iter().enumerate() {
            let row = [v[0], k as f64, v[1], v[2]];
            let bytes: Vec<u8> = row.iter().flat_map(|v| v.to_le_bytes()).collect();
            w.write_row_le_bytes(&bytes).unwrap();
            live.update_row(&row);
        }
        w.finish().unwrap();
        assert_eq!(hash_records_file(&p).unwrap(), live.finish_hex());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
