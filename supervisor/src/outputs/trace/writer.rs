//! The trace writer: [`TraceWriter`] takes one row of `f64` per tick and records it (see [`super`]). In the
//! default threaded mode the calling (simulation) thread only copies the row into a preallocated block of
//! [`BLOCK_ROWS`] rows and hands full blocks to a recorder thread through bounded channels of recycled
//! blocks, so a tick costs a copy and no allocation; hashing, formatting and I/O ([`super::sink`]) run on the
//! recorder thread. When the recorder falls behind, [`TraceWriter::push`] waits for a free block: nothing is
//! ever dropped. The inline mode does all the work on the calling thread.

use std::path::{Path, PathBuf};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender};
use std::thread::JoinHandle;

use super::memory::TraceData;
use super::schema::TraceSchema;
use super::sink::RowSink;
use crate::error::CliError;

/// Default CSV decimation: every 10th tick, i.e. 1 kHz at the 10 kHz tick.
pub const DEFAULT_DECIMATE: u32 = 10;
/// Default bound of the in-memory copy, in rows (at 50 columns, 200 MB; 500 s of a run at 1 kHz).
pub const DEFAULT_MAX_MEMORY_ROWS: usize = 500_000;
/// File name of the decimated CSV trace in a run directory.
pub const TRACE_CSV: &str = "trace.csv";
/// File name of the column dictionary of `trace.csv` ([`super::dictionary`]).
pub const TRACE_COLUMNS_JSON: &str = "trace.columns.json";
/// File name of the full-rate binary records in a run directory.
pub const RECORDS_BIN: &str = "records.bin";
/// Rows per block handed from the simulation thread to the recorder thread.
pub const BLOCK_ROWS: usize = 1024;
/// Blocks in circulation between the two threads (one being filled, the others queued or free).
const BLOCKS_IN_FLIGHT: usize = 4;

/// How a [`TraceWriter`] records.
#[derive(Debug, Clone, PartialEq)]
pub struct TraceOptions {
    /// CSV decimation: every Nth row (1 = every tick). At least 1.
    pub decimate: u32,
    /// Decimation of the in-memory copy (usually the same as `decimate`). At least 1.
    pub memory_decimate: u32,
    /// Bound of the in-memory copy in rows (at least 2); beyond it the copy is thinned by 2, repeatedly.
    pub max_memory_rows: usize,
    /// Rows the run will push, if known (0 = unknown): the in-memory copy is reserved up front.
    pub expected_rows: u64,
    /// Hash, format and write on a recorder thread (true) or on the calling thread (false).
    pub threaded: bool,
    /// The tick period, ns, when the rows are ticks of a run: the CSV then prints `t_s` exactly and the
    /// column dictionary gives the rates.
    pub tick_period_ns: Option<u64>,
}

impl Default for TraceOptions {
    fn default() -> Self {
        TraceOptions {
            decimate: DEFAULT_DECIMATE,
            memory_decimate: DEFAULT_DECIMATE,
            max_memory_rows: DEFAULT_MAX_MEMORY_ROWS,
            expected_rows: 0,
            threaded: true,
            tick_period_ns: None,
        }
    }
}

/// Where a [`TraceWriter`] writes; `None` leaves that output out.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct TraceFiles {
    pub csv: Option<PathBuf>,
    /// The column dictionary of the CSV (written only with the CSV; every column must be documented).
    pub columns: Option<PathBuf>,
    pub records: Option<PathBuf>,
}

impl TraceFiles {
    /// `dir/trace.csv` with `dir/trace.columns.json`, and `dir/records.bin` when `records` is set.
    pub fn in_dir(dir: &Path, records: bool) -> TraceFiles {
        TraceFiles {
            csv: Some(dir.join(TRACE_CSV)),
            columns: Some(dir.join(TRACE_COLUMNS_JSON)),
            records: records.then(|| dir.join(RECORDS_BIN)),
        }
    }

