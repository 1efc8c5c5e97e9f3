//! How fast a campaign ran and the memory it took: entries per second of wall-clock time, the workers and
//! how their entries recorded their traces, the process's peak resident memory (`getrusage`'s `ru_maxrss`)
//! and the share of it per job. Wall-clock and memory figures vary from run to run: they are reported in
//! `summary.md`, `results.json` and the `--json` account, never part of the rows a comparison reads.

use serde::Serialize;

/// The throughput of one `eha campaign run` (a merge has none: its shards ran elsewhere).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Throughput {
    /// Workers that ran entries (`--jobs`, at most the entries; 1 for real-time entries).
    pub jobs: usize,
    /// Where an in-process entry recorded its trace: `threaded` (a recorder thread per entry, while the
    /// workers leave CPUs free) or `inline` (on the worker's thread); `child` for entries run as `eha run`.
    pub recorder: &'static str,
    /// Entries run.
    pub entries: usize,
    /// Wall-clock time of the entries, s.
    pub wall_s: f64,
    /// `entries / wall_s`.
    pub entries_per_s: f64,
    /// This process's resident memory before the entries started, bytes.
    pub rss_before_bytes: u64,
    /// This process's peak resident memory, bytes (the workers are its threads).
    pub peak_rss_bytes: u64,
    /// Peak memory per job, bytes: in process, what the entries added to the peak, shared by the jobs
    /// (`(peak_rss_bytes - rss_before_bytes) / jobs`); for entries run as `eha run`, the largest peak of a
    /// process they started (`RUSAGE_CHILDREN`: one `eha run`, `eha-plant` or `eha-control`).
    pub peak_rss_per_job_bytes: u64,
}

impl Throughput {
    /// The figures of `entries` run by `jobs` workers in `wall_s`; `rss_before_bytes` from
    /// [`current_rss_bytes`] before they started; `children`: the entries ran as child processes.
    pub fn measured(
        jobs: usize,
        recorder: &'static str,
        entries: usize,
        wall_s: f64,
        rss_before_bytes: u64,
        children: bool,
    ) -> Throughput {
        let peak = peak_rss_bytes(libc::RUSAGE_SELF).max(rss_before_bytes);
        let per_job = if children {
            peak_rss_bytes(libc::RUSAGE_CHILDREN)
        } else {
            (peak - rss_before_bytes) / jobs.max(1) as u64
        };
        Throughput {
            jobs,
            recorder,
            entries,
            wall_s,
            entries_per_s: if wall_s > 0.0 {
                entries as f64 / wall_s
            } else {
                0.0
            },
            rss_before_bytes,
            peak_rss_bytes: peak,
            peak_rss_per_job_bytes: per_job,
        }
    }
}

/// The peak resident memory of `who` (`RUSAGE_SELF` or `RUSAGE_CHILDREN`), bytes; 0 if unknown.
fn peak_rss_bytes(who: libc::c_int) -> u64 {
    // SAFETY: getrusage writes one rusage struct, which lives on this stack frame.
    let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
    let rc = unsafe { libc::getrusage(who, &mut ru) };
    if rc != 0 {
        return 0;
    }
    // Linux reports ru_maxrss in KiB.
    u64::try_from(ru.ru_maxrss).unwrap_or(0) * 1024
}

/// This process's resident memory now (`VmRSS` of `/proc/self/status`), bytes; 0 if unknown.
pub fn current_rss_bytes() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find_map(|l| l.strip_prefix("VmRSS:"))
                .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok())
        })
        .map_or(0, |kib| kib * 1024)
}

/// Bytes as MiB, for the summary.
pub fn mib(bytes: u64) -> f64 {
    bytes as f64 / (1024.0 * 1024.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn figures_are_consistent() {
        let before = current_rss_bytes();
        assert!(before > 0, "VmRSS is read");
        let t = Throughput::measured(2, "inline", 10, 4.0, before, false);
        assert_eq!(t.entries_per_s, 2.5);
        assert!(t.peak_rss_bytes >= before);
        assert_eq!(t.peak_rss_per_job_bytes, (t.peak_rss_bytes - before) / 2);
        assert_eq!(
            Throughput::measured(1, "inline", 0, 0.0, 0, false).entries_per_s,
            0.0
        );
    }
}
