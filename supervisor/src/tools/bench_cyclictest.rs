//! cyclictest (rt-tests) as a peer of `eha bench --loop`: one cyclictest slice per rotation, on the loops'
//! CPU, priority and interval, its histogram read back, and the figures and ratios of the three loops.
//!
//! Each slice runs `cyclictest -m -p<prio> -i<interval_us> -t1 -a<cpu> -q -l<wakes> -h<max_us>`: as many
//! wake-ups as one slice of the bare loop and of the executor (`-l` counts wake-ups as their slices do),
//! its histogram on stdout (`NNNNNN C` rows of 1 us bins, then the `# Total`, `# Min/Avg/Max Latencies` and
//! `# Histogram Overflows` lines). cyclictest holds the PM QoS request at 0 us unless `--laptop`: with the
//! bench's PM QoS on it runs as it is (the bench holds the same request), with `--no-pm-qos` it gets
//! `--laptop`, so the three loops always run under the same request. It starts at normal priority with the
//! process's whole CPU set (its main thread only prints at exit); its measuring thread is the one pinned
//! and at SCHED_FIFO.
//!
//! Reading it honestly:
//! - a bin `v` holds latencies in `[v, v + 1)` us (cyclictest truncates); our loops' figures are compared in
//!   the same truncated microseconds, so every ratio divides like by like;
//! - latencies at or beyond `-h` are only counted (`# Histogram Overflows`): a percentile that lands among
//!   them is `"> max"` (a string in the JSON), never a number, and gives no ratio; the max comes from the
//!   `# Max Latencies` line, which cyclictest keeps whatever the histogram's range;
//! - cyclictest skips missed periods without counting them: it has no missed-period figure.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use latency::export::cyclictest::parse_cyclictest_hist;
use latency::Summary;
use serde::{Serialize, Serializer};

/// The program looked for in PATH.
pub const PROGRAM: &str = "cyclictest";

/// cyclictest on PATH, if installed.
pub fn find() -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|d| d.join(PROGRAM))
        .find(|p| is_executable(p))
}

fn is_executable(p: &Path) -> bool {
    use std::os::unix::fs::PermissionsExt;
    std::fs::metadata(p).is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
}

/// One slice's settings.
#[derive(Debug, Clone, Serialize)]
pub struct SliceArgs {
    pub cpu: usize,
    pub priority: u8,
    pub interval_us: u64,
    /// Wake-ups of the slice (`-l`).
    pub wakes: u64,
    /// Histogram range, us (`-h`).
    pub hist_max_us: usize,
    /// false: `--laptop` (cyclictest does not hold the PM QoS request).
    pub pm_qos: bool,
}

/// The arguments of one slice.
pub fn arguments(a: &SliceArgs) -> Vec<String> {
    let mut v = vec![
        "-m".to_string(),
        format!("-p{}", a.priority),
        format!("-i{}", a.interval_us),
        "-t1".to_string(),
        format!("-a{}", a.cpu),
        "-q".to_string(),
        format!("-l{}", a.wakes),
        format!("-h{}", a.hist_max_us),
    ];
    if !a.pm_qos {
        v.push("--laptop".to_string());
    }
    v
}

/// Runs one slice and reads its histogram. Called from the bench's measuring thread (SCHED_FIFO, pinned):
/// the child is put back to SCHED_OTHER on every CPU of `cpus` before cyclictest starts.
pub fn run_slice(exe: &Path, a: &SliceArgs, cpus: &[usize]) -> Result<CtHist, String> {
    use std::os::unix::process::CommandExt;
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    for &c in cpus {
        // SAFETY: CPU_SET on a zeroed cpu_set_t, c below CPU_SETSIZE (checked).
        if c < libc::CPU_SETSIZE as usize {
            unsafe { libc::CPU_SET(c, &mut set) };
        }
    }
    let mut cmd = Command::new(exe);
    cmd.args(arguments(a))
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    // SAFETY: only async-signal-safe system calls between fork and exec.
    unsafe {
        cmd.pre_exec(move || {
            let param = libc::sched_param { sched_priority: 0 };
            libc::sched_setscheduler(0, libc::SCHED_OTHER, &param);
            libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set);
            Ok(())
        });
    }
    let out = cmd
        .output()
        .map_err(|e| format!("cannot start {}: {e}", exe.display()))?;
    let stdout = String::from_utf8_lossy(&out.stdout);
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        return Err(format!(
            "{} {} failed ({}): {}",
            exe.display(),
            arguments(a).join(" "),
            out.status,
            err.lines()
                .chain(stdout.lines())
                .next()
                .unwrap_or("no message")
        ));
    }
    CtHist::from_output(&stdout)
}

