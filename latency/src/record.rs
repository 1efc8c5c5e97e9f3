//! The per-cycle timing record and a fixed-capacity ring of them (docs/DESIGN.md section 5).
//!
//! One [`CycleRecord`] per executed tick: when it was released, when the loop woke, when its work
//! ended, and flags saying how the tick came about. [`CycleRing`] keeps the most recent ones in
//! memory allocated once; pushing never allocates, and overwritten records are counted.

/// The tick ran late, back-to-back, to catch up on missed releases (catch-up policy).
pub const FLAG_CAUGHT_UP: u32 = 1 << 0;
/// The schedule's anchor was moved at this tick by the lateness of the loop (re-anchor policy): the
/// record keeps the release this tick waited for; from the next tick on, releases are
/// `new_anchor + k * period`.
pub const FLAG_REANCHORED: u32 = 1 << 1;
/// One or more releases immediately before this tick were skipped (skip-to-latest policy);
/// their number is counted by the executor, not here.
pub const FLAG_SKIPPED_BEFORE: u32 = 1 << 2;
/// This cycle started before the next release and its work ended after it.
pub const FLAG_OVERRUN: u32 = 1 << 3;
/// This tick woke a period or more after its release (a stall): the stall policy decided what ran.
pub const FLAG_STALLED: u32 = 1 << 4;

/// Timing of one executed tick, in nanoseconds of the loop's clock (CLOCK_MONOTONIC or logical).
///
/// `#[repr(C)]`, 40 bytes, no padding left implicit, so rings of records can live in shared
/// memory and be read by another process.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CycleRecord {
    /// Tick number since the loop's start (base-rate ticks, counting skipped ones).
    pub tick: u64,
    /// The release time the loop waited for.
    pub release_ns: u64,
    /// When the loop observed the clock after waking.
    pub wake_ns: u64,
    /// When the cycle's work ended.
    pub end_ns: u64,
    /// `FLAG_*` bits.
    pub flags: u32,
    /// Explicit padding to a multiple of 8 bytes; always 0.
    pub _pad: u32,
}

impl CycleRecord {
    /// Wake-up latency: release -> wake (0 if the clock read precedes the release).
    pub fn wake_latency_ns(&self) -> u64 {
        self.wake_ns.saturating_sub(self.release_ns)
    }

    /// Execution time: wake -> end.
    pub fn exec_ns(&self) -> u64 {
        self.end_ns.saturating_sub(self.wake_ns)
    }

    /// True when every bit of `flag` is set.
    pub fn has(&self, flag: u32) -> bool {
        self.flags & flag == flag
    }
}

/// A ring of the most recent [`CycleRecord`]s, allocated once.
#[derive(Debug, Clone)]
pub struct CycleRing {
    buf: Vec<CycleRecord>,
    /// Index of the oldest record.
    head: usize,
    len: usize,
    overwritten: u64,
}

impl CycleRing {
    /// A ring holding up to `n` records; the memory is allocated and written here. With `n == 0`
    /// nothing is kept and every push counts as overwritten.
    pub fn with_capacity(n: usize) -> CycleRing {
        CycleRing {
            buf: vec![CycleRecord::default(); n],
            head: 0,
            len: 0,
            overwritten: 0,
        }
    }

    /// Appends `rec`; when full, the oldest record is overwritten and counted. Never allocates.
    #[inline]
    pub fn push(&mut self, rec: CycleRecord) {
        let cap = self.buf.len();
        if cap == 0 {
            self.overwritten += 1;
            return;
        }
        if self.len < cap {
            let mut i = self.head + self.len;
            if i >= cap {
                i -= cap;
            }
            self.buf[i] = rec;
            self.len += 1;
        } else {
            self.buf[self.head] = rec;
            self.head += 1;
            if self.head == cap {
                self.head = 0;
            }
            self.overwritten += 1;
        }
    }

    /// Records held.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when no record is held.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Maximum records held.
    pub fn capacity(&self) -> usize {
        self.buf.len()
    }

