//! The columns of a trace: a [`Column`] is a name `<signal>_<unit>` (or `tick`), whether it holds
//! wall-clock data (exactly when the name starts with [`WALL_PREFIX`]; recorded, never hashed) and how the
//! CSV prints it ([`CsvKind`]); a [`TraceSchema`] is their checked order, the order of every row's values
//! and of the hash. The time of tick k, [`tick_time_s`], is the one formula every mode records in `t_s`.

use crate::error::CliError;

/// Prefix of the columns that hold wall-clock data (times, timing measurements): recorded, never hashed.
pub const WALL_PREFIX: &str = "wall_";
/// The column of the tick index k.
pub const TICK_COLUMN: &str = "tick";
/// The column of the time of tick k, [`tick_time_s`].
pub const TIME_COLUMN: &str = "t_s";

/// The time of tick `k`, s: the one formula every mode uses for the `t_s` column (it is hashed).
#[inline]
pub fn tick_time_s(k: u64, period_ns: u64) -> f64 {
    k as f64 * period_ns as f64 * 1e-9
}

/// How the CSV prints a column (the recorded `f64`, hashed and in `records.bin`, is the same for all).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CsvKind {
    /// The shortest decimal that parses back to the identical `f64`.
    Float,
    /// An integer (ticks, flags, codes, masks) when the value is one below 2^53 in magnitude; otherwise
    /// (NaN) as a float, so nothing is lost.
    Integer,
    /// The time of the row's tick, [`tick_time_s`]: printed as the exact decimal of tick x period when the
    /// writer knows the period and the value is that formula's; otherwise as a float.
    TickTime,
}

/// One column of a trace; see the module documentation.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Column {
    name: String,
    wall: bool,
    kind: CsvKind,
}

impl Column {
    /// A column printed as a decimal number; wall-clock iff `name` starts with `wall_`.
    pub fn new(name: impl Into<String>) -> Column {
        Column::of_kind(name, CsvKind::Float)
    }

    /// A column holding integers (`tick`, flags, codes): see [`CsvKind::Integer`].
    pub fn integer(name: impl Into<String>) -> Column {
        Column::of_kind(name, CsvKind::Integer)
    }

    /// A column printed as `kind` says; wall-clock iff `name` starts with `wall_`.
    pub fn of_kind(name: impl Into<String>, kind: CsvKind) -> Column {
        let name = name.into();
        let wall = name.starts_with(WALL_PREFIX);
        Column { name, wall, kind }
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    /// True for wall-clock columns, which are recorded but left out of the trace hash.
    pub fn is_wall(&self) -> bool {
        self.wall
    }

    /// True for [`CsvKind::Integer`] columns (`records.bin` flags them).
    pub fn is_integer(&self) -> bool {
        self.kind == CsvKind::Integer
    }

    pub fn kind(&self) -> CsvKind {
        self.kind
    }
}

/// The ordered columns of a trace. Row values are given in this order; the hash follows it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TraceSchema {
    columns: Vec<Column>,
}

impl TraceSchema {
    /// Checks the columns: at least one; names non-empty, of `a-z 0-9 _`, starting with a letter, at most
    /// 255 bytes, unique; the wall flag agrees with the `wall_` prefix; a [`CsvKind::TickTime`] column only
    /// with an integer [`TICK_COLUMN`].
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
        let tick_is_integer = columns
            .iter()
            .any(|c| c.name == TICK_COLUMN && c.kind == CsvKind::Integer);
        if let Some(c) = columns.iter().find(|c| c.kind == CsvKind::TickTime) {
            if !tick_is_integer {
                return Err(CliError::infra(format!(
                    "trace schema: column {:?} is the time of the tick, but there is no integer column {TICK_COLUMN:?}",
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

    /// Whether the schema has no column (never, for a built schema: `new` refuses an empty list).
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
}

#[cfg(test)]
mod tests {
    use super::*;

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
            kind: CsvKind::Float,
        };
        assert!(TraceSchema::new(vec![forged]).is_err());
        let time = || Column::of_kind("t_s", CsvKind::TickTime);
        assert!(TraceSchema::new(vec![time()]).is_err());
        assert!(TraceSchema::new(vec![time(), Column::new("tick")]).is_err());
        let s = TraceSchema::new(vec![
            time(),
            Column::integer("tick"),
            Column::new("x_jack_m"),
            Column::new("p1_pa"),
            Column::new("wall_exec_ns"),
        ])
        .unwrap();
        assert_eq!(s.len(), 5);
        assert!(s.columns()[4].is_wall());
        assert!(s.columns()[1].is_integer() && !s.columns()[0].is_integer());
        assert_eq!(s.index_of("p1_pa"), Some(3));
        assert_eq!(
            s.names().collect::<Vec<_>>(),
            ["t_s", "tick", "x_jack_m", "p1_pa", "wall_exec_ns"]
        );
    }

    #[test]
    fn tick_time_is_the_product_in_f64() {
        assert_eq!(tick_time_s(0, 100_000), 0.0);
        assert_eq!(tick_time_s(9900, 100_000), 0.990_000_000_000_000_1);
        assert_eq!(tick_time_s(10_000, 100_000), 1.0);
    }
}
