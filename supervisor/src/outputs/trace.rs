//! The signal trace of a run (DESIGN.md sections 2 and 5): a [`TraceSchema`] of named columns and a
//! [`TraceWriter`] that takes one row of `f64` per tick and
//!
//! - feeds **every** row to the trace hash ([`super::hash`], wall-clock columns left out);
//! - writes `trace.csv` decimated (row `k` is written when `k % decimate == 0`, so one row per tick from tick
//!   0 gives ticks 0, N, 2N, ...; `decimate = 1` writes every tick). The header is the column names, which
//!   carry their unit (`<signal>_<unit>`). Numbers are the shortest digits that parse back (Rust
//!   `str::parse::<f64>`, Python `float`, numpy, pandas) to the identical `f64` (ryu's format, through the
//!   `csv` crate: `0.1`, `-3.25`, `100.0`, `1e-7`, `2.5e20`, `-0.0`, `NaN`, `inf`); integer columns such as
//!   `tick` print as integers (`12345`) when the value is an integer below 2^53 in magnitude;
//! - keeps a decimated in-memory copy ([`TraceData`]) for plots and metrics, bounded by
//!   [`TraceOptions::max_memory_rows`]: when full it drops every other stored row and doubles its stride, so
//!   it always covers the whole run, ever more coarsely (the CSV and the records are never thinned);
//! - optionally writes the full-rate binary records (`records.bin`, [`super::records`]) for replay's
//!   first-divergence search.
//!
//! In the default threaded mode the calling (simulation) thread only copies the row into a preallocated block
//! of [`BLOCK_ROWS`] rows and hands full blocks to a recorder thread through bounded channels of recycled
//! blocks, so a tick costs a copy and no allocation; hashing, formatting and I/O run on the recorder thread.
//! When the recorder falls behind, [`TraceWriter::push`] waits for a free block: nothing is ever dropped.
//! The inline mode does all the work on the calling thread.

// Generic output machinery: some of it serves commands not wired yet (replay's divergence search, the
// benches' latency plots, reading traces back). Remove this allow once they are.
#![allow(dead_code)]

use std::fs::File;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender};
use std::thread::JoinHandle;

use serde::ser::{Serialize, SerializeSeq, Serializer};

use super::hash::TraceHasher;
use super::records::RecordsWriter;
use crate::error::CliError;

/// Prefix of the columns that hold wall-clock data (times, timing measurements): recorded, never hashed.
pub const WALL_PREFIX: &str = "wall_";
/// Default CSV decimation: every 10th tick, i.e. 1 kHz at the 10 kHz tick.
pub const DEFAULT_DECIMATE: u32 = 10;
/// Default bound of the in-memory copy, in rows (at 50 columns, 200 MB; 500 s of a run at 1 kHz).
pub const DEFAULT_MAX_MEMORY_ROWS: usize = 500_000;
/// File name of the decimated CSV trace in a run directory.
pub const TRACE_CSV: &str = "trace.csv";
/// File name of the full-rate binary records in a run directory.
pub const RECORDS_BIN: &str = "records.bin";
/// Rows per block handed from the simulation thread to the recorder thread.
pub const BLOCK_ROWS: usize = 1024;
/// Blocks in circulation between the two threads (one being filled, the others queued or free).
const BLOCKS_IN_FLIGHT: usize = 4;

/// One column of a trace: a name `<signal>_<unit>` (or `tick`), whether it holds wall-clock data (exactly
/// when the name starts with [`WALL_PREFIX`]) and whether it prints as an integer in the CSV.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Column {
    name: String,
    wall: bool,
    integer: bool,
}

impl Column {
    /// A column printed as a decimal number; wall-clock iff `name` starts with `wall_`.
    pub fn new(name: impl Into<String>) -> Column {
        let name = name.into();
        let wall = name.starts_with(WALL_PREFIX);
        Column {
            name,
            wall,
            integer: false,
        }
    }

    /// A column holding integers (`tick`, counters): printed without a decimal point in the CSV when the
    /// value is an integer below 2^53 in magnitude (any other value prints as a float, so nothing is lost).
    pub fn integer(name: impl Into<String>) -> Column {
        Column {
            integer: true,
            ..Column::new(name)
        }
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    /// True for wall-clock columns, which are recorded but left out of the trace hash.
    pub fn is_wall(&self) -> bool {
        self.wall
    }

    pub fn is_integer(&self) -> bool {
        self.integer
    }
}

/// The ordered columns of a trace. Row values are given in this order; the hash follows it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TraceSchema {
    columns: Vec<Column>,
}