    /// Records lost to overwriting since creation or the last [`Self::clear`].
    pub fn overwritten(&self) -> u64 {
        self.overwritten
    }

    /// The records, oldest to newest.
    pub fn iter(&self) -> impl DoubleEndedIterator<Item = &CycleRecord> + '_ {
        let cap = self.buf.len();
        let first_len = self.len.min(cap - self.head);
        let first = &self.buf[self.head..self.head + first_len];
        let second = &self.buf[..self.len - first_len];
        first.iter().chain(second.iter())
    }

    /// The newest record, if any.
    pub fn latest(&self) -> Option<&CycleRecord> {
        self.iter().next_back()
    }

    /// Forgets all records and resets the overwrite count; keeps the memory.
    pub fn clear(&mut self) {
        self.head = 0;
        self.len = 0;
        self.overwritten = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(tick: u64) -> CycleRecord {
        CycleRecord {
            tick,
            release_ns: tick * 100,
            wake_ns: tick * 100 + 7,
            end_ns: tick * 100 + 30,
            ..CycleRecord::default()
        }
    }

    #[test]
    fn record_layout_is_40_bytes_without_hidden_padding() {
        assert_eq!(std::mem::size_of::<CycleRecord>(), 40);
        assert_eq!(std::mem::align_of::<CycleRecord>(), 8);
    }

    #[test]
    fn flags_are_distinct_bits() {
        let all = [
            FLAG_CAUGHT_UP,
            FLAG_REANCHORED,
            FLAG_SKIPPED_BEFORE,
            FLAG_OVERRUN,
        ];
        for (i, a) in all.iter().enumerate() {
            assert_eq!(a.count_ones(), 1);
            for b in &all[i + 1..] {
                assert_eq!(a & b, 0);
            }
        }
        let r = CycleRecord {
            flags: FLAG_OVERRUN | FLAG_CAUGHT_UP,
            ..CycleRecord::default()
        };
        assert!(r.has(FLAG_OVERRUN) && r.has(FLAG_CAUGHT_UP) && !r.has(FLAG_REANCHORED));
    }

    #[test]
    fn latencies_derive_from_the_three_stamps() {
        let r = rec(3);
        assert_eq!(r.wake_latency_ns(), 7);
        assert_eq!(r.exec_ns(), 23);
    }

    #[test]
    fn ring_keeps_newest_in_order_and_counts_overwrites() {
        let mut ring = CycleRing::with_capacity(4);
        for t in 0..3 {
            ring.push(rec(t));
        }
        let ticks: Vec<u64> = ring.iter().map(|r| r.tick).collect();
        assert_eq!(ticks, [0, 1, 2]);
        assert_eq!(ring.overwritten(), 0);
        for t in 3..10 {
            ring.push(rec(t));
        }
        let ticks: Vec<u64> = ring.iter().map(|r| r.tick).collect();
        assert_eq!(ticks, [6, 7, 8, 9]);
        assert_eq!(ring.len(), 4);
        assert_eq!(ring.overwritten(), 6);
        assert_eq!(ring.latest().map(|r| r.tick), Some(9));
    }

    #[test]
    fn clear_empties_and_ring_refills_from_scratch() {
        let mut ring = CycleRing::with_capacity(3);
        for t in 0..5 {
            ring.push(rec(t));
        }
        ring.clear();
        assert!(ring.is_empty());
        assert_eq!(ring.overwritten(), 0);
        ring.push(rec(42));
        assert_eq!(ring.iter().map(|r| r.tick).collect::<Vec<_>>(), [42]);
    }

    #[test]
    fn zero_capacity_ring_keeps_nothing_and_counts_every_push() {
        let mut ring = CycleRing::with_capacity(0);
        ring.push(rec(1));
        ring.push(rec(2));
        assert_eq!(ring.len(), 0);
        assert_eq!(ring.overwritten(), 2);
        assert_eq!(ring.iter().count(), 0);
    }
}
