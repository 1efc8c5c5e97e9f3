//! All period, release, rate-group, overrun and stall arithmetic, in one place, in integer nanoseconds.
//!
//! Tick `k` releases at `anchor + phase + k * period`. A tick woken at least one full period after its
//! release is a *stall*; what happens then is a named [`StallPolicy`], and [`decide`] turns (policy, release,
//! wake) into a [`Decision`]: plain data that a test can enumerate (docs/DESIGN.md section 2):
//!
//! | policy | ticks run | counted | anchor |
//! |---|---|---|---|
//! | `catch-up` | `k` now, then the `behind` ticks whose releases also passed, back-to-back | `behind` caught up | unchanged |
//! | `skip-to-latest` | `k + behind` only (the newest released tick) | `behind` skipped | unchanged |
//! | `re-anchor` | `k` now | one re-anchor | `+= lateness`, exactly |
//!
//! where `lateness = wake - release_k` and `behind = lateness / period` (integer division). Logical tick
//! numbers never change; with re-anchor the releases of all later ticks move by the lateness.
//! `catch-up` is for a plant that drives real hardware (a physical load does experience a frozen
//! controller); `re-anchor` is the plant's default for software-only runs (the emulated bench pauses with its
//! host, the controller follows because it derives its release from the plant's); `skip-to-latest` is the
//! controller's (after a stall of its own it answers the newest sample).

use std::fmt;
use std::str::FromStr;

/// Why a schedule could not be built.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ScheduleError {
    #[error("period must be at least 1 us (got {0} ns)")]
    PeriodTooShort(u64),
    #[error(
        "rate group period {group_ns} ns is not a whole multiple of the base period {base_ns} ns"
    )]
    NotAMultiple { base_ns: u64, group_ns: u64 },
    #[error("rate group phase {phase} must be below its divisor {divisor} (ticks)")]
    PhaseOutOfRange { phase: u64, divisor: u64 },
    #[error("phase offset {phase_ns} ns must be below the period {period_ns} ns")]
    OffsetOutOfRange { phase_ns: u64, period_ns: u64 },
    #[error("unknown stall policy '{0}' (valid: catch-up, skip-to-latest, re-anchor)")]
    UnknownPolicy(String),
}

/// Shortest period accepted: 1 us (1 MHz). Faster than that nothing in this system can keep up.
pub const MIN_PERIOD_NS: u64 = 1_000;

/// Release times of one periodic timeline: `anchor + phase + k * period`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Timeline {
    pub anchor_ns: u64,
    pub phase_ns: u64,
    pub period_ns: u64,
}

impl Timeline {
    pub fn new(anchor_ns: u64, phase_ns: u64, period_ns: u64) -> Result<Self, ScheduleError> {
        if period_ns < MIN_PERIOD_NS {
            return Err(ScheduleError::PeriodTooShort(period_ns));
        }
        if phase_ns >= period_ns {
            return Err(ScheduleError::OffsetOutOfRange {
                phase_ns,
                period_ns,
            });
        }
        Ok(Timeline {
            anchor_ns,
            phase_ns,
            period_ns,
        })
    }

    /// Release of tick `k`, exact integer arithmetic (no accumulation, no drift).
    #[inline]
    pub fn release_ns(&self, k: u64) -> u64 {
        self.anchor_ns + self.phase_ns + k * self.period_ns
    }
}

/// The default phase offset of an executor's timeline: a fifth of the period (20 us at 10 kHz). Neither
/// process keeps it: the plant defines the timeline and runs at offset 0, and the controller is released by
/// the plant's sample, not by a timer (docs/DESIGN.md section 2).
pub fn default_phase_ns(period_ns: u64) -> u64 {
    period_ns / 5
}

/// A rate group: fires on every `divisor`-th base tick, at tick numbers `k` with `k % divisor == phase`.
/// (1 kHz on a 10 kHz base = divisor 10.)
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RateGroup {
    divisor: u64,
    phase: u64,
}