impl TraceSchema {
    /// Checks the columns: at least one; names non-empty, of `a-z 0-9 _`, starting with a letter, at most
    /// 255 bytes, unique; the wall flag agrees with the `wall_` prefix.
    pub fn new(columns: Vec<Column>) -> Result<TraceSchema, CliError> {
        if columns.is_empty() {
            return Err(CliError::infra("trace schema: no columns"));
        }
        for (i, c) in columns.iter().enumerate() {
            let ok_chars = c
                .name
                .bytes()
                .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'_');
            let starts_letter = c
                .name
                .bytes()
                .next()
                .is_some_and(|b| b.is_ascii_lowercase());
            if !ok_chars || !starts_letter || c.name.len() > 255 {
                return Err(CliError::infra(format!(
                    "trace schema: column {i} name {:?}: expected 1 to 255 characters of a-z 0-9 _ \
                     starting with a letter",
                    c.name
                )));
            }
            if c.wall != c.name.starts_with(WALL_PREFIX) {
                return Err(CliError::infra(format!(
                    "trace schema: column {:?}: wall-clock columns, and only they, are named wall_...",
                    c.name
                )));
            }
            if columns[..i].iter().any(|o| o.name == c.name) {
                return Err(CliError::infra(format!(
                    "trace schema: column {:?} appears twice",
                    c.name
                )));
            }
        }
        Ok(TraceSchema { columns })
    }

    /// Number of columns (values per row).
    pub fn len(&self) -> usize {
        self.columns.len()
    }

    /// Never true for a schema made by [`TraceSchema::new`] (kept for clippy's `len_without_is_empty`).
    pub fn is_empty(&self) -> bool {
        self.columns.is_empty()
    }

    pub fn columns(&self) -> &[Column] {
        &self.columns
    }

    pub fn names(&self) -> impl Iterator<Item = &str> + '_ {
        self.columns.iter().map(|c| c.name.as_str())
    }

    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c.name == name)
    }

    /// Columns that enter the hash (all but the wall-clock ones).
    pub fn hashed_len(&self) -> usize {
        self.columns.iter().filter(|c| !c.wall).count()
    }

    /// The CSV header line (without the newline): the names, comma-separated.
    pub fn csv_header(&self) -> String {
        let mut s = String::new();
        for (i, c) in self.columns.iter().enumerate() {
            if i > 0 {
                s.push(',');
            }
            s.push_str(&c.name);
        }
        s
    }
}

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
}

impl Default for TraceOptions {
    fn default() -> Self {
        TraceOptions {
            decimate: DEFAULT_DECIMATE,
            memory_decimate: DEFAULT_DECIMATE,
            max_memory_rows: DEFAULT_MAX_MEMORY_ROWS,
            expected_rows: 0,
            threaded: true,
        }
    }
}

/// Where a [`TraceWriter`] writes; `None` leaves that output out.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct TraceFiles {
    pub csv: Option<PathBuf>,
    pub records: Option<PathBuf>,
}

