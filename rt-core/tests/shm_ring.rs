//! Record rings (docs/DESIGN.md section 5): rows arrive intact and in order across threads and processes, a full
//! ring drops the new rows and counts them, rows survive the writer's death, bad files are errors, `push`
//! allocates nothing, and stale rings of dead creators are removed.
//!
//! Every test uses its own ring names (pid + counter) so the tests run in parallel; readers remove their
//! files on drop, and the guards below remove everything else, even when a test fails.

use latency::alloc::{counting_active, thread_allocs, CountingAlloc};
use rt_core::shm_ring::{remove_stale, ring_dir, RingError, RingReader, RingWriter};
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::sync::Arc;

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

/// Values per row, as in a process's record (tick + ~40 trace columns).
const ROW_LEN: usize = 41;

static COUNTER: AtomicU32 = AtomicU32::new(0);

/// A ring path unique to this process and call.
fn unique_path(dir: &Path, tag: &str) -> PathBuf {
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    dir.join(format!("eha-test-{}-{n}-{tag}.ring", std::process::id()))
}

/// Removes a file (or directory tree) when dropped.
struct Cleanup(PathBuf);

impl Drop for Cleanup {
    fn drop(&mut self) {
        if self.0.is_dir() {
            let _ = std::fs::remove_dir_all(&self.0);
        } else {
            let _ = std::fs::remove_file(&self.0);
        }
    }
}

/// A private directory for tests that scan a whole directory.
fn private_dir(tag: &str) -> Cleanup {
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!("eha-ring-test-{}-{n}-{tag}", std::process::id()));
    std::fs::create_dir(&dir).unwrap();
    Cleanup(dir)
}

/// Value `col` of row `i`: distinct for every (row, column), with fractional and signed values, so a lost,
/// moved or torn value shows.
fn value(i: u64, col: usize) -> f64 {
    if col == 0 {
        i as f64
    } else {
        let v = (i * ROW_LEN as u64 + col as u64) as f64 * 0.125;
        if col.is_multiple_of(2) {
            -v
        } else {
            v
        }
    }
}

fn fill(row: &mut [f64], i: u64) {
    for (col, v) in row.iter_mut().enumerate() {
        *v = value(i, col);
    }
}

/// Asserts that `row` is row `i`, bit for bit.
fn check(row: &[f64], i: u64) {
    assert_eq!(row.len(), ROW_LEN);
    for (col, v) in row.iter().enumerate() {
        assert_eq!(
            v.to_bits(),
            value(i, col).to_bits(),
            "row {i} column {col}: {v} != {}",
            value(i, col)
        );
    }
}

/// Forks; the child runs `child` and leaves with `_exit(code)` (no destructors, no atexit, no unwinding);
/// returns the child's pid and exit code once it has been reaped.
fn fork_and_wait(child: impl FnOnce() -> i32) -> (libc::pid_t, i32) {
    // SAFETY: the child runs only `child` and `_exit`s; it never returns into the test harness.
    let pid = unsafe { libc::fork() };
    assert!(pid >= 0, "fork: {}", std::io::Error::last_os_error());
    if pid == 0 {
        let code = std::panic::catch_unwind(std::panic::AssertUnwindSafe(child)).unwrap_or(99);
        // SAFETY: ends the child at once.
        unsafe { libc::_exit(code) };
    }
    let mut status = 0;
    // SAFETY: waits for our own child.
    let rc = unsafe { libc::waitpid(pid, &mut status, 0) };
    assert_eq!(rc, pid, "waitpid: {}", std::io::Error::last_os_error());
    assert!(
        libc::WIFEXITED(status),
        "child ended by a signal: {status:#x}"
    );
    (pid, libc::WEXITSTATUS(status))
}