impl RateGroup {
    /// A group of period `group_ns` on a base of `base_ns`; the ratio must be a whole number.
    pub fn new(base_ns: u64, group_ns: u64, phase_ticks: u64) -> Result<Self, ScheduleError> {
        if base_ns == 0 || group_ns == 0 || !group_ns.is_multiple_of(base_ns) {
            return Err(ScheduleError::NotAMultiple { base_ns, group_ns });
        }
        Self::every(group_ns / base_ns, phase_ticks)
    }

    /// A group that fires every `divisor` base ticks at the given phase.
    pub fn every(divisor: u64, phase: u64) -> Result<Self, ScheduleError> {
        if divisor == 0 || phase >= divisor {
            return Err(ScheduleError::PhaseOutOfRange { phase, divisor });
        }
        Ok(RateGroup { divisor, phase })
    }

    pub fn divisor(&self) -> u64 {
        self.divisor
    }
    pub fn phase(&self) -> u64 {
        self.phase
    }

    /// True on the base ticks this group runs.
    #[inline]
    pub fn fires(&self, k: u64) -> bool {
        k % self.divisor == self.phase
    }
}

/// What a loop does when it wakes a period or more late (a stall). Policy is data: see the module table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum StallPolicy {
    CatchUp,
    SkipToLatest,
    ReAnchor,
}

impl StallPolicy {
    pub const ALL: [StallPolicy; 3] = [
        StallPolicy::CatchUp,
        StallPolicy::SkipToLatest,
        StallPolicy::ReAnchor,
    ];
    /// The policy's name in files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            StallPolicy::CatchUp => "catch-up",
            StallPolicy::SkipToLatest => "skip-to-latest",
            StallPolicy::ReAnchor => "re-anchor",
        }
    }
}

impl fmt::Display for StallPolicy {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for StallPolicy {
    type Err = ScheduleError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        StallPolicy::ALL
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or_else(|| ScheduleError::UnknownPolicy(s.to_string()))
    }
}

/// What to do with tick `k` given its release and the time the loop woke for it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Decision {
    /// Woke less than a period late: run tick `k`.
    OnTime,
    /// Run tick `k` now, then the next `behind` ticks back-to-back without waiting.
    CatchUp { behind: u64 },
    /// Skip ticks `k .. k + skipped` and run tick `k + skipped`, the newest released.
    Skip { skipped: u64 },
    /// Add `shift_ns` (the lateness, exactly) to the anchor and run tick `k` now.
    ReAnchor { shift_ns: u64 },
}

/// The decision for a tick released at `release_ns` and woken at `wake_ns`.
pub fn decide(policy: StallPolicy, release_ns: u64, period_ns: u64, wake_ns: u64) -> Decision {
    let lateness = wake_ns.saturating_sub(release_ns);
    let behind = lateness / period_ns;
    if behind == 0 {
        return Decision::OnTime;
    }
    match policy {
        StallPolicy::CatchUp => Decision::CatchUp { behind },
        StallPolicy::SkipToLatest => Decision::Skip { skipped: behind },
        StallPolicy::ReAnchor => Decision::ReAnchor { shift_ns: lateness },
    }
}

/// True when a tick that started at `start_ns` ran past the next release `next_release_ns`: an overrun.
/// A tick that started after the next release already (a caught-up tick) is late from the start, not an
/// overrun of its own.
#[inline]
pub fn is_overrun(start_ns: u64, end_ns: u64, next_release_ns: u64) -> bool {
    start_ns <= next_release_ns && end_ns > next_release_ns
}

/// True when a wake-up a period or more late (release `release_ns`, woken at `wake_ns`) overlaps the
/// execution of a higher-priority peer on the same CPU (`[peer_start_ns, peer_end_ns]`, the peer's compute
/// that was still running at the release): the peer's overrun froze this loop, not the host.
#[inline]
pub fn stall_caused_by_peer(
    release_ns: u64,
    wake_ns: u64,
    peer_start_ns: u64,
    peer_end_ns: u64,
) -> bool {
    peer_end_ns > release_ns && peer_start_ns < wake_ns
}

#[cfg(test)]
mod tests {
    use super::*;

    const T: u64 = 100_000;