impl TraceFiles {
    /// `dir/trace.csv`, and `dir/records.bin` when `records` is set.
    pub fn in_dir(dir: &Path, records: bool) -> TraceFiles {
        TraceFiles {
            csv: Some(dir.join(TRACE_CSV)),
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
    /// The trace hash of DESIGN.md section 2, lowercase hex.
    pub trace_sha256: String,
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

/// Hash, CSV, records and memory copy of one trace: the work per row.
struct RowSink {
    ncols: usize,
    integer: Vec<bool>,
    /// The current row as little-endian bytes, for the hash and the records.
    bytes: Vec<u8>,
    hasher: TraceHasher,
    csv: Option<CsvOut>,
    records: Option<RecordsWriter>,
    memory: TraceData,
    memory_decimate: u64,
    rows: u64,
}

struct CsvOut {
    path: PathBuf,
    w: csv::Writer<File>,
    decimate: u64,
    rows: u64,
}

impl RowSink {
    fn create(
        schema: TraceSchema,
        files: &TraceFiles,
        opts: &TraceOptions,
    ) -> Result<RowSink, CliError> {
        let ncols = schema.len();
        let csv = match &files.csv {
            Some(path) => {
                let f = File::create(path).map_err(|e| io_error(path, "cannot create", &e))?;
                let mut w = csv_writer(f);
                w.write_record(schema.names())
                    .map_err(|e| csv_error(path, &e))?;
                Some(CsvOut {
                    path: path.clone(),
                    w,
                    decimate: u64::from(opts.decimate),
                    rows: 0,
                })
            }
            None => None,
        };
        let records = match &files.records {
            Some(path) => Some(RecordsWriter::create(path, &schema)?),
            None => None,
        };
        let memory_decimate = u64::from(opts.memory_decimate);
        let reserve = if opts.expected_rows == 0 {
            0
        } else {
            usize::try_from(opts.expected_rows.div_ceil(memory_decimate))
                .unwrap_or(usize::MAX)
                .min(opts.max_memory_rows)
        };
        let memory =
            TraceData::with_capacity(&schema, memory_decimate, opts.max_memory_rows, reserve);
        Ok(RowSink {
            ncols,
            integer: schema.columns().iter().map(Column::is_integer).collect(),
            bytes: vec![0; 8 * ncols],
            hasher: TraceHasher::new(&schema),
            csv,
            records,
            memory,
            memory_decimate,
            rows: 0,
        })
    }

    fn row(&mut self, row: &[f64]) -> Result<(), CliError> {
        for (b, v) in self.bytes.chunks_exact_mut(8).zip(row) {
            b.copy_from_slice(&v.to_le_bytes());
        }
        self.hasher.update_row_le_bytes(&self.bytes);
        if let Some(r) = &mut self.records {
            r.write_row_le_bytes(&self.bytes)?;
        }
        if let Some(c) = &mut self.csv {
            if self.rows.is_multiple_of(c.decimate) {
                c.write_row(row, &self.integer)?;
            }
        }
        if self.rows.is_multiple_of(self.memory_decimate) {
            self.memory.push_row(self.rows, row);
        }
        self.rows += 1;
        Ok(())
    }

    fn finish(self) -> Result<TraceOutcome, CliError> {
        let csv_rows = match self.csv {
            Some(mut c) => {
                c.w.flush()
                    .map_err(|e| io_error(&c.path, "cannot write", &e))?;
                c.rows
            }
            None => 0,
        };
        let records_rows = match self.records {
            Some(r) => r.finish()?,
            None => 0,
        };
        Ok(TraceOutcome {
            trace_sha256: self.hasher.finish_hex(),
            rows: self.rows,
            csv_rows,
            records_rows,
            data: self.memory,
        })
    }
}

impl CsvOut {
    fn write_row(&mut self, row: &[f64], integer: &[bool]) -> Result<(), CliError> {
        self.w
            .serialize(CsvRow { row, integer })
            .map_err(|e| csv_error(&self.path, &e))?;
        self.rows += 1;
        Ok(())
    }
}

/// The CSV writer of traces: no quoting is ever needed (names are `a-z 0-9 _`, values numbers), `\n` line
/// ends, a 64 KiB buffer.
fn csv_writer<W: std::io::Write>(w: W) -> csv::Writer<W> {
    csv::WriterBuilder::new()
        .has_headers(false)
        .terminator(csv::Terminator::Any(b'\n'))
        .buffer_capacity(1 << 16)
        .from_writer(w)
}

/// Largest magnitude below which every integer is an exact `f64` (2^53).
const EXACT_INT_LIMIT: f64 = 9_007_199_254_740_992.0;

/// One CSV row: integer columns as `i64` when exact, everything else as `f64` (which csv prints with ryu).
struct CsvRow<'a> {
    row: &'a [f64],
    integer: &'a [bool],
}

impl Serialize for CsvRow<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut seq = s.serialize_seq(Some(self.row.len()))?;
        for (&v, &int) in self.row.iter().zip(self.integer) {
            if int && v.fract() == 0.0 && v.abs() < EXACT_INT_LIMIT {
                seq.serialize_element(&(v as i64))?;
            } else {
                seq.serialize_element(&v)?;
            }
        }
        seq.end()
    }
}

fn io_error(path: &Path, what: &str, e: &std::io::Error) -> CliError {
    CliError::infra(format!("{}: {what}: {e}", path.display()))
}

fn csv_error(path: &Path, e: &csv::Error) -> CliError {
    CliError::infra(format!("{}: cannot write: {e}", path.display()))
}