#[test]
fn rows_cross_between_threads_intact_in_order_and_counted() {
    const ROWS: u64 = 10_000;
    const CAPACITY: u64 = 256; // small: the ring wraps ~40 times and fills when the reader lags
    let path = unique_path(&ring_dir(), "roundtrip");
    let mut reader = RingReader::create(&path, ROW_LEN, CAPACITY).unwrap();
    let mut writer = RingWriter::open(&path, ROW_LEN).unwrap();

    // Stops the writer's retries if the reader (this thread) fails.
    let stop = Arc::new(AtomicBool::new(false));
    struct StopOnDrop(Arc<AtomicBool>);
    impl Drop for StopOnDrop {
        fn drop(&mut self) {
            self.0.store(true, Ordering::Relaxed);
        }
    }
    let _stop_guard = StopOnDrop(stop.clone());

    let writer_thread = std::thread::spawn(move || {
        let mut row = [0.0; ROW_LEN];
        let mut refused = 0u64;
        for i in 0..ROWS {
            fill(&mut row, i);
            // The ring never blocks: a full ring refuses the row, and this test retries it.
            while !writer.push(&row) {
                refused += 1;
                if stop.load(Ordering::Relaxed) {
                    return refused;
                }
                std::thread::yield_now();
            }
        }
        assert_eq!(writer.written(), ROWS);
        assert_eq!(writer.dropped(), refused);
        writer.close();
        refused
    });

    let mut next = 0u64;
    let mut drain = |reader: &mut RingReader| {
        reader.drain(|row| {
            check(row, next);
            next += 1;
        })
    };
    while !writer_thread.is_finished() {
        drain(&mut reader);
        std::thread::yield_now();
    }
    let refused = writer_thread.join().unwrap();
    drain(&mut reader);

    assert_eq!(next, ROWS, "every row read exactly once");
    assert_eq!(reader.read(), ROWS);
    assert_eq!(reader.written(), ROWS);
    assert_eq!(reader.dropped(), refused, "every refusal counted");
    assert_eq!(reader.pending(), 0);
    assert!(reader.writer_closed());
    assert_eq!(reader.writer_pid(), Some(std::process::id()));
    assert!(!reader.protocol_violation());
    reader.remove().unwrap();
    assert!(!path.exists());
}

#[test]
fn a_full_ring_keeps_the_oldest_rows_and_counts_the_dropped_ones() {
    let path = unique_path(&ring_dir(), "full");
    let mut reader = RingReader::create(&path, ROW_LEN, 100).unwrap();
    let mode = std::fs::metadata(&path).unwrap().permissions().mode();
    assert_eq!(
        mode & 0o077,
        0,
        "mode {mode:o}: the ring is private to its owner"
    );
    let mut writer = RingWriter::open(&path, ROW_LEN).unwrap();
    let mut row = [0.0; ROW_LEN];
    for i in 0..150 {
        fill(&mut row, i);
        assert_eq!(writer.push(&row), i < 100, "row {i}");
    }
    assert_eq!((writer.written(), writer.dropped()), (100, 50));
    assert_eq!((reader.written(), reader.dropped()), (100, 50));
    assert_eq!(reader.pending(), 100);

    // The first 100 rows were kept, none overwritten by the 50 refused ones.
    let mut seen = Vec::new();
    assert_eq!(reader.drain(|r| seen.push(r.to_vec())), 100);
    for (i, r) in seen.iter().enumerate() {
        check(r, i as u64);
    }

    // Draining freed the ring: the next rows go in (slots wrap around) and come out in order.
    for i in 150..250 {
        fill(&mut row, i);
        assert!(writer.push(&row), "row {i} after draining");
    }
    fill(&mut row, 250);
    assert!(!writer.push(&row), "full again");
    let mut next = 150;
    assert_eq!(
        reader.drain(|r| {
            check(r, next);
            next += 1;
        }),
        100
    );
    assert_eq!(
        (reader.written(), reader.dropped(), reader.read()),
        (200, 51, 200)
    );
    assert_eq!(reader.drain(|_| panic!("nothing left")), 0);

    // A row of the wrong length is refused and counted too, never written.
    assert!(!writer.push(&row[..ROW_LEN - 1]));
    assert_eq!((reader.written(), reader.dropped()), (200, 52));
    assert!(!reader.writer_closed());
}

