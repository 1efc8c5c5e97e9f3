//! Merges the plant's and the controller's records by tick into trace rows (docs/DESIGN.md section 2: in a
//! two-process run the supervisor merges both processes' records by tick before hashing).
//!
//! Plant rows arrive in tick order, one per tick; controller rows in tick order with gaps where it skipped a
//! sample. A plant row k is complete when the controller's row k has arrived, or a later one (k was skipped:
//! its controller columns are NaN), or the run has ended.

use std::collections::VecDeque;

use control_proc::side::CONTROL_COLUMNS;
use plant_proc::side::PLANT_COLUMNS;

use crate::studies::sim::{tick_time_s, CONTROL_OFFSET, PLANT_OFFSET, ROW_LEN};

/// What the merge saw.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct MergeCounts {
    pub rows: u64,
    /// Ticks the controller did not answer (its columns are NaN).
    pub controller_skips: u64,
    /// Ticks the plant counted late (`late_command` = 1).
    pub late_commands: u64,
    /// Rows that could not be placed (out of order, duplicates): must be 0.
    pub misordered: u64,
}

/// The streaming merge.
pub struct Merger {
    period_ns: u64,
    plant: VecDeque<Vec<f64>>,
    control: VecDeque<Vec<f64>>,
    last_control_tick: Option<u64>,
    next_plant_tick: u64,
    counts: MergeCounts,
    /// Ticks the controller skipped, in order (the applied inputs).
    pub skipped_ticks: Vec<u64>,
    /// (tick, applied command tick) where the plant applied anything but u_{k-1} (the applied inputs).
    pub applied_exceptions: Vec<(u64, i64)>,
    /// The first tick whose controller record carries a latched fault, and its code.
    pub controller_trip: Option<(u64, u16)>,
    /// The interlock as the records show it, tick by tick (exact, whatever the in-memory trace keeps).
    pub seen: InterlockSeen,
    cols: Option<InterlockCols>,
}

/// What the merged records show of the interlock: every tick where an outside input took effect, and the
/// plant layer's trips.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct InterlockSeen {
    /// Ticks at which the plant applied the supervisor's latch (`plant_latch_applied`).
    pub plant_interlock: Vec<u64>,
    /// Ticks at which `plant_reset` was 1 (every reset, the scenario's included).
    pub plant_resets: Vec<u64>,
    /// Ticks at which the controller's records show the supervisor's latch applied
    /// (`supervisor_latch_applied`: the first recorded tick at or after it).
    pub control_interlock: Vec<u64>,
    /// Ticks at which the controller's `reset_applied` was 1.
    pub control_resets: Vec<u64>,
    /// (tick, reason code) of every plant-layer trip (`plant_trip_now`).
    pub plant_trips: Vec<(u64, u32)>,
    /// (tick, mask) wherever the plant's fault mask (`plant_fault_mask`) changed.
    pub fault_mask: Vec<(u64, u64)>,
}

/// Column of `name` in a merged row.
fn col(name: &str) -> usize {
    crate::studies::sim::trace_schema()
        .ok()
        .and_then(|s| s.names().position(|n| n == name))
        .unwrap_or(usize::MAX)
}

/// The interlock columns' positions, found once.
#[derive(Debug, Clone, Copy)]
struct InterlockCols {
    external: usize,
    plant_reset: usize,
    trip_now: usize,
    fault_mask: usize,
    latch: usize,
    reset: usize,
}

impl InterlockCols {
    fn find() -> InterlockCols {
        InterlockCols {
            external: col("plant_latch_applied"),
            plant_reset: col("plant_reset"),
            trip_now: col("plant_trip_now"),
            fault_mask: col("plant_fault_mask"),
            latch: col("supervisor_latch_applied"),
            reset: col("reset_applied"),
        }
    }
}

impl InterlockSeen {
    fn push(&mut self, k: u64, row: &[f64], c: &InterlockCols) {
        let at = |i: usize| row.get(i).copied().unwrap_or(0.0);
        if at(c.external) == 1.0 {
            self.plant_interlock.push(k);
        }
        if at(c.plant_reset) == 1.0 {
            self.plant_resets.push(k);
        }
        let code = at(c.trip_now);
        if code > 0.0 {
            self.plant_trips.push((k, code as u32));
        }
        let mask = at(c.fault_mask) as u64;
        if self.fault_mask.last().map_or(0, |m| m.1) != mask {
            self.fault_mask.push((k, mask));
        }
        if at(c.latch) == 1.0 {
            self.control_interlock.push(k);
        }
        if at(c.reset) == 1.0 {
            self.control_resets.push(k);
        }
    }
}

const LATE_COL: usize = PLANT_OFFSET + 31; // "late_command" in PLANT_COLUMNS (checked in tests)
const APPLIED_COL: usize = PLANT_OFFSET + 30; // "command_tick_applied"
const FAULT_COL: usize = ROW_LEN - 1; // "controller_fault", the controller's last column

impl Merger {
    pub fn new(period_ns: u64) -> Merger {
        Merger {
            period_ns,
            plant: VecDeque::new(),
            control: VecDeque::new(),
            last_control_tick: None,
            next_plant_tick: 0,
            counts: MergeCounts::default(),
            skipped_ticks: Vec::new(),
            applied_exceptions: Vec::new(),
            controller_trip: None,
            seen: InterlockSeen::default(),
            cols: None,
        }
    }

