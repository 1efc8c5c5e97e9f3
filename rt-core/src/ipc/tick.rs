//! Looking up the sample of a given tick (docs/DESIGN.md section 2: the controller needs y_k at its release, the
//! plant u_{k-1} at tick k). Only the newest samples matter, but "newest" is not enough: a subscriber that
//! drains its queue looking for tick k may find k+1 already there, which it must keep for the next lookup.
//!
//! [`TickSubscriber`] therefore keeps a small stash (fixed capacity, no allocation) of samples newer than the
//! tick last asked for. [`TickSubscriber::take_tick`]`(k)` drains the queue into it and reports:
//! - `found`: the sample of tick k (the later one if it came twice);
//! - `newest_older`: the newest sample older than k that this lookup saw (arrived late, or kept): what a
//!   zero-order hold wants when k is missing;
//! - `newest_newer_tick`: the newest tick beyond k seen so far, whose sample stays stashed for a later lookup;
//! - `older_dropped`: how many samples older than k the lookup consumed.

use super::error::IpcError;
use super::event::{EventListener, Woken};
use super::subscriber::{Subscriber, MAX_DRAIN_PER_CALL};
use super::wait::{wait_with, WaitPolicy};
use crate::contract::channels::Channel;
use crate::contract::payloads::{Payload, Ticked};

/// Samples newer than the tick asked for that a [`TickSubscriber`] keeps between lookups (twice the largest
/// queue of a ticked real-time channel). When it is full the oldest of them is dropped and counted.
pub const STASH_CAPACITY: usize = 8;

/// Lockstep: how long each process polls for its peer's sample before blocking on the peer's notification
/// (normal priority, a CPU each). Longer than a wake-up from a blocking wait here (tens of us to a few ms on
/// this project's VMs): with a spin shorter than that (it was 50 us), one late wake-up made the peer's spin run
/// out too, and the two could settle into blocking and waking on every tick, 3 to 20 times slower (measured
/// in lockstep runs of the paper case; docs/DESIGN.md section 8). A wait this long happens only when the peer
/// is descheduled; the spin then holds a CPU that nothing of the run needs meanwhile.
pub const LOCKSTEP_SPIN_NS: u64 = 2_000_000;

/// What one lookup found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickLookup<T> {
    /// The sample of the tick asked for.
    pub found: Option<T>,
    /// The newest sample older than the tick asked for that this lookup consumed.
    pub newest_older: Option<T>,
    /// The newest tick newer than the one asked for seen so far (its sample is kept for later lookups).
    pub newest_newer_tick: Option<u64>,
    /// Samples older than the tick asked for that this lookup consumed (`newest_older` among them).
    pub older_dropped: u32,
}

impl<T: Ticked + Copy> TickLookup<T> {
    const NOTHING: TickLookup<T> = TickLookup {
        found: None,
        newest_older: None,
        newest_newer_tick: None,
        older_dropped: 0,
    };

    /// True when the sample of the tick asked for is there.
    pub fn is_found(&self) -> bool {
        self.found.is_some()
    }

    /// True when a sample newer than the tick asked for exists: the tick asked for will not come any more
    /// (a single publisher publishes in tick order), so a reader may skip to the newest.
    pub fn newer_seen(&self) -> bool {
        self.newest_newer_tick.is_some()
    }

    fn note_older(&mut self, v: T) {
        self.older_dropped += 1;
        if self.newest_older.is_none_or(|o| o.tick() <= v.tick()) {
            self.newest_older = Some(v);
        }
    }

    /// Folds a later lookup of the same tick into this one.
    fn merge(&mut self, later: &TickLookup<T>) {
        if later.found.is_some() {
            self.found = later.found;
        }
        self.older_dropped += later.older_dropped;
        if let Some(v) = later.newest_older {
            if self.newest_older.is_none_or(|o| o.tick() <= v.tick()) {
                self.newest_older = Some(v);
            }
        }
        self.newest_newer_tick = later.newest_newer_tick;
    }
}

/// How [`TickSubscriber::wait_tick_notified`] ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TickWait<T> {
    Found(T),
    TimedOut,
    /// A signal interrupted the wait: check the stop flag, then wait again.
    Interrupted,
}