/// A decimated, column-major copy of a trace in memory, for plots and metrics. Built by a [`TraceWriter`]
/// (bounded, see [`TraceOptions::max_memory_rows`]) or read back from a `trace.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct TraceData {
    names: Vec<String>,
    columns: Vec<Vec<f64>>,
    /// Full-rate rows between two stored rows.
    stride: u64,
    max_rows: usize,
    thinned: u32,
}

impl TraceData {
    fn with_capacity(schema: &TraceSchema, stride: u64, max_rows: usize, reserve: usize) -> Self {
        TraceData {
            names: schema.names().map(str::to_owned).collect(),
            columns: (0..schema.len())
                .map(|_| Vec::with_capacity(reserve))
                .collect(),
            stride,
            max_rows,
            thinned: 0,
        }
    }

    /// A copy from named columns of equal length (stride 1, unbounded).
    pub fn from_columns(names: Vec<String>, columns: Vec<Vec<f64>>) -> Result<Self, CliError> {
        if names.len() != columns.len() {
            return Err(CliError::infra(format!(
                "trace data: {} names for {} columns",
                names.len(),
                columns.len()
            )));
        }
        if let Some(first) = columns.first() {
            if let Some((i, c)) = columns
                .iter()
                .enumerate()
                .find(|(_, c)| c.len() != first.len())
            {
                return Err(CliError::infra(format!(
                    "trace data: column {:?} has {} rows, {:?} has {}",
                    names[i],
                    c.len(),
                    names[0],
                    first.len()
                )));
            }
        }
        Ok(TraceData {
            names,
            columns,
            stride: 1,
            max_rows: usize::MAX,
            thinned: 0,
        })
    }

    /// Stores row number `index` (of the full-rate trace) if it falls on the stride, thinning when full.
    fn push_row(&mut self, index: u64, row: &[f64]) {
        if !index.is_multiple_of(self.stride) {
            return;
        }
        if self.len() >= self.max_rows {
            self.thin();
            if !index.is_multiple_of(self.stride) {
                return;
            }
        }
        for (c, &v) in self.columns.iter_mut().zip(row) {
            c.push(v);
        }
    }

