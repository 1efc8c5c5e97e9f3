//! The in-memory copy of a trace, for plots and metrics: [`TraceData`], decimated, built by a
//! [`super::TraceWriter`] within a bound of rows (when full it drops every other stored row and doubles its
//! stride, so it always covers the whole run, ever more coarsely) or read back from a `trace.csv`
//! ([`super::read_trace_csv`]).
//!
//! Stored row-major: the recorder thread appends a row with one copy (at 10 kHz with 68 columns it pushed
//! into 68 vectors a tick, the costliest thing on that thread: docs/DESIGN.md section 8). A column is gathered
//! from the rows the first time it is asked for, and kept: the report and the plots read a few dozen columns,
//! once each, after the run.

use std::cell::{Cell, OnceCell};

use super::schema::TraceSchema;
use crate::error::CliError;

/// A decimated copy of a trace in memory, for plots and metrics. Built by a [`super::TraceWriter`] (bounded,
/// see [`super::TraceOptions::max_memory_rows`]) or read back from a `trace.csv`.
#[derive(Debug, Clone)]
pub struct TraceData {
    names: Vec<String>,
    /// The stored rows, one after the other, `names.len()` values each.
    rows: Vec<f64>,
    /// Each column, gathered from `rows` on first use.
    columns: Vec<OnceCell<Vec<f64>>>,
    /// Some column was gathered: a row pushed after that clears them.
    gathered: Cell<bool>,
    /// Full-rate rows between two stored rows.
    stride: u64,
    max_rows: usize,
}

/// Equal names and values (whichever columns were gathered).
impl PartialEq for TraceData {
    fn eq(&self, other: &Self) -> bool {
        self.names == other.names
            && self.stride == other.stride
            && self.max_rows == other.max_rows
            && self.rows.len() == other.rows.len()
            && self
                .rows
                .iter()
                .zip(&other.rows)
                .all(|(a, b)| a.to_bits() == b.to_bits())
    }
}

impl TraceData {
    /// An empty copy of `schema`'s rows, keeping every `stride`th row offered, at most `max_rows`, with room
    /// for `reserve` rows.
    pub(super) fn with_capacity(
        schema: &TraceSchema,
        stride: u64,
        max_rows: usize,
        reserve: usize,
    ) -> Self {
        let ncols = schema.len();
        TraceData {
            names: schema.names().map(str::to_owned).collect(),
            rows: Vec::with_capacity(reserve.saturating_mul(ncols)),
            columns: vec![OnceCell::new(); ncols],
            gathered: Cell::new(false),
            stride,
            max_rows,
        }
    }

    /// A copy made of whole columns (as read back from a file): every column as long as the first.
    pub fn from_columns(names: Vec<String>, columns: Vec<Vec<f64>>) -> Result<Self, CliError> {
        if names.len() != columns.len() {
            return Err(CliError::infra(format!(
                "trace data: {} names for {} columns",
                names.len(),
                columns.len()
            )));
        }
        let len = columns.first().map_or(0, Vec::len);
        if let Some((i, c)) = columns.iter().enumerate().find(|(_, c)| c.len() != len) {
            return Err(CliError::infra(format!(
                "trace data: column {:?} has {} rows, {:?} has {}",
                names[i],
                c.len(),
                names[0],
                len
            )));
        }
        let mut rows = Vec::with_capacity(len * columns.len());
        for r in 0..len {
            rows.extend(columns.iter().map(|c| c[r]));
        }
        Ok(TraceData {
            names,
            rows,
            columns: columns.into_iter().map(OnceCell::from).collect(),
            gathered: Cell::new(true),
            stride: 1,
            max_rows: usize::MAX,
        })
    }

    /// Offers full-rate row `index`: kept if it falls on the stride (after thinning, when full). The row has
    /// a value per column; allocates nothing while below the reserved rows.
    pub(super) fn push_row(&mut self, index: u64, row: &[f64]) {
        debug_assert_eq!(row.len(), self.names.len());
        if !index.is_multiple_of(self.stride) {
            return;
        }
        if self.gathered.replace(false) {
            self.columns.iter_mut().for_each(|c| drop(c.take()));
        }
        if self.len() >= self.max_rows {
            self.thin();
            if !index.is_multiple_of(self.stride) {
                return;
            }
        }
        self.rows.extend_from_slice(row);
    }

    /// Keeps every other stored row (the first among them), doubling the stride.
    fn thin(&mut self) {
        let ncols = self.names.len();
        let kept = self.len().div_ceil(2);
        for i in 0..kept {
            self.rows
                .copy_within(2 * i * ncols..(2 * i + 1) * ncols, i * ncols);
        }
        self.rows.truncate(kept * ncols);
        self.stride = self.stride.saturating_mul(2);
    }

    /// The column called `name`, one value per stored row.
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        let i = self.names.iter().position(|n| n == name)?;
        let ncols = self.names.len();
        self.gathered.set(true);
        let gathered = self.columns[i]
            .get_or_init(|| self.rows.iter().skip(i).step_by(ncols).copied().collect());
        Some(gathered.as_slice())
    }

    /// Stored rows.
    pub fn len(&self) -> usize {
        self.rows.len() / self.names.len().max(1)
    }

    /// Whether no row is stored.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Full-rate rows between two stored rows (the memory decimation, doubled at each thinning): how the
    /// tests map a stored row back to its tick.
    #[cfg(test)]
    pub fn stride_rows(&self) -> u64 {
        self.stride
    }
}

#[cfg(test)]
mod tests {
    use super::super::schema::Column;
    use super::*;

    #[test]
    fn memory_copy_is_bounded_and_thinned_evenly() {
        let schema = TraceSchema::new(vec![Column::integer("tick"), Column::new("x_m")]).unwrap();
        let mut d = TraceData::with_capacity(&schema, 1, 100, 0);
        for k in 0..1000_u64 {
            d.push_row(k, &[k as f64, 0.5 * k as f64]);
        }
        let ticks = d.column("tick").unwrap();
        assert!(ticks.len() <= 100);
        // 1000 rows into 100: thinned 4 times (stride 16), evenly spaced from tick 0.
        assert_eq!(d.stride_rows(), 16);
        let expect: Vec<f64> = (0..1000).step_by(16).map(|k| k as f64).collect();
        assert_eq!(ticks, expect.as_slice());
        // A row pushed after a column was read shows in it.
        let n = d.len();
        d.push_row(1008, &[1008.0, 504.0]);
        assert_eq!(d.column("x_m").unwrap().len(), n + 1);
        assert_eq!(d.column("x_m").unwrap()[n], 504.0);
        assert!(TraceData::from_columns(vec!["a".into()], vec![]).is_err());
        assert!(TraceData::from_columns(
            vec!["a".into(), "b".into()],
            vec![vec![1.0], vec![1.0, 2.0]]
        )
        .is_err());
    }
}