/// A subscriber on a ticked channel (sensors, commands) that looks samples up by tick.
#[derive(Debug)]
pub struct TickSubscriber<T: Payload + Ticked> {
    sub: Subscriber<T>,
    stash: TickStash<T>,
    last_received_tick: Option<u64>,
    tick_gaps: u64,
    older_dropped: u64,
}

impl<T: Payload + Ticked> TickSubscriber<T> {
    pub(crate) fn new(sub: Subscriber<T>) -> TickSubscriber<T> {
        TickSubscriber {
            sub,
            stash: TickStash::new(),
            last_received_tick: None,
            tick_gaps: 0,
            older_dropped: 0,
        }
    }

    /// Looks up the sample of tick `k` among the stash and the samples queued now (see the module doc). Never
    /// waits, allocates nothing, makes no syscall.
    pub fn take_tick(&mut self, k: u64) -> Result<TickLookup<T>, IpcError> {
        let mut lookup = TickLookup::NOTHING;
        self.stash.take_up_to(k, &mut lookup);
        for _ in 0..MAX_DRAIN_PER_CALL {
            let Some(v) = self.sub.receive()? else { break };
            self.note_received(v.tick());
            self.stash.classify(v, k, &mut lookup);
        }
        lookup.newest_newer_tick = self.stash.newest_tick();
        self.older_dropped += u64::from(lookup.older_dropped);
        Ok(lookup)
    }

    /// Waits for the sample of tick `k` following `policy` (bounded: it returns at the timeout with `found`
    /// empty; the caller decides whether that is a skip or an error). Returns the lookup, folded over every
    /// poll, and the time waited in ns.
    pub fn wait_tick(
        &mut self,
        k: u64,
        policy: &WaitPolicy,
    ) -> Result<(TickLookup<T>, u64), IpcError> {
        let mut acc = TickLookup::NOTHING;
        let mut failed = None;
        let (_, waited_ns) = wait_with(policy, || match self.take_tick(k) {
            Ok(l) => {
                acc.merge(&l);
                acc.found.map(|_| ())
            }
            Err(e) => {
                failed = Some(e);
                Some(())
            }
        });
        match failed {
            Some(e) => Err(e),
            None => Ok((acc, waited_ns)),
        }
    }

    /// Waits for the sample of tick `k` for at most `timeout_ns`: polls it for `spin_ns` first (lockstep, at
    /// normal priority with a CPU of its own), then blocks on `listener`, which the publisher notifies after
    /// each publication, looking the tick up after every wake (a notification is only a hint).
    pub fn wait_tick_notified(
        &mut self,
        k: u64,
        listener: &mut EventListener,
        spin_ns: u64,
        timeout_ns: u64,
    ) -> Result<TickWait<T>, IpcError> {
        let start = latency::baseline::monotonic_now_ns();
        let deadline = start.saturating_add(timeout_ns);
        loop {
            if let Some(v) = self.take_tick(k)?.found {
                return Ok(TickWait::Found(v));
            }
            let now = latency::baseline::monotonic_now_ns();
            if now >= deadline {
                return Ok(TickWait::TimedOut);
            }
            if now - start < spin_ns {
                std::hint::spin_loop();
                continue;
            }
            if listener.wait_until(deadline)? == Woken::Interrupted {
                return Ok(TickWait::Interrupted);
            }
        }
    }

    /// Drains the queue and returns the newest sample by tick, emptying the stash: a reader that fell behind
    /// skips to the newest. Everything older is consumed (and counted in [`Self::older_dropped`]).
    pub fn take_newest(&mut self) -> Result<Option<T>, IpcError> {
        self.ingest()?;
        let (newest, consumed) = self.stash.take_newest();
        self.older_dropped += consumed.saturating_sub(1);
        Ok(newest)
    }

    /// Drains the queue into the stash and returns the newest tick available, consuming nothing.
    pub fn newest_available_tick(&mut self) -> Result<Option<u64>, IpcError> {
        self.ingest()?;
        Ok(self.stash.newest_tick())
    }

    /// Missing ticks in the sequence received (a tick t after t' > t+1 adds t - t' - 1): samples the
    /// publisher never sent (a skip) or that the queue overwrote before they were read.
    pub fn tick_gaps(&self) -> u64 {
        self.tick_gaps
    }

    /// Newer samples dropped because the stash was full.
    pub fn stash_overflows(&self) -> u64 {
        self.stash.overflows
    }