/// Pushes rows `0..n` from a forked child, which then leaves with or without closing.
fn rows_survive_the_writer(close: bool) {
    const N: u64 = 500;
    let path = unique_path(&ring_dir(), if close { "closed" } else { "died" });
    let mut reader = RingReader::create(&path, ROW_LEN, 1000).unwrap();

    let (child, code) = fork_and_wait(|| {
        let Ok(mut w) = RingWriter::open(&path, ROW_LEN) else {
            return 10;
        };
        let mut row = [0.0; ROW_LEN];
        for i in 0..N {
            fill(&mut row, i);
            if !w.push(&row) {
                return 11;
            }
        }
        if close {
            w.close();
        }
        // Without close: the child dies here with the ring mapped, as a killed process would.
        0
    });
    assert_eq!(code, 0, "child failed (10: open, 11: push)");

    assert_eq!(reader.writer_closed(), close);
    assert_eq!(reader.writer_pid(), Some(child as u32));
    assert_eq!((reader.written(), reader.dropped()), (N, 0));
    let mut next = 0;
    assert_eq!(
        reader.drain(|r| {
            check(r, next);
            next += 1;
        }),
        N as usize
    );
    assert_eq!(next, N);
}

#[test]
fn rows_written_before_the_writer_dies_are_all_read() {
    rows_survive_the_writer(false);
}

#[test]
fn a_writer_that_closes_is_seen_as_ended() {
    rows_survive_the_writer(true);
}

#[test]
fn bad_files_and_wrong_geometry_are_errors() {
    let dir = ring_dir();

    // Garbage header, long enough to be a ring.
    let garbage = Cleanup(unique_path(&dir, "garbage"));
    std::fs::write(&garbage.0, vec![0xAB_u8; 4096 + 8 * ROW_LEN * 10]).unwrap();
    let e = RingWriter::open(&garbage.0, ROW_LEN).unwrap_err();
    assert!(matches!(e, RingError::BadHeader { .. }), "{e}");
    assert!(e.to_string().contains(&*garbage.0.to_string_lossy()), "{e}");

    // Shorter than a header, and empty.
    let short = Cleanup(unique_path(&dir, "short"));
    std::fs::write(&short.0, b"EHA-RING").unwrap();
    let e = RingWriter::open(&short.0, ROW_LEN).unwrap_err();
    assert!(matches!(e, RingError::BadHeader { .. }), "{e}");
    std::fs::write(&short.0, b"").unwrap();
    let e = RingWriter::open(&short.0, ROW_LEN).unwrap_err();
    assert!(matches!(e, RingError::BadHeader { .. }), "{e}");

    // A valid ring whose file was cut: the header no longer matches the size.
    let cut = unique_path(&dir, "cut");
    let reader = RingReader::create(&cut, ROW_LEN, 10).unwrap();
    let f = std::fs::OpenOptions::new().write(true).open(&cut).unwrap();
    f.set_len(4096 + 8).unwrap();
    let e = RingWriter::open(&cut, ROW_LEN).unwrap_err();
    assert!(matches!(e, RingError::BadHeader { .. }), "{e}");
    drop(reader);
    assert!(!cut.exists(), "the reader removes its file on drop");

    // Missing file.
    let e = RingWriter::open(&unique_path(&dir, "missing"), ROW_LEN).unwrap_err();
    assert!(matches!(e, RingError::Io { .. }), "{e}");

    // Wrong row length, a second writer, an existing file, an empty geometry.
    let path = unique_path(&dir, "geometry");
    let _reader = RingReader::create(&path, ROW_LEN, 10).unwrap();
    let e = RingWriter::open(&path, ROW_LEN + 1).unwrap_err();
    assert!(
        matches!(e, RingError::RowLen { found, expected, .. } if found == ROW_LEN as u64 && expected == ROW_LEN + 1),
        "{e}"
    );
    let _writer = RingWriter::open(&path, ROW_LEN).unwrap();
    let e = RingWriter::open(&path, ROW_LEN).unwrap_err();
    assert!(
        matches!(e, RingError::WriterTaken { pid, .. } if pid == std::process::id()),
        "{e}"
    );
    let e = RingReader::create(&path, ROW_LEN, 10).unwrap_err();
    assert!(matches!(e, RingError::AlreadyExists { .. }), "{e}");
    assert!(path.exists(), "a failed create leaves the other ring alone");

    for (row_len, cap) in [(0, 10), (ROW_LEN, 0), (usize::MAX / 4, 4)] {
        let p = unique_path(&dir, "size");
        let e = RingReader::create(&p, row_len, cap).unwrap_err();
        assert!(matches!(e, RingError::InvalidSize { .. }), "{e}");
        assert!(!p.exists());
    }
}