    /// No files: hash and in-memory copy only.
    pub fn none() -> TraceFiles {
        TraceFiles::default()
    }
}

/// What a finished trace gives back.
#[derive(Debug, Clone, PartialEq)]
pub struct TraceOutcome {
    /// The trace hash of docs/DESIGN.md section 2, lowercase hex.
    pub trace_blake3: String,
    /// Rows pushed (and hashed): one per tick.
    pub rows: u64,
    /// Rows written to `trace.csv` (0 without a CSV).
    pub csv_rows: u64,
    /// Rows written to `records.bin` (0 without records).
    pub records_rows: u64,
    /// The decimated in-memory copy.
    pub data: TraceData,
}

/// Records a trace; see the module documentation.
pub struct TraceWriter {
    ncols: usize,
    state: State,
}

enum State {
    Inline(Box<RowSink>),
    Threaded(Recorder),
    /// Finished, or failed (the error was returned once).
    Done,
}

struct Recorder {
    block: Vec<f64>,
    block_len: usize,
    full_tx: Option<SyncSender<Vec<f64>>>,
    free_rx: Receiver<Vec<f64>>,
    worker: Option<JoinHandle<Result<TraceOutcome, CliError>>>,
}

impl TraceWriter {
    /// Creates the files (the CSV header is written at once) and, in threaded mode, the recorder thread.
    pub fn create(
        schema: TraceSchema,
        files: &TraceFiles,
        opts: &TraceOptions,
    ) -> Result<TraceWriter, CliError> {
        if opts.decimate == 0 {
            return Err(CliError::invalid("--decimate 0: must be at least 1"));
        }
        if opts.memory_decimate == 0 {
            return Err(CliError::invalid(
                "trace memory decimation 0: must be at least 1",
            ));
        }
        if opts.max_memory_rows < 2 {
            return Err(CliError::invalid(
                "trace memory bound: must be at least 2 rows",
            ));
        }
        let ncols = schema.len();
        let sink = RowSink::create(schema, files, opts)?;
        let state = if opts.threaded {
            let block_len = BLOCK_ROWS * ncols;
            let (full_tx, full_rx) = sync_channel::<Vec<f64>>(BLOCKS_IN_FLIGHT);
            let (free_tx, free_rx) = sync_channel::<Vec<f64>>(BLOCKS_IN_FLIGHT);
            for _ in 1..BLOCKS_IN_FLIGHT {
                // Cannot fail: the receiver is alive and the channel has room for every block.
                let _ = free_tx.send(Vec::with_capacity(block_len));
            }
            let worker = std::thread::Builder::new()
                .name("eha-trace".into())
                .spawn(move || recorder_main(sink, full_rx, free_tx))
                .map_err(|e| {
                    CliError::infra(format!("trace recorder thread: cannot start: {e}"))
                })?;
            State::Threaded(Recorder {
                block: Vec::with_capacity(block_len),
                block_len,
                full_tx: Some(full_tx),
                free_rx,
                worker: Some(worker),
            })
        } else {
            State::Inline(Box::new(sink))
        };
        Ok(TraceWriter { ncols, state })
    }

    /// Records one row (one tick), values in schema order. Allocates nothing.
    #[inline]
    pub fn push(&mut self, row: &[f64]) -> Result<(), CliError> {
        if row.len() != self.ncols {
            return Err(CliError::infra(format!(
                "trace row has {} values, the schema {} columns",
                row.len(),
                self.ncols
            )));
        }
        match &mut self.state {
            State::Threaded(rec) => {
                rec.block.extend_from_slice(row);
                if rec.block.len() >= rec.block_len {
                    if let Err(e) = rec.hand_over() {
                        self.state = State::Done;
                        return Err(e);
                    }
                }
                Ok(())
            }
            State::Inline(sink) => {
                let r = sink.row(row);
                if r.is_err() {
                    self.state = State::Done;
                }
                r
            }
            State::Done => Err(CliError::infra(
                "trace: push after the recorder finished or failed",
            )),
        }
    }