/// One cyclictest thread's histogram (1 us bins), read from its output.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CtHist {
    pub bins: Vec<u64>,
    pub overflows: u64,
    pub min_us: u64,
    pub max_us: u64,
    /// Sum of the truncated latencies (`# Avg Latencies` x samples), us, for merging.
    sum_us: u64,
}

impl CtHist {
    /// Reads cyclictest's stdout with `-h`: the histogram rows and `#` lines; anything else (its `WARN:`
    /// lines, a `T:` status line) is skipped.
    pub fn from_output(text: &str) -> Result<CtHist, String> {
        let kept: String = text
            .lines()
            .filter(|l| l.starts_with('#') || l.starts_with(|c: char| c.is_ascii_digit()))
            .flat_map(|l| [l, "\n"])
            .collect();
        let h = parse_cyclictest_hist(&kept).map_err(|e| format!("cyclictest output: {e}"))?;
        let col = |v: &[u64], what: &str| {
            v.first()
                .copied()
                .ok_or_else(|| format!("cyclictest output: no `# {what}` line"))
        };
        let bins = h
            .bins
            .first()
            .cloned()
            .ok_or("cyclictest output: no histogram rows (was -h given?)")?;
        let overflows = col(&h.overflows, "Histogram Overflows")?;
        let samples = bins.iter().sum::<u64>() + overflows;
        Ok(CtHist {
            bins,
            overflows,
            min_us: col(&h.min_us, "Min Latencies")?,
            max_us: col(&h.max_us, "Max Latencies")?,
            sum_us: col(&h.avg_us, "Avg Latencies")? * samples,
        })
    }

    /// Every sample: the bins (cyclictest's `# Total`) and the overflows.
    pub fn samples(&self) -> u64 {
        self.bins.iter().sum::<u64>() + self.overflows
    }

    /// Adds another slice of the same range.
    pub fn merge(&mut self, o: &CtHist) {
        if o.samples() == 0 {
            return;
        }
        self.min_us = if self.samples() == 0 {
            o.min_us
        } else {
            self.min_us.min(o.min_us)
        };
        if self.bins.len() < o.bins.len() {
            self.bins.resize(o.bins.len(), 0);
        }
        for (a, b) in self.bins.iter_mut().zip(&o.bins) {
            *a += b;
        }
        self.overflows += o.overflows;
        self.max_us = self.max_us.max(o.max_us);
        self.sum_us += o.sum_us;
    }

    /// The value at quantile `q` (0 < q < 1): the bin holding the ceil(q * n)-th sample, or above the
    /// histogram's range when that sample is an overflow.
    pub fn quantile(&self, q: f64) -> Figure {
        let n = self.samples();
        if n == 0 {
            return Figure::None;
        }
        let rank = ((q * n as f64).ceil() as u64).clamp(1, n);
        let mut seen = 0;
        for (v, c) in self.bins.iter().enumerate() {
            seen += c;
            if seen >= rank {
                return Figure::Us(v as u64);
            }
        }
        Figure::Above(self.bins.len() as u64)
    }

    pub fn figures(&self) -> LoopFigures {
        let n = self.samples();
        LoopFigures {
            samples: n,
            p50_us: self.quantile(0.5),
            p99_us: self.quantile(0.99),
            p999_us: self.quantile(0.999),
            max_us: if n == 0 {
                Figure::None
            } else {
                Figure::Us(self.max_us)
            },
        }
    }
}

/// A figure in whole (truncated) microseconds, or beyond the histogram's range.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Figure {
    Us(u64),
    /// At or above this many us (cyclictest's overflow bin): `"> N"` in the JSON.
    Above(u64),
    /// No sample.
    None,
}

impl Figure {
    fn text(self) -> String {
        match self {
            Figure::Us(v) => v.to_string(),
            Figure::Above(m) => format!("> {m}"),
            Figure::None => "n/a".into(),
        }
    }
}

impl Serialize for Figure {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match *self {
            Figure::Us(v) => s.serialize_u64(v),
            Figure::Above(m) => s.serialize_str(&format!("> {m}")),
            Figure::None => s.serialize_none(),
        }
    }
}

