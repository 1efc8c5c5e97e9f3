//! Writes a sample interval log and the matching percentile file, to check them with
//! HdrHistogram's own reader:
//!
//! ```text
//! cargo run -p latency --example sample_interval_log -- /tmp
//! java -cp /usr/share/java/hdrhistogram.jar org.HdrHistogram.HistogramLogProcessor \
//!     -i /tmp/latency_sample.hlog -tag bare -outputValueUnitRatio 1000 -o /tmp/latency_java_bare
//! diff /tmp/latency_sample_bare.hgrm /tmp/latency_java_bare.hgrm
//! ```
//!
//! The log holds 5 one-second-spaced intervals of a real bare loop (tag `bare`, 1000 cycles at
//! 200 us each) and of a synthetic distribution (tag `synthetic`). The `.hgrm` files are our
//! percentile text of all intervals of one tag merged; only the `#[Buckets = ...]` line may
//! differ from Java's, whose merged histogram auto-resizes to the data.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::PathBuf;
use std::time::{Duration, SystemTime};

use latency::baseline::bare_loop;
use latency::export::{write_cyclictest_hist, write_percentiles, IntervalLogWriter};
use latency::LatencyHist;

const HIGHEST_NS: u64 = 10_000_000_000;
const INTERVALS: u64 = 5;
const PERIOD_NS: u64 = 200_000;
const CYCLES_PER_INTERVAL: u64 = 1000;

fn main() -> std::io::Result<()> {
    let dir = PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| "/tmp".into()));
    let log_path = dir.join("latency_sample.hlog");
    let mut log =
        IntervalLogWriter::new(BufWriter::new(File::create(&log_path)?), SystemTime::now())?;
    log.write_comment("[sample written by latency/examples/sample_interval_log.rs]")?;

    let mut interval = LatencyHist::new(HIGHEST_NS);
    let mut all_bare = LatencyHist::new(HIGHEST_NS);
    let mut all_synthetic = LatencyHist::new(HIGHEST_NS);
    let mut x: u64 = 0x2545_F491_4F6C_DD1D;
    for k in 0..INTERVALS {
        let start = Duration::from_secs(k);
        let length = Duration::from_nanos(PERIOD_NS * CYCLES_PER_INTERVAL);

        interval.reset();
        bare_loop(PERIOD_NS, CYCLES_PER_INTERVAL, &mut interval);
        log.write_interval("bare", start, length, &interval)?;
        all_bare.add(&interval);

        interval.reset();
        for _ in 0..50_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            interval.record(2_000 + x % 60_000 + if x % 1000 < 1 { x % 3_000_000 } else { 0 });
        }
        interval.add_missed(k);
        log.write_interval("synthetic", start, length, &interval)?;
        all_synthetic.add(&interval);
    }
    log.flush()?;

    for (name, h) in [("bare", &all_bare), ("synthetic", &all_synthetic)] {
        let mut f = BufWriter::new(File::create(
            dir.join(format!("latency_sample_{name}.hgrm")),
        )?);
        write_percentiles(h, &mut f)?;
        f.flush()?;
        println!("{name:10} {}", h.summary().line_us());
    }
    let mut f = BufWriter::new(File::create(dir.join("latency_sample_cyclictest.hist"))?);
    write_cyclictest_hist(&[&all_bare, &all_synthetic], 1000, &mut f)?;
    f.flush()?;
    println!("wrote {}", log_path.display());
    Ok(())
}