#[test]
fn push_and_drain_allocate_nothing() {
    const ROWS: u64 = 100_000;
    const CAPACITY: u64 = 1024;
    assert!(
        counting_active(),
        "the counting allocator must be installed"
    );
    let path = unique_path(&ring_dir(), "noalloc");
    let mut reader = RingReader::create(&path, ROW_LEN, CAPACITY).unwrap();
    let mut writer = RingWriter::open(&path, ROW_LEN).unwrap();
    let mut row = [0.0; ROW_LEN];
    let mut sum = 0.0;
    let mut drained = 0u64;

    let before = thread_allocs();
    for i in 0..ROWS {
        fill(&mut row, i);
        writer.push(&row);
        // Drain every 2048 pushes: each round fills the ring (1024 kept, 1024 refused), so both the kept
        // and the refused path of `push` run.
        if i % 2048 == 2047 {
            drained += reader.drain(|r| sum += r[0]) as u64;
        }
    }
    drained += reader.drain(|r| sum += r[0]) as u64;
    let allocs = thread_allocs() - before;
    assert_eq!(allocs, 0, "allocations in push/drain");

    // 48 full rounds of 2048 (1024 kept each), then 1696 rows of which 1024 are kept.
    let rounds = ROWS / 2048;
    let kept = rounds * CAPACITY + (ROWS - rounds * 2048).min(CAPACITY);
    assert_eq!(writer.written(), kept);
    assert_eq!(writer.dropped(), ROWS - kept);
    assert_eq!(drained, kept);
    // Kept rows are the first 1024 of each round of 2048: the sum of their tick numbers.
    let expected: u64 = (0..ROWS).filter(|i| i % 2048 < CAPACITY).sum();
    assert_eq!(sum, expected as f64);
}

#[test]
fn remove_stale_removes_rings_of_dead_creators_only() {
    let dir = private_dir("stale");
    let dead = unique_path(&dir.0, "dead");
    let live = unique_path(&dir.0, "live");
    let junk = dir.0.join("eha-junk.ring");
    let other = dir.0.join("other.ring");

    // A child creates a ring and dies without removing it, as a killed supervisor would.
    let (_child, code) = fork_and_wait(|| match RingReader::create(&dead, ROW_LEN, 10) {
        Ok(r) => {
            std::mem::forget(r);
            0
        }
        Err(_) => 10,
    });
    assert_eq!(code, 0, "child could not create its ring");
    assert!(dead.exists());

    let _live_reader = RingReader::create(&live, ROW_LEN, 10).unwrap();
    std::fs::write(&junk, [0u8; 16]).unwrap();
    std::fs::write(&other, [0u8; 16]).unwrap();

    let sweep = remove_stale(&dir.0).unwrap();
    assert_eq!(sweep.removed, vec![dead.clone()]);
    assert_eq!(sweep.live, vec![live.clone()]);
    assert_eq!(sweep.unreadable, vec![junk.clone()]);
    assert!(!dead.exists());
    assert!(live.exists());
    assert!(junk.exists(), "a file that is not a ring is left alone");
    assert!(
        other.exists(),
        "a file not named eha-*.ring is not looked at"
    );

    // Idempotent: a second sweep removes nothing more.
    let again = remove_stale(&dir.0).unwrap();
    assert!(again.removed.is_empty());
    assert_eq!(again.live, vec![live]);

    let e = remove_stale(&dir.0.join("absent")).unwrap_err();
    assert!(matches!(e, RingError::Io { .. }), "{e}");
}