/// p50 / p99 / p99.9 / max of one loop, in truncated microseconds (cyclictest's bins).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct LoopFigures {
    pub samples: u64,
    pub p50_us: Figure,
    pub p99_us: Figure,
    pub p999_us: Figure,
    pub max_us: Figure,
}

impl LoopFigures {
    /// One of our loops' summaries, truncated to microseconds as cyclictest's bins are.
    pub fn of_summary(s: &Summary) -> LoopFigures {
        let f = |ns: u64| {
            if s.count == 0 {
                Figure::None
            } else {
                Figure::Us(ns / 1000)
            }
        };
        LoopFigures {
            samples: s.count,
            p50_us: f(s.p50_ns),
            p99_us: f(s.p99_ns),
            p999_us: f(s.p999_ns),
            max_us: f(s.max_ns),
        }
    }

    /// `p50 19 p99 44 p99.9 > 10000 max 2696 us`.
    pub fn line(&self) -> String {
        format!(
            "p50 {} p99 {} p99.9 {} max {} us",
            self.p50_us.text(),
            self.p99_us.text(),
            self.p999_us.text(),
            self.max_us.text()
        )
    }
}

/// Ratios at p50 / p99 / p99.9 / max; `None` where either figure is not a number or the divisor is 0.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FigureRatios {
    pub p50: Option<f64>,
    pub p99: Option<f64>,
    pub p999: Option<f64>,
    pub max: Option<f64>,
}

impl FigureRatios {
    pub fn of(num: &LoopFigures, den: &LoopFigures) -> FigureRatios {
        let r = |a: Figure, b: Figure| match (a, b) {
            (Figure::Us(a), Figure::Us(b)) if b > 0 => Some(a as f64 / b as f64),
            _ => None,
        };
        FigureRatios {
            p50: r(num.p50_us, den.p50_us),
            p99: r(num.p99_us, den.p99_us),
            p999: r(num.p999_us, den.p999_us),
            max: r(num.max_us, den.max_us),
        }
    }

    pub fn line(&self) -> String {
        let f = |v: Option<f64>| v.map_or("n/a".to_string(), |x| format!("{x:.2}"));
        format!(
            "p50 {} p99 {} p99.9 {} max {}",
            f(self.p50),
            f(self.p99),
            f(self.p999),
            f(self.max)
        )
    }
}

/// min / median / max of one ratio over the rotations (those where it was a number: `n`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Spread {
    pub n: usize,
    pub min: Option<f64>,
    pub median: Option<f64>,
    pub max: Option<f64>,
}

impl Spread {
    pub fn of(values: impl IntoIterator<Item = Option<f64>>) -> Spread {
        let mut v: Vec<f64> = values.into_iter().flatten().collect();
        v.sort_by(f64::total_cmp);
        let median = match v.len() {
            0 => None,
            n if n % 2 == 1 => Some(v[n / 2]),
            n => Some((v[n / 2 - 1] + v[n / 2]) / 2.0),
        };
        Spread {
            n: v.len(),
            min: v.first().copied(),
            median,
            max: v.last().copied(),
        }
    }

    fn text(&self) -> String {
        match (self.min, self.median, self.max) {
            (Some(a), Some(m), Some(b)) => format!("{a:.2}/{m:.2}/{b:.2}"),
            _ => "n/a".into(),
        }
    }
}

/// The spread of each ratio over the rotations.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RatioSpread {
    pub p50: Spread,
    pub p99: Spread,
    pub p999: Spread,
    pub max: Spread,
}

impl RatioSpread {
    pub fn of(r: &[FigureRatios]) -> RatioSpread {
        RatioSpread {
            p50: Spread::of(r.iter().map(|x| x.p50)),
            p99: Spread::of(r.iter().map(|x| x.p99)),
            p999: Spread::of(r.iter().map(|x| x.p999)),
            max: Spread::of(r.iter().map(|x| x.max)),
        }
    }

    /// `min/median/max p50 0.98/1.00/1.05 p99 ...`.
    pub fn line(&self) -> String {
        format!(
            "min/median/max p50 {} p99 {} p99.9 {} max {}",
            self.p50.text(),
            self.p99.text(),
            self.p999.text(),
            self.max.text()
        )
    }
}

/// One rotation: the three loops' slices and the ratios.
#[derive(Debug, Clone, Serialize)]
pub struct Round {
    pub round: usize,
    pub bare: LoopFigures,
    pub executor: LoopFigures,
    pub cyclictest: LoopFigures,
    pub executor_vs_cyclictest: FigureRatios,
    pub executor_vs_bare: FigureRatios,
}