    /// Keeps every other stored row (those on the doubled stride).
    fn thin(&mut self) {
        for c in &mut self.columns {
            let kept = c.len().div_ceil(2);
            for i in 0..kept {
                c[i] = c[2 * i];
            }
            c.truncate(kept);
        }
        self.stride = self.stride.saturating_mul(2);
        self.thinned += 1;
    }

    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// The values of a column, oldest first, or `None` if there is no such column.
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        self.names
            .iter()
            .position(|n| n == name)
            .map(|i| self.columns[i].as_slice())
    }

    /// Stored rows.
    pub fn len(&self) -> usize {
        self.columns.first().map_or(0, Vec::len)
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Full-rate rows between two stored rows (the memory decimation, doubled at each thinning).
    pub fn stride_rows(&self) -> u64 {
        self.stride
    }

    /// How many times the copy was thinned by 2 because it reached its bound.
    pub fn thinned(&self) -> u32 {
        self.thinned
    }
}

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
    let mut columns: Vec<Vec<f64>> = vec![Vec::new(); names.len()];
    for (i, line) in lines.enumerate() {
        let line = line.map_err(|e| CliError::invalid(format!("{}: {e}", path.display())))?;
        if line.trim().is_empty() {
            continue;
        }
        let mut n = 0;
        for (j, field) in line.split(',').enumerate() {
            let v: f64 = field.trim().parse().map_err(|_| {
                CliError::invalid(format!(
                    "{}: line {}: column {}: {field:?} is not a number",
                    path.display(),
                    i + 2,
                    names.get(j).map_or("?", String::as_str)
                ))
            })?;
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
    use crate::outputs::hash::hash_records_file;

    fn tmp_dir(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("eha-trace-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn schema() -> TraceSchema {
        TraceSchema::new(vec![
            Column::new("t_s"),
            Column::integer("tick"),
            Column::new("x_jack_m"),
            Column::new("p1_pa"),
            Column::new("wall_exec_ns"),
        ])
        .unwrap()
    }

    /// A row of awkward values: long decimals, tiny and huge magnitudes, negative zero.
    fn row_of(k: u64) -> [f64; 5] {
        let t = k as f64 * 1e-4;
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

    #[test]
    fn schema_rejects_bad_names_duplicates_and_wall_flag_mismatch() {
        assert!(TraceSchema::new(vec![]).is_err());
        assert!(TraceSchema::new(vec![Column::new("X_m")]).is_err());
        assert!(TraceSchema::new(vec![Column::new("1a")]).is_err());
        assert!(TraceSchema::new(vec![Column::new("a,b")]).is_err());
        assert!(TraceSchema::new(vec![Column::new("a_m"), Column::new("a_m")]).is_err());
        let forged = Column {
            name: "x_m".into(),
            wall: true,
            integer: false,
        };
        assert!(TraceSchema::new(vec![forged]).is_err());
        let s = schema();
        assert_eq!(s.len(), 5);
        assert_eq!(s.hashed_len(), 4);
        assert!(s.columns()[4].is_wall());
        assert_eq!(s.index_of("p1_pa"), Some(3));
        assert_eq!(s.csv_header(), "t_s,tick,x_jack_m,p1_pa,wall_exec_ns");
    }

    #[test]
    fn csv_values_round_trip_exactly() {
        let values = [
            0.0,
            -0.0,
            0.1,
            1.0 / 3.0,
            -2.5e-12,
            1e-5,
            9.99999e-6,
            123_456_789.123_456_79,
            1e16,
            f64::MAX,
            f64::MIN_POSITIVE,
            5e-324,
            std::f64::consts::PI,
        ];
        let text = |row: &[f64], integer: &[bool]| {
            let mut w = csv_writer(Vec::new());
            w.serialize(CsvRow { row, integer }).unwrap();
            String::from_utf8(w.into_inner().unwrap()).unwrap()
        };
        let line = text(&values, &[false; 13]);
        let fields: Vec<&str> = line.trim_end_matches('\n').split(',').collect();
        assert_eq!(fields.len(), values.len(), "{line}");
        for (v, s) in values.iter().zip(&fields) {
            let back: f64 = s.parse().unwrap();
            assert_eq!(back.to_bits(), v.to_bits(), "{v:e} printed as {s}");
            assert!(s.len() <= 24, "{s} too long");
        }
        assert_eq!(fields[2], "0.1");
        assert_eq!(
            text(&[12345.0, 0.5, -7.0, 1e300, f64::NAN], &[true; 5]),
            "12345,0.5,-7,1e300,NaN\n"
        );
        assert_eq!(text(&[3.0, f64::INFINITY], &[false; 2]), "3.0,inf\n");
    }

    fn run(dir: &Path, decimate: u32, threaded: bool, rows: u64, records: bool) -> TraceOutcome {
        let opts = TraceOptions {
            decimate,
            memory_decimate: decimate,
            threaded,
            expected_rows: rows,
            ..TraceOptions::default()
        };
        let mut w =
            TraceWriter::create(schema(), &TraceFiles::in_dir(dir, records), &opts).unwrap();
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
                for (j, name) in back.names().iter().enumerate() {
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
        assert_eq!(a.trace_sha256, b.trace_sha256);
        assert_eq!(a.records_rows, 3000);
        assert_eq!(b.csv_rows, 3000);
        assert_eq!(
            hash_records_file(&dir1.join(RECORDS_BIN)).unwrap(),
            a.trace_sha256
        );
        // Independent computation: SHA-256 over the LE bytes of the 4 non-wall columns of every row.
        use sha2::{Digest, Sha256};
        let mut h = Sha256::new();
        for k in 0..3000 {
            for v in &row_of(k)[..4] {
                h.update(v.to_le_bytes());
            }
        }
        let expect: String = h.finalize().iter().map(|b| format!("{b:02x}")).collect();
        assert_eq!(a.trace_sha256, expect);
        std::fs::remove_dir_all(&dir1).unwrap();
        std::fs::remove_dir_all(&dir2).unwrap();
    }

    #[test]
    fn memory_copy_is_bounded_and_thinned_evenly() {
        let opts = TraceOptions {
            decimate: 1,
            memory_decimate: 1,
            max_memory_rows: 100,
            threaded: false,
            ..TraceOptions::default()
        };
        let mut w = TraceWriter::create(schema(), &TraceFiles::none(), &opts).unwrap();
        for k in 0..1000 {
            w.push(&row_of(k)).unwrap();
        }
        let out = w.finish().unwrap();
        let ticks = out.data.column("tick").unwrap();
        assert!(ticks.len() <= 100);
        // 1000 rows into 100: thinned 4 times (stride 16), evenly spaced from tick 0.
        assert_eq!(out.data.thinned(), 4);
        assert_eq!(out.data.stride_rows(), 16);
        let expect: Vec<f64> = (0..1000).step_by(16).map(|k| k as f64).collect();
        assert_eq!(ticks, expect.as_slice());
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
            records: None,
        };
        assert!(TraceWriter::create(schema(), &missing, &TraceOptions::default()).is_err());
    }

    #[test]
    fn read_trace_csv_names_the_bad_field() {
        let dir = tmp_dir("bad");
        let p = dir.join("t.csv");
        std::fs::write(&p, "t_s,x_m\n0,1\n0.1,oops\n").unwrap();
        let e = read_trace_csv(&p).unwrap_err().to_string();
        assert!(e.contains("line 3") && e.contains("x_m"), "{e}");
        std::fs::write(&p, "t_s,x_m\n0,1,2\n").unwrap();
        assert!(read_trace_csv(&p).is_err());
        std::fs::write(&p, "t_s,x_m\n0\n").unwrap();
        assert!(read_trace_csv(&p).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// Cost of recording and hashing one tick of a 50-column trace (DESIGN.md section 8 budget: 500 ns).
    /// Prints the figures (`cargo test --release -p supervisor -- --nocapture record_cost`); asserts only
    /// that the hash does not depend on the mode. Each push is timed on its own, between rounds of about
    /// 1.5 us of stand-in simulation work (the plant's and controller's budgets), so that the threaded
    /// recorder is measured as a simulation would see it: it keeps up, and the calling thread pays the copy.
    #[test]
    fn record_cost_per_tick_50_columns() {
        use std::time::Instant;
        let cols: Vec<Column> = std::iter::once(Column::integer("tick"))
            .chain((1..50).map(|i| Column::new(format!("s{i}_x"))))
            .collect();
        let schema = TraceSchema::new(cols).unwrap();
        let rows: u64 = if cfg!(debug_assertions) {
            20_000
        } else {
            200_000
        };
        let mut row = vec![0.0_f64; 50];
        // Cheap to generate, yet full-length decimals as a simulation's values are.
        let fill = |row: &mut [f64], k: u64| {
            row[0] = k as f64;
            for (i, v) in row.iter_mut().enumerate().skip(1) {
                *v = 1e5 + (k * i as u64) as f64 * 1.234_567_8e-3;
            }
        };
        // Stand-in for a simulation step: a dependent chain of multiply-adds.
        let work = |n: u32| {
            let mut x = 1.000_000_1_f64;
            for _ in 0..n {
                x = std::hint::black_box(x * 1.000_000_01 + 1e-9);
            }
            x
        };
        let calib = Instant::now();
        std::hint::black_box(work(1_000_000));
        let work_n = (1_000_000.0 * 1500.0 / calib.elapsed().as_nanos().max(1) as f64) as u32;
        let timer = {
            let t = Instant::now();
            for _ in 0..1000 {
                std::hint::black_box(Instant::now());
            }
            t.elapsed().as_nanos() as f64 / 1000.0
        };
        let mut hashes = Vec::new();
        for (threaded, records) in [(false, false), (false, true), (true, true)] {
            let dir = tmp_dir(&format!("cost{threaded}{records}"));
            let opts = TraceOptions {
                threaded,
                expected_rows: rows,
                ..TraceOptions::default()
            };
            let mut w =
                TraceWriter::create(schema.clone(), &TraceFiles::in_dir(&dir, records), &opts)
                    .unwrap();
            let mut in_push = std::time::Duration::ZERO;
            let t0 = Instant::now();
            for k in 0..rows {
                fill(&mut row, k);
                std::hint::black_box(work(work_n));
                let t = Instant::now();
                w.push(&row).unwrap();
                in_push += t.elapsed();
            }
            let loop_s = t0.elapsed().as_secs_f64();
            let t1 = Instant::now();
            let out = w.finish().unwrap();
            let finish_ms = t1.elapsed().as_secs_f64() * 1e3;
            println!(
                "trace record cost, 50 columns, csv 1/10, records {records}, threaded {threaded}: \
                 {:.0} ns/tick in push on the calling thread (timer overhead {timer:.0} ns subtracted); \
                 loop {:.0} ns/tick with {work_n} work steps; finish {finish_ms:.1} ms",
                in_push.as_nanos() as f64 / rows as f64 - timer,
                loop_s * 1e9 / rows as f64,
            );
            hashes.push(out.trace_sha256);
            std::fs::remove_dir_all(&dir).unwrap();
        }
        assert!(hashes.windows(2).all(|w| w[0] == w[1]));
    }
}
