//! The work per row of a trace ([`RowSink`]), on the recorder thread or inline: every row into the hash and
//! `records.bin`, every `decimate`th into `trace.csv` ([`super::csv_format`]) and every `memory_decimate`th
//! into the in-memory copy ([`super::memory`]). Creating a sink creates its files: the CSV header and the
//! column dictionary ([`super::dictionary`]) are written at once.

use std::fs::File;
use std::path::{Path, PathBuf};

use super::csv_format::{csv_writer, RowFormat};
use super::dictionary::write_dictionary;
use super::memory::TraceData;
use super::schema::TraceSchema;
use super::writer::{TraceFiles, TraceOptions, TraceOutcome};
use crate::error::CliError;
use crate::outputs::hash::TraceHasher;
use crate::outputs::records::RecordsWriter;

/// Hash, CSV, records and memory copy of one trace: the work per row.
pub(super) struct RowSink {
    pub(super) ncols: usize,
    format: RowFormat,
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
    pub(super) fn create(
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
                if let Some(columns) = &files.columns {
                    write_dictionary(columns, path, &schema, opts)?;
                }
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
            format: RowFormat::new(&schema, opts.tick_period_ns),
            bytes: vec![0; 8 * ncols],
            hasher: TraceHasher::new(&schema),
            csv,
            records,
            memory,
            memory_decimate,
            rows: 0,
        })
    }

    pub(super) fn row(&mut self, row: &[f64]) -> Result<(), CliError> {
        for (b, v) in self.bytes.chunks_exact_mut(8).zip(row) {
            b.copy_from_slice(&v.to_le_bytes());
        }
        self.hasher.update_row_le_bytes(&self.bytes);
        if let Some(r) = &mut self.records {
            r.write_row_le_bytes(&self.bytes)?;
        }
        if let Some(c) = &mut self.csv {
            if self.rows.is_multiple_of(c.decimate) {
                c.write_row(row, &self.format)?;
            }
        }
        if self.rows.is_multiple_of(self.memory_decimate) {
            self.memory.push_row(self.rows, row);
        }
        self.rows += 1;
        Ok(())
    }

    pub(super) fn finish(self) -> Result<TraceOutcome, CliError> {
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
            trace_blake3: self.hasher.finish_hex(),
            rows: self.rows,
            csv_rows,
            records_rows,
            data: self.memory,
        })
    }
}

impl CsvOut {
    fn write_row(&mut self, row: &[f64], format: &RowFormat) -> Result<(), CliError> {
        self.w
            .serialize(format.row(row))
            .map_err(|e| csv_error(&self.path, &e))?;
        self.rows += 1;
        Ok(())
    }
}

fn io_error(path: &Path, what: &str, e: &std::io::Error) -> CliError {
    CliError::infra(format!("{}: {what}: {e}", path.display()))
}

fn csv_error(path: &Path, e: &csv::Error) -> CliError {
    CliError::infra(format!("{}: cannot write: {e}", path.display()))
}