impl Round {
    pub fn new(round: usize, bare: &Summary, executor: &Summary, ct: &CtHist) -> Round {
        let (b, e, c) = (
            LoopFigures::of_summary(bare),
            LoopFigures::of_summary(executor),
            ct.figures(),
        );
        Round {
            round,
            bare: b,
            executor: e,
            cyclictest: c,
            executor_vs_cyclictest: FigureRatios::of(&e, &c),
            executor_vs_bare: FigureRatios::of(&e, &b),
        }
    }
}

/// What bench.json holds under `loop.cyclictest` when it ran.
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    pub program: String,
    /// The arguments of every slice (`-l` is the slice's wake-ups).
    pub arguments: Vec<String>,
    pub slices: usize,
    pub hist_max_us: usize,
    /// Every cyclictest sample, the overflows among them (beyond `hist_max_us`).
    pub samples: u64,
    pub overflows: u64,
    /// cyclictest does not count missed periods (it skips them).
    pub missed_periods: Option<u64>,
    pub rounds: Vec<Round>,
    /// The three loops over all their slices.
    pub overall: Round,
    /// min / median / max of each ratio over the rounds.
    pub spread_executor_vs_cyclictest: RatioSpread,
    pub spread_executor_vs_bare: RatioSpread,
    pub reading: &'static str,
}

pub const READING: &str = "figures in whole us truncated as cyclictest's 1 us bins are, for all three loops; a \
                           percentile among cyclictest's histogram overflows is \"> max\" and gives no ratio; \
                           cyclictest skips missed periods without counting them; one cyclictest slice per \
                           rotation, as many wake-ups as a slice of each of our loops";

impl Comparison {
    /// From the per-round summaries of the bare loop and the executor, the totals, and the cyclictest
    /// slices (one per round, in order).
    pub fn new(
        args: &SliceArgs,
        program: &Path,
        rounds: &[(Summary, Summary)],
        totals: (&Summary, &Summary),
        ct: &[CtHist],
    ) -> Comparison {
        let rounds: Vec<Round> = rounds
            .iter()
            .zip(ct)
            .enumerate()
            .map(|(i, ((b, e), c))| Round::new(i + 1, b, e, c))
            .collect();
        let mut all = ct.first().cloned().unwrap_or(CtHist {
            bins: vec![0; args.hist_max_us],
            overflows: 0,
            min_us: 0,
            max_us: 0,
            sum_us: 0,
        });
        for c in ct.iter().skip(1) {
            all.merge(c);
        }
        let vs_ct: Vec<FigureRatios> = rounds.iter().map(|r| r.executor_vs_cyclictest).collect();
        let vs_bare: Vec<FigureRatios> = rounds.iter().map(|r| r.executor_vs_bare).collect();
        Comparison {
            program: program.display().to_string(),
            arguments: arguments(args),
            slices: ct.len(),
            hist_max_us: args.hist_max_us,
            samples: all.samples(),
            overflows: all.overflows,
            missed_periods: None,
            overall: Round::new(0, totals.0, totals.1, &all),
            spread_executor_vs_cyclictest: RatioSpread::of(&vs_ct),
            spread_executor_vs_bare: RatioSpread::of(&vs_bare),
            rounds,
            reading: READING,
        }
    }