    /// Samples older than the tick asked for, consumed by lookups (and by [`Self::take_newest`]).
    pub fn older_dropped(&self) -> u64 {
        self.older_dropped
    }

    /// Samples received from the queue so far.
    pub fn received(&self) -> u64 {
        self.sub.received()
    }

    pub fn channel(&self) -> Channel {
        self.sub.channel()
    }

    /// The plain subscriber underneath (publisher count, start-up handshake).
    pub fn subscriber(&self) -> &Subscriber<T> {
        &self.sub
    }

    fn ingest(&mut self) -> Result<(), IpcError> {
        for _ in 0..MAX_DRAIN_PER_CALL {
            let Some(v) = self.sub.receive()? else { break };
            self.note_received(v.tick());
            self.stash.insert(v);
        }
        Ok(())
    }

    fn note_received(&mut self, t: u64) {
        if let Some(last) = self.last_received_tick {
            if t > last.saturating_add(1) {
                self.tick_gaps += t - last - 1;
            }
            if t <= last {
                return;
            }
        }
        self.last_received_tick = Some(t);
    }
}

/// The samples newer than the tick last asked for, in a fixed array (no allocation).
#[derive(Debug, Clone)]
struct TickStash<T> {
    slots: [Option<T>; STASH_CAPACITY],
    overflows: u64,
}

impl<T: Ticked + Copy> TickStash<T> {
    fn new() -> Self {
        TickStash {
            slots: [None; STASH_CAPACITY],
            overflows: 0,
        }
    }

    /// Moves every kept sample of tick <= `k` into `lookup`.
    fn take_up_to(&mut self, k: u64, lookup: &mut TickLookup<T>) {
        for i in 0..STASH_CAPACITY {
            if let Some(v) = self.slots[i] {
                if v.tick() <= k {
                    self.slots[i] = None;
                    self.classify(v, k, lookup);
                }
            }
        }
    }

    /// Sorts one sample against the tick `k` asked for: found, older (consumed) or newer (kept).
    fn classify(&mut self, v: T, k: u64, lookup: &mut TickLookup<T>) {
        let t = v.tick();
        if t == k {
            lookup.found = Some(v);
        } else if t < k {
            lookup.note_older(v);
        } else {
            self.insert(v);
        }
    }

    /// Keeps `v`; the same tick again replaces the earlier sample; when full, the oldest kept sample (or `v`
    /// itself if it is older still) is dropped and counted.
    fn insert(&mut self, v: T) {
        let t = v.tick();
        if let Some(slot) = self
            .slots
            .iter_mut()
            .find(|s| s.is_some_and(|x| x.tick() == t))
        {
            *slot = Some(v);
            return;
        }
        if let Some(slot) = self.slots.iter_mut().find(|s| s.is_none()) {
            *slot = Some(v);
            return;
        }
        self.overflows += 1;
        let oldest = self
            .slots
            .iter()
            .enumerate()
            .filter_map(|(i, s)| s.map(|x| (i, x.tick())))
            .min_by_key(|&(_, tick)| tick);
        if let Some((i, oldest_tick)) = oldest {
            if oldest_tick < t {
                self.slots[i] = Some(v);
            }
        }
    }

    fn newest_tick(&self) -> Option<u64> {
        self.slots.iter().flatten().map(|v| v.tick()).max()
    }

