//! The in-memory copy of a trace, for plots and metrics: [`TraceData`], decimated and column-major, built by
//! a [`super::TraceWriter`] within a bound of rows (when full it drops every other stored row and doubles
//! its stride, so it always covers the whole run, ever more coarsely) or read back from a `trace.csv`
//! ([`super::read_trace_csv`]).

use super::schema::TraceSchema;
use crate::error::CliError;

/// A decimated, column-major copy of a trace in memory, for plots and metrics. Built by a [`super::TraceWriter`]
/// (bounded, see [`super::TraceOptions::max_memory_rows`]) or read back from a `trace.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct TraceData {
    names: Vec<String>,
    columns: Vec<Vec<f64>>,
    /// Full-rate rows between two stored rows.
    stride: u64,
    max_rows: usize,
}

impl TraceData {
    /// An empty copy of `schema`'s columns storing every `stride`th row, at most `max_rows`, with room for
    /// `reserve` rows.
    pub(super) fn with_capacity(
        schema: &TraceSchema,
        stride: u64,
        max_rows: usize,
        reserve: usize,
    ) -> Self {
        TraceData {
            names: schema.names().map(str::to_owned).collect(),
            columns: (0..schema.len())
                .map(|_| Vec::with_capacity(reserve))
                .collect(),
            stride,
            max_rows,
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
        })
    }

    /// Stores row number `index` (of the full-rate trace) if it falls on the stride, thinning when full.
    pub(super) fn push_row(&mut self, index: u64, row: &[f64]) {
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
        assert!(TraceData::from_columns(vec!["a".into()], vec![]).is_err());
        assert!(TraceData::from_columns(
            vec!["a".into(), "b".into()],
            vec![vec![1.0], vec![1.0, 2.0]]
        )
        .is_err());
    }
}