    pub fn counts(&self) -> MergeCounts {
        self.counts
    }

    /// A plant record: the tick, then the plant's columns.
    pub fn push_plant(&mut self, rec: &[f64]) {
        let k = rec[0] as u64;
        if k != self.next_plant_tick {
            self.counts.misordered += 1;
        }
        self.next_plant_tick = k + 1;
        self.plant.push_back(rec.to_vec());
    }

    /// A controller record: the tick, then the controller's columns.
    pub fn push_control(&mut self, rec: &[f64]) {
        let k = rec[0] as u64;
        if self.last_control_tick.is_some_and(|l| k <= l) {
            self.counts.misordered += 1;
            return;
        }
        self.last_control_tick = Some(k);
        self.control.push_back(rec.to_vec());
    }

    /// Emits every complete row (all rows when `finished`) through `out`.
    pub fn emit(&mut self, finished: bool, mut out: impl FnMut(&[f64])) {
        let mut row = [0.0f64; ROW_LEN];
        let cols = *self.cols.get_or_insert_with(InterlockCols::find);
        while let Some(p) = self.plant.front() {
            let k = p[0] as u64;
            // Drop controller rows older than k (they have no plant row: misordered).
            while self.control.front().is_some_and(|c| (c[0] as u64) < k) {
                self.control.pop_front();
                self.counts.misordered += 1;
            }
            let ready = finished
                || self.control.front().is_some()
                || self.last_control_tick.is_some_and(|l| l > k);
            if !ready {
                break;
            }
            let p = self.plant.pop_front().unwrap_or_default();
            row[0] = tick_time_s(k, self.period_ns);
            row[1] = k as f64;
            row[PLANT_OFFSET..CONTROL_OFFSET].copy_from_slice(&p[1..1 + PLANT_COLUMNS.len()]);
            match self.control.front() {
                Some(c) if c[0] as u64 == k => {
                    row[CONTROL_OFFSET..ROW_LEN].copy_from_slice(&c[1..1 + CONTROL_COLUMNS.len()]);
                    self.control.pop_front();
                    let fault = row[FAULT_COL];
                    if self.controller_trip.is_none() && fault > 0.0 {
                        self.controller_trip = Some((k, fault as u16));
                    }
                }
                _ => {
                    row[CONTROL_OFFSET..ROW_LEN].fill(f64::NAN);
                    self.counts.controller_skips += 1;
                    self.skipped_ticks.push(k);
                }
            }
            if row[LATE_COL] != 0.0 {
                self.counts.late_commands += 1;
            }
            let applied = row[APPLIED_COL];
            if k > 0 && applied != (k - 1) as f64 {
                self.applied_exceptions.push((k, applied as i64));
            }
            self.seen.push(k, &row, &cols);
            self.counts.rows += 1;
            out(&row);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn column_positions_are_the_plants() {
        assert_eq!(PLANT_COLUMNS[LATE_COL - PLANT_OFFSET], "late_command");
        assert_eq!(
            PLANT_COLUMNS[APPLIED_COL - PLANT_OFFSET],
            "command_tick_applied"
        );
    }

    fn plant_rec(k: u64, late: bool) -> Vec<f64> {
        let mut v = vec![0.0; 1 + PLANT_COLUMNS.len()];
        v[0] = k as f64;
        v[1 + LATE_COL - PLANT_OFFSET] = f64::from(u8::from(late));
        v[1 + APPLIED_COL - PLANT_OFFSET] = if late { k as f64 - 2.0 } else { k as f64 - 1.0 };
        v
    }

    fn control_rec(k: u64) -> Vec<f64> {
        let mut v = vec![1.0; 1 + CONTROL_COLUMNS.len()];
        v[0] = k as f64;
        v
    }

    #[test]
    fn merges_by_tick_with_skips_as_nan() {
        let mut m = Merger::new(100_000);
        let mut rows = Vec::new();
        for k in 0..5 {
            m.push_plant(&plant_rec(k, k == 3));
        }
        m.push_control(&control_rec(0));
        m.push_control(&control_rec(1));
        m.emit(false, |r| rows.push(r.to_vec()));
        assert_eq!(
            rows.len(),
            2,
            "rows 0 and 1 complete; 2 waits for the controller"
        );
        m.push_control(&control_rec(3)); // 2 skipped
        m.emit(false, |r| rows.push(r.to_vec()));
        assert_eq!(rows.len(), 4);
        assert!(rows[2][CONTROL_OFFSET].is_nan());
        assert_eq!(rows[3][CONTROL_OFFSET], 1.0);
        m.emit(true, |r| rows.push(r.to_vec()));
        assert_eq!(rows.len(), 5);
        let c = m.counts();
        assert_eq!(
            (c.rows, c.controller_skips, c.late_commands, c.misordered),
            (5, 2, 1, 0)
        );
        assert_eq!(m.skipped_ticks, vec![2, 4]);
        assert_eq!(m.applied_exceptions, vec![(3, 1)]);
        assert_eq!(rows[4][1], 4.0);
        assert!((rows[4][0] - 4e-4).abs() < 1e-15);
    }
}