    /// The summary lines.
    pub fn lines(&self) -> Vec<String> {
        let o = &self.overall;
        vec![
            format!(
                "  beside cyclictest ({} slices of `{} {}`), whole us as its bins:",
                self.slices,
                PROGRAM,
                self.arguments.join(" ")
            ),
            format!("    {:<14} {}", "bare", o.bare.line()),
            format!("    {:<14} {}", "executor", o.executor.line()),
            format!(
                "    {:<14} {} ({} of {} samples beyond {} us; missed periods not counted by it)",
                "cyclictest",
                o.cyclictest.line(),
                self.overflows,
                self.samples,
                self.hist_max_us
            ),
            format!(
                "  executor/cyclictest {}; per rotation {}",
                o.executor_vs_cyclictest.line(),
                self.spread_executor_vs_cyclictest.line()
            ),
            format!(
                "  executor/bare       {}; per rotation {}",
                o.executor_vs_bare.line(),
                self.spread_executor_vs_bare.line()
            ),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Captured: `cyclictest -m -p80 -i100 -t1 -a1 -q -D2 -h200` (rt-tests 2.4) on the project's VM during a
    /// cargo build, the overflow cycle list shortened.
    const SAMPLE: &str = include_str!("testdata/cyclictest-h200.txt");

    #[test]
    fn a_captured_output_reads_back_with_its_overflows() {
        let h = CtHist::from_output(SAMPLE).unwrap();
        assert_eq!(h.bins.len(), 200);
        assert_eq!(h.bins.iter().sum::<u64>(), 19_565, "# Total");
        assert_eq!(h.overflows, 66);
        assert_eq!(h.samples(), 19_631);
        assert_eq!((h.min_us, h.max_us), (4, 2696));
        let f = h.figures();
        assert!(
            matches!(f.p50_us, Figure::Us(v) if (4..200).contains(&v)),
            "{f:?}"
        );
        // 66 of 19,631 samples are beyond 200 us: above the 99.66th percentile, so p99.9 is among them.
        assert_eq!(f.p999_us, Figure::Above(200));
        assert_eq!(f.max_us, Figure::Us(2696));
        assert_eq!(
            serde_json::to_value(f).unwrap()["p999_us"],
            serde_json::json!("> 200")
        );
        assert!(f.line().contains("p99.9 > 200 max 2696 us"), "{}", f.line());
    }

    #[test]
    fn warnings_and_status_lines_are_skipped_and_garbage_refused() {
        let text =
            "WARN: not setting cpu_dma_latency to save battery power\n# Histogram\n000000 000001\n\
                    000001 000003\n000002 000000\n# Total: 000000004\n# Min Latencies: 00000\n\
                    # Avg Latencies: 00000\n# Max Latencies: 00007\n# Histogram Overflows: 00001\n\
                    # Histogram Overflow at cycle number:\n# Thread 0: 00003\n";
        let h = CtHist::from_output(text).unwrap();
        assert_eq!(h.samples(), 5);
        assert_eq!(h.quantile(0.2), Figure::Us(0));
        assert_eq!(h.quantile(0.5), Figure::Us(1));
        assert_eq!(h.quantile(0.8), Figure::Us(1));
        assert_eq!(h.quantile(0.99), Figure::Above(3));
        assert!(CtHist::from_output("# Histogram\n").is_err());
        assert!(CtHist::from_output("000000 000001\n000005 000001\n").is_err());
    }

    #[test]
    fn merged_slices_add_up_and_ratios_skip_figures_beyond_the_range() {
        let h = CtHist::from_output(SAMPLE).unwrap();
        let mut m = h.clone();
        m.merge(&h);
        assert_eq!(m.samples(), 2 * h.samples());
        assert_eq!(m.overflows, 2 * h.overflows);
        assert_eq!((m.min_us, m.max_us), (h.min_us, h.max_us));

        let ours = LoopFigures {
            samples: 10,
            p50_us: Figure::Us(20),
            p99_us: Figure::Us(45),
            p999_us: Figure::Us(90),
            max_us: Figure::Us(300),
        };
        let ct = LoopFigures {
            samples: 10,
            p50_us: Figure::Us(10),
            p99_us: Figure::Us(0),
            p999_us: Figure::Above(200),
            max_us: Figure::Us(600),
        };
        let r = FigureRatios::of(&ours, &ct);
        assert_eq!(r.p50, Some(2.0));
        assert_eq!(r.p99, None, "divisor 0");
        assert_eq!(r.p999, None, "beyond the range");
        assert_eq!(r.max, Some(0.5));
        let s = Spread::of([Some(1.2), None, Some(0.9), Some(1.0), Some(3.0)]);
        assert_eq!(
            (s.n, s.min, s.median, s.max),
            (4, Some(0.9), Some(1.1), Some(3.0))
        );
        assert_eq!(Spread::of([None]).median, None);
    }

    #[test]
    fn arguments_follow_the_bench_and_its_pm_qos() {
        let mut a = SliceArgs {
            cpu: 1,
            priority: 80,
            interval_us: 100,
            wakes: 5000,
            hist_max_us: 10_000,
            pm_qos: true,
        };
        assert_eq!(
            arguments(&a).join(" "),
            "-m -p80 -i100 -t1 -a1 -q -l5000 -h10000"
        );
        a.pm_qos = false;
        assert!(arguments(&a).ends_with(&["--laptop".to_string()]));
    }
}