    #[test]
    fn release_is_exact_over_a_million_ticks() {
        let tl = Timeline::new(1_234_567, 20_000, T).unwrap();
        let mut accumulated = tl.release_ns(0);
        for k in 1..=1_000_000u64 {
            accumulated += T;
            assert_eq!(tl.release_ns(k), accumulated);
        }
        assert_eq!(
            tl.release_ns(1_000_000),
            1_234_567 + 20_000 + 100_000_000_000
        );
    }

    #[test]
    fn rate_groups_fire_on_exactly_their_ticks() {
        let g = RateGroup::new(T, 1_000_000, 3).unwrap(); // 1 kHz on 10 kHz, phase 3
        let fired: Vec<u64> = (0..45).filter(|&k| g.fires(k)).collect();
        assert_eq!(fired, vec![3, 13, 23, 33, 43]);
        let all = RateGroup::every(1, 0).unwrap();
        assert!((0..100).all(|k| all.fires(k)));
        assert_eq!(
            RateGroup::new(T, 150_000, 0),
            Err(ScheduleError::NotAMultiple {
                base_ns: T,
                group_ns: 150_000
            })
        );
        assert!(RateGroup::new(T, 1_000_000, 10).is_err());
        assert!(RateGroup::every(0, 0).is_err());
    }

    #[test]
    fn decisions_enumerated() {
        let r = 1_000_000;
        // Less than a period late: on time, whatever the policy.
        for p in StallPolicy::ALL {
            assert_eq!(decide(p, r, T, r), Decision::OnTime);
            assert_eq!(decide(p, r, T, r + T - 1), Decision::OnTime);
        }
        // Exactly one period late.
        assert_eq!(
            decide(StallPolicy::CatchUp, r, T, r + T),
            Decision::CatchUp { behind: 1 }
        );
        assert_eq!(
            decide(StallPolicy::SkipToLatest, r, T, r + T),
            Decision::Skip { skipped: 1 }
        );
        assert_eq!(
            decide(StallPolicy::ReAnchor, r, T, r + T),
            Decision::ReAnchor { shift_ns: T }
        );
        // 3.5 periods late.
        let w = r + 3 * T + T / 2;
        assert_eq!(
            decide(StallPolicy::CatchUp, r, T, w),
            Decision::CatchUp { behind: 3 }
        );
        assert_eq!(
            decide(StallPolicy::SkipToLatest, r, T, w),
            Decision::Skip { skipped: 3 }
        );
        assert_eq!(
            decide(StallPolicy::ReAnchor, r, T, w),
            Decision::ReAnchor {
                shift_ns: 3 * T + T / 2
            }
        );
    }

    #[test]
    fn overrun_definition() {
        assert!(!is_overrun(0, T, T)); // ending exactly at the next release is on time
        assert!(is_overrun(0, T + 1, T));
        assert!(!is_overrun(T + 5, T + 50, T)); // started late: caught up, not an overrun
    }

    #[test]
    fn a_stall_is_the_peers_only_when_it_computed_past_the_release() {
        let r = 1_000_000;
        let w = r + 2 * T;
        // Computing across the release, ending before or after the wake.
        assert!(stall_caused_by_peer(r, w, r - T / 2, r + T / 4));
        assert!(stall_caused_by_peer(r, w, r - T / 2, w + 10));
        // Done before the release: the host froze the loop, not the peer.
        assert!(!stall_caused_by_peer(r, w, r - T, r));
        // Started after the wake (it answered the loop's own new sample).
        assert!(!stall_caused_by_peer(r, w, w, w + T));
    }

    #[test]
    fn policy_names_round_trip() {
        for p in StallPolicy::ALL {
            assert_eq!(p.name().parse::<StallPolicy>(), Ok(p));
        }
        assert!("reanchor".parse::<StallPolicy>().is_err());
    }

    #[test]
    fn timeline_validation() {
        assert!(Timeline::new(0, 0, 999).is_err());
        assert!(Timeline::new(0, T, T).is_err());
        assert_eq!(default_phase_ns(T), 20_000);
    }
}