    /// Flushes everything, completes `records.bin` and returns the hash and the in-memory copy.
    pub fn finish(mut self) -> Result<TraceOutcome, CliError> {
        match std::mem::replace(&mut self.state, State::Done) {
            State::Inline(sink) => sink.finish(),
            State::Threaded(mut rec) => rec.finish(),
            State::Done => Err(CliError::infra("trace: finished twice or after a failure")),
        }
    }
}

impl Drop for TraceWriter {
    /// A writer dropped without [`TraceWriter::finish`] (an error path) still flushes what it has.
    fn drop(&mut self) {
        match std::mem::replace(&mut self.state, State::Done) {
            State::Inline(sink) => {
                let _ = sink.finish();
            }
            State::Threaded(mut rec) => {
                let _ = rec.finish();
            }
            State::Done => {}
        }
    }
}

impl Recorder {
    /// Sends the full block to the recorder thread and takes a free one (waiting if none is free).
    fn hand_over(&mut self) -> Result<(), CliError> {
        let sent = match &self.full_tx {
            Some(tx) => {
                let full = std::mem::take(&mut self.block);
                tx.send(full).is_ok()
            }
            None => false,
        };
        let next = if sent { self.free_rx.recv().ok() } else { None };
        match next {
            Some(b) => {
                self.block = b;
                Ok(())
            }
            // The recorder thread has stopped: it failed; its error tells why.
            None => Err(match self.join() {
                Err(e) => e,
                Ok(_) => CliError::infra("trace recorder stopped early"),
            }),
        }
    }

    fn finish(&mut self) -> Result<TraceOutcome, CliError> {
        if let Some(tx) = self.full_tx.take() {
            if !self.block.is_empty() {
                let _ = tx.send(std::mem::take(&mut self.block));
            }
            // Dropping the sender ends the recorder's loop.
        }
        self.join()
    }

    fn join(&mut self) -> Result<TraceOutcome, CliError> {
        self.full_tx = None;
        match self.worker.take() {
            Some(h) => match h.join() {
                Ok(r) => r,
                Err(_) => Err(CliError::infra("trace recorder thread panicked")),
            },
            None => Err(CliError::infra("trace recorder already joined")),
        }
    }
}

fn recorder_main(
    mut sink: RowSink,
    full_rx: Receiver<Vec<f64>>,
    free_tx: SyncSender<Vec<f64>>,
) -> Result<TraceOutcome, CliError> {
    let ncols = sink.ncols;
    while let Ok(mut block) = full_rx.recv() {
        for row in block.chunks_exact(ncols) {
            sink.row(row)?;
        }
        block.clear();
        // The writer may be gone (finishing): then the block is simply freed.
        let _ = free_tx.send(block);
    }
    sink.finish()
}

#[cfg(test)]
mod tests {
    use super::super::schema::{tick_time_s, Column, CsvKind, TICK_COLUMN, TIME_COLUMN};
    use super::super::{read_trace_csv, trace_schema};
    use super::*;
    use crate::outputs::hash::hash_records_file;

