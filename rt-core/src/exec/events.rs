//! Fixed-capacity event logs: every stall and every anchor change of a loop, kept without allocation once
//! running. When a log is full, further events are counted in `dropped` (never silently lost).

use super::schedule::Decision;

/// A log of at most `capacity` events, allocated once.
#[derive(Debug, Clone)]
pub struct EventLog<T> {
    items: Vec<T>,
    dropped: u64,
}

impl<T> EventLog<T> {
    pub fn with_capacity(capacity: usize) -> Self {
        EventLog {
            items: Vec::with_capacity(capacity),
            dropped: 0,
        }
    }
    /// Appends `event`, or counts it as dropped when the log is full. Never allocates.
    #[inline]
    pub fn push(&mut self, event: T) {
        if self.items.len() < self.items.capacity() {
            self.items.push(event);
        } else {
            self.dropped += 1;
        }
    }
    pub fn as_slice(&self) -> &[T] {
        &self.items
    }
    pub fn len(&self) -> usize {
        self.items.len()
    }
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }
    /// Events that did not fit.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }
    pub fn clear(&mut self) {
        self.items.clear();
        self.dropped = 0;
    }
}

/// A tick that woke a period or more after its release, and what the policy did about it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StallEvent {
    /// The tick the loop woke for.
    pub tick: u64,
    /// Wake time minus that tick's release: the stall's length.
    pub lateness_ns: u64,
    pub decision: Decision,
}

/// Why the anchor of a timeline moved.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AnchorCause {
    /// The loop's own re-anchor policy after a stall.
    ReAnchor,
    /// Set from outside (the controller follows the plant's releases).
    External,
}

/// The anchor changed: releases from `from_tick` on are `new_anchor_ns + phase + k * period`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AnchorChange {
    pub from_tick: u64,
    pub old_anchor_ns: u64,
    pub new_anchor_ns: u64,
    pub cause: AnchorCause,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn full_log_counts_drops() {
        let mut log = EventLog::with_capacity(2);
        log.push(1);
        log.push(2);
        log.push(3);
        assert_eq!(log.as_slice(), &[1, 2]);
        assert_eq!(log.dropped(), 1);
        log.clear();
        assert!(log.is_empty());
        assert_eq!(log.dropped(), 0);
    }
}