    /// Empties the stash; returns its newest sample and how many samples it held.
    fn take_newest(&mut self) -> (Option<T>, u64) {
        let mut newest: Option<T> = None;
        let mut n = 0;
        for slot in self.slots.iter_mut() {
            if let Some(v) = slot.take() {
                n += 1;
                if newest.is_none_or(|x| x.tick() <= v.tick()) {
                    newest = Some(v);
                }
            }
        }
        (newest, n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A ticked sample with a marker to tell two samples of one tick apart.
    #[derive(Debug, Clone, Copy, PartialEq)]
    struct S(u64, u32);
    impl Ticked for S {
        fn tick(&self) -> u64 {
            self.0
        }
    }

    fn lookup(stash: &mut TickStash<S>, k: u64, arriving: &[S]) -> TickLookup<S> {
        let mut l = TickLookup::NOTHING;
        stash.take_up_to(k, &mut l);
        for v in arriving {
            stash.classify(*v, k, &mut l);
        }
        l.newest_newer_tick = stash.newest_tick();
        l
    }

    #[test]
    fn finds_the_tick_asked_for_and_keeps_newer_ones() {
        let mut st = TickStash::new();
        let l = lookup(&mut st, 5, &[S(4, 0), S(5, 0), S(6, 0), S(7, 0)]);
        assert_eq!(l.found, Some(S(5, 0)));
        assert_eq!(l.newest_older, Some(S(4, 0)));
        assert_eq!(l.older_dropped, 1);
        assert_eq!(l.newest_newer_tick, Some(7));
        // 6 and 7 were kept for the next lookups.
        let l = lookup(&mut st, 6, &[]);
        assert_eq!(
            (l.found, l.newest_newer_tick, l.older_dropped),
            (Some(S(6, 0)), Some(7), 0)
        );
        let l = lookup(&mut st, 7, &[]);
        assert_eq!((l.found, l.newest_newer_tick), (Some(S(7, 0)), None));
    }

    #[test]
    fn a_missing_tick_reports_the_newest_older_and_newer() {
        let mut st = TickStash::new();
        let l = lookup(&mut st, 10, &[S(7, 0), S(9, 0), S(8, 0)]);
        assert_eq!(l.found, None);
        assert_eq!(l.newest_older, Some(S(9, 0)));
        assert_eq!(l.older_dropped, 3);
        assert!(!l.newer_seen());
        let l = lookup(&mut st, 11, &[S(13, 0)]);
        assert_eq!((l.found, l.newest_older), (None, None));
        assert!(l.newer_seen());
        assert_eq!(l.newest_newer_tick, Some(13));
    }

    #[test]
    fn the_later_of_two_samples_of_one_tick_wins() {
        let mut st = TickStash::new();
        lookup(&mut st, 0, &[S(3, 1), S(3, 2)]);
        assert_eq!(lookup(&mut st, 3, &[]).found, Some(S(3, 2)));
        let l = lookup(&mut st, 4, &[S(4, 1), S(4, 2)]);
        assert_eq!(l.found, Some(S(4, 2)));
    }

    #[test]
    fn a_full_stash_drops_its_oldest_and_counts() {
        let mut st = TickStash::new();
        let arriving: Vec<S> = (1..=STASH_CAPACITY as u64 + 2).map(|t| S(t, 0)).collect();
        lookup(&mut st, 0, &arriving);
        assert_eq!(st.overflows, 2);
        // Ticks 1 and 2 went; 3 .. capacity+2 stayed.
        let l = lookup(&mut st, 2, &[]);
        assert_eq!((l.found, l.older_dropped), (None, 0));
        assert_eq!(lookup(&mut st, 3, &[]).found, Some(S(3, 0)));
        // A sample older than everything kept is the one dropped.
        let mut st = TickStash::new();
        let arriving: Vec<S> = (10..10 + STASH_CAPACITY as u64).map(|t| S(t, 0)).collect();
        lookup(&mut st, 0, &arriving);
        lookup(&mut st, 0, &[S(5, 0)]);
        assert_eq!(st.overflows, 1);
        assert_eq!(lookup(&mut st, 5, &[]).found, None);
    }

    #[test]
    fn take_newest_empties_the_stash() {
        let mut st = TickStash::new();
        lookup(&mut st, 0, &[S(2, 0), S(4, 0), S(3, 0)]);
        assert_eq!(st.take_newest(), (Some(S(4, 0)), 3));
        assert_eq!(st.take_newest(), (None, 0));
        assert_eq!(st.newest_tick(), None);
    }

    #[test]
    fn merge_folds_polls_of_one_lookup() {
        let mut acc = TickLookup::NOTHING;
        let first = TickLookup {
            found: None,
            newest_older: Some(S(3, 0)),
            newest_newer_tick: None,
            older_dropped: 2,
        };
        let second = TickLookup {
            found: Some(S(5, 0)),
            newest_older: Some(S(4, 0)),
            newest_newer_tick: Some(6),
            older_dropped: 1,
        };
        acc.merge(&first);
        acc.merge(&second);
        assert_eq!(acc.found, Some(S(5, 0)));
        assert_eq!(acc.newest_older, Some(S(4, 0)));
        assert_eq!(acc.older_dropped, 3);
        assert_eq!(acc.newest_newer_tick, Some(6));
    }
}