    fn tmp_dir(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("eha-trace-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn schema() -> TraceSchema {
        TraceSchema::new(vec![
            Column::of_kind("t_s", CsvKind::TickTime),
            Column::integer("tick"),
            Column::new("x_jack_m"),
            Column::new("p1_pa"),
            Column::new("wall_exec_ns"),
        ])
        .unwrap()
    }

    /// A row of awkward values: long decimals, tiny and huge magnitudes, negative zero.
    fn row_of(k: u64) -> [f64; 5] {
        let t = tick_time_s(k, 100_000);
        [
            t,
            k as f64,
            0.1 * (k as f64 * 0.37).sin() + 1e-9 * k as f64,
            if k.is_multiple_of(7) {
                -0.0
            } else {
                1.0e5 + 1e-7 * k as f64
            },
            // Wall-clock: varies from run to run, must not matter.
            (k * 1000 + std::process::id() as u64) as f64,
        ]
    }

    fn run(dir: &Path, decimate: u32, threaded: bool, rows: u64, records: bool) -> TraceOutcome {
        let opts = TraceOptions {
            decimate,
            memory_decimate: decimate,
            threaded,
            expected_rows: rows,
            tick_period_ns: Some(100_000),
            ..TraceOptions::default()
        };
        // The test schema has a wall-clock column the run's dictionary does not document.
        let files = TraceFiles {
            columns: None,
            ..TraceFiles::in_dir(dir, records)
        };
        let mut w = TraceWriter::create(schema(), &files, &opts).unwrap();
        for k in 0..rows {
            w.push(&row_of(k)).unwrap();
        }
        w.finish().unwrap()
    }

    #[test]
    fn csv_is_decimated_and_parses_back_to_the_pushed_values() {
        // 2500 rows cross two block boundaries of the threaded recorder and leave a partial block.
        let rows = 2500;
        for threaded in [false, true] {
            let dir = tmp_dir(&format!("csv{threaded}"));
            let out = run(&dir, 10, threaded, rows, false);
            assert_eq!(out.rows, rows);
            assert_eq!(out.csv_rows, 250);
            let text = std::fs::read_to_string(dir.join(TRACE_CSV)).unwrap();
            let mut lines = text.lines();
            assert_eq!(lines.next(), Some("t_s,tick,x_jack_m,p1_pa,wall_exec_ns"));
            let second = lines.next().unwrap();
            assert!(second.starts_with("0.0,0,0.0,-0.0,"), "{second}");
            let back = read_trace_csv(&dir.join(TRACE_CSV)).unwrap();
            assert_eq!(back.len(), 250);
            for (i, k) in (0..rows).step_by(10).enumerate() {
                let r = row_of(k);
                for (j, name) in schema().names().enumerate() {
                    assert_eq!(
                        back.column(name).unwrap()[i].to_bits(),
                        r[j].to_bits(),
                        "tick {k} column {name}"
                    );
                }
            }
            // The memory copy holds the same decimated rows.
            assert_eq!(
                out.data.column("tick").unwrap(),
                back.column("tick").unwrap()
            );
            assert_eq!(out.data.stride_rows(), 10);
            std::fs::remove_dir_all(&dir).unwrap();
        }
    }

    #[test]
    fn hash_ignores_decimation_mode_and_wall_columns_and_matches_the_records() {
        let dir1 = tmp_dir("h1");
        let dir2 = tmp_dir("h2");
        let a = run(&dir1, 10, true, 3000, true);
        let b = run(&dir2, 1, false, 3000, false);
        assert_eq!(a.trace_blake3, b.trace_blake3);
        assert_eq!(a.records_rows, 3000);
        assert_eq!(b.csv_rows, 3000);
        assert_eq!(
            hash_records_file(&dir1.join(RECORDS_BIN)).unwrap(),
            a.trace_blake3
        );
        // Independent computation: BLAKE3 over the LE bytes of the 4 non-wall columns of every row.
        let mut h = blake3::Hasher::new();
        for k in 0..3000 {
            for v in &row_of(k)[..4] {
                h.update(&v.to_le_bytes());
            }
        }
        let expect = h.finalize().to_hex().to_string();
        assert_eq!(a.trace_blake3, expect);
        std::fs::remove_dir_all(&dir1).unwrap();
        std::fs::remove_dir_all(&dir2).unwrap();
    }

    #[test]
    fn wrong_row_length_and_bad_options_are_errors_not_panics() {
        let mut w =
            TraceWriter::create(schema(), &TraceFiles::none(), &TraceOptions::default()).unwrap();
        assert!(w.push(&[1.0, 2.0]).is_err());
        w.push(&row_of(0)).unwrap();
        assert_eq!(w.finish().unwrap().rows, 1);
        let bad = TraceOptions {
            decimate: 0,
            ..TraceOptions::default()
        };
        let e = TraceWriter::create(schema(), &TraceFiles::none(), &bad)
            .err()
            .unwrap();
        assert!(e.to_string().contains("--decimate"));
        let missing = TraceFiles {
            csv: Some(PathBuf::from("/nonexistent-dir-eha/trace.csv")),
            columns: None,
            records: None,
        };
        assert!(TraceWriter::create(schema(), &missing, &TraceOptions::default()).is_err());
    }

    /// The run's schema: trace.csv and trace.columns.json name the same columns in the same order, ticks and
    /// flags print as integers, and t_s is the exact decimal of tick x period.
    #[test]
    fn run_trace_has_a_dictionary_entry_per_column_integers_and_exact_times() {
        let dir = tmp_dir("dict");
        let schema = trace_schema().unwrap();
        let (t_col, k_col) = (
            schema.index_of(TIME_COLUMN).unwrap(),
            schema.index_of(TICK_COLUMN).unwrap(),
        );
        let flag = schema.index_of("command_tick_applied").unwrap();
        let period = 100_000;
        let opts = TraceOptions {
            decimate: 10,
            tick_period_ns: Some(period),
            threaded: false,
            ..TraceOptions::default()
        };
        let mut w =
            TraceWriter::create(schema.clone(), &TraceFiles::in_dir(&dir, false), &opts).unwrap();
        let mut row = vec![0.25; schema.len()];
        for k in 0..20_000_u64 {
            row[t_col] = tick_time_s(k, period);
            row[k_col] = k as f64;
            row[flag] = k as f64 - 1.0;
            w.push(&row).unwrap();
        }
        w.finish().unwrap();
        let text = std::fs::read_to_string(dir.join(TRACE_CSV)).unwrap();
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let dict: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join(TRACE_COLUMNS_JSON)).unwrap())
                .unwrap();
        let documented: Vec<&str> = dict["columns"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| c["name"].as_str().unwrap())
            .collect();
        assert_eq!(header, documented);
        for c in dict["columns"].as_array().unwrap() {
            for key in ["unit", "meaning", "process", "csv"] {
                assert!(!c[key].as_str().unwrap().is_empty(), "{c}: {key}");
            }
        }
        assert_eq!(dict["file"], "trace.csv");
        assert_eq!(dict["tick_period_ns"], 100_000);
        assert_eq!(dict["decimate"], 10);
        assert_eq!(dict["row_rate_hz"], 1000.0);
        assert!(dict["notes"].to_string().contains("not filtered"));
        for (i, line) in lines.enumerate() {
            let v: Vec<&str> = line.split(',').collect();
            let k = 10 * i as u64;
            assert_eq!(v[k_col], k.to_string());
            assert_eq!(v[flag], (k as i64 - 1).to_string());
            let ns = k * period;
            let mut exact = format!("{}.{:09}", ns / 1_000_000_000, ns % 1_000_000_000);
            while exact.ends_with('0') && !exact.ends_with(".0") {
                exact.pop();
            }
            assert_eq!(v[t_col], exact, "tick {k}");
        }
        assert!(text.contains("\n0.99,9900,"));
        // Read back: the recorded values, t_s included.
        let back = read_trace_csv(&dir.join(TRACE_CSV)).unwrap();
        for (i, t) in back.column(TIME_COLUMN).unwrap().iter().enumerate() {
            assert_eq!(t.to_bits(), tick_time_s(10 * i as u64, period).to_bits());
        }
        assert_eq!(schema.columns()[t_col].kind(), CsvKind::TickTime);
        // A schema with an undocumented column cannot write a dictionary.
        let other = TraceSchema::new(vec![Column::new("x_m")]).unwrap();
        assert!(TraceWriter::create(other, &TraceFiles::in_dir(&dir, false), &opts).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
