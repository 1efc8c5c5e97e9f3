//! Record rings: fixed-length `f64` rows in plain shared memory, one writer (a real-time process) and one
//! reader (the supervisor), docs/DESIGN.md section 5.
//!
//! A real-time loop does no I/O and takes no locks, so its records (one row per tick: the tick number and
//! the process's trace columns) go into a ring that the supervisor creates, owns and drains while the run
//! goes on. The ring is a plain file under `/dev/shm` (see [`ring_dir`]) mapped `MAP_SHARED` by both sides,
//! not a child's iceoryx2 segment, so a row written survives the death of the process that wrote it: the
//! pages belong to the file, which the supervisor holds, not to the writer.
//!
//! # Policy when full
//! The writer never blocks and never overwrites a row the reader has not consumed: when the ring is full
//! (`written - read == capacity_rows`) the *new* row is dropped and counted in `dropped`. So every row that
//! was accepted is eventually read, even if the writer dies right after, and every loss is counted where the
//! supervisor can report it. The caller sizes the ring in seconds of records (docs/DESIGN.md section 5); a
//! nominal run drops nothing.
//!
//! # File layout (native byte order; version [`RING_VERSION`])
//! The header is [`HEADER_BYTES`] (4 KiB) at offset 0; row `i` (0-based, counted since creation) lives in
//! slot `i % capacity_rows`, at byte `HEADER_BYTES + slot * row_len * 8`. Header fields (all naturally
//! aligned, accessed as atomics):
//!
//! | offset | type | field | written by |
//! |-------:|------|-------|------------|
//! | 0   | u64 | magic [`RING_MAGIC`] (`"EHA-RING"`, little-endian bytes), stored last at creation | creator |
//! | 8   | u32 | version | creator |
//! | 12  | u32 | header bytes (4096) | creator |
//! | 16  | u64 | `row_len` (f64 values per row) | creator |
//! | 24  | u64 | `capacity_rows` | creator |
//! | 32  | u32 | creator pid | creator |
//! | 40  | u64 | creator start time (clock ticks since boot, `/proc/<pid>/stat` field 22; 0 if unknown) | creator |
//! | 64  | u64 | `written`: rows ever accepted | writer |
//! | 72  | u64 | `dropped`: rows refused because the ring was full (or had the wrong length) | writer |
//! | 80  | u32 | writer pid (0 until a writer opens the ring) | writer |
//! | 84  | u32 | `writer_closed`: 1 once the writer finished cleanly | writer |
//! | 128 | u64 | `read`: rows consumed | reader |
//!
//! The writer's and the reader's counters sit on separate 64-byte cache lines, so the two sides do not
//! contend on one line at every row.
//!
//! # Memory ordering (single writer, single reader)
//! - Publishing a row: the writer copies the row into its slot with plain stores, then stores
//!   `written = i + 1` with `Release`. The reader loads `written` with `Acquire`; having seen `i + 1`, it
//!   sees every store the writer made before, so the row's data is complete (no torn rows).
//! - Freeing a slot: the reader copies rows `read..written` out, then stores `read` with `Release`. The
//!   writer loads `read` with `Acquire` before it computes the free space; having seen `read = r`, the
//!   reader's copies of rows `< r` happened before, so overwriting their slots cannot change a row being
//!   copied.
//! - Slots in `read..written` are therefore touched by no one but the reader, and slots outside it by no one
//!   but the writer: the plain (non-atomic) row accesses never race.
//! - The writer keeps its own copies of `written`, `dropped` and the last `read` it saw, so a push reloads
//!   the shared `read` only when the ring looks full. `writer_closed` is stored with `Release` after the last
//!   `written`, so a reader that sees it set (with `Acquire`) and then drains has every row.
//! - The creator fills the header and stores the magic last with `Release`; an opener loads the magic with
//!   `Acquire`, so a header with the right magic is complete.
//!
//! Counters are `u64` rows and never wrap in practice (2^64 rows at 1 MHz is 584 000 years). A peer that
//! breaks the protocol (a corrupted file, a second writer) can make values wrong but never makes this code
//! read or write outside the mapping or panic: every slot index is reduced modulo the capacity, and
//! inconsistent counters are treated as "full" by the writer and reported by
//! [`RingReader::protocol_violation`] on the reader side.
//!
//! # Lifecycle
//! The supervisor calls [`RingReader::create`] (`O_CREAT | O_EXCL`, mode 0600, so two runs never share a
//! ring), hands the path to the child on its command line, and the child calls [`RingWriter::open`], pushes
//! one row per tick and [`RingWriter::close`]s at a clean finish, so the reader tells "ended"
//! ([`RingReader::writer_closed`]) from "died". The file is unlinked when the reader is dropped (unless
//! [`RingReader::keep`]) or [`RingReader::remove`]d. Rings of a killed supervisor are removed by
//! [`remove_stale`], at every start and by `eha clean`.

use std::ffi::c_char;
use std::io;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::os::unix::ffi::OsStrExt;
use std::path::{Path, PathBuf};
use std::ptr::{self, NonNull};
use std::sync::atomic::{AtomicU32, AtomicU64, Ordering};

/// `"EHA-RING"` as a little-endian `u64`: the first 8 bytes of every ring file.
pub const RING_MAGIC: u64 = u64::from_le_bytes(*b"EHA-RING");
/// Version of the file layout described in the module documentation.
pub const RING_VERSION: u32 = 1;
/// Bytes reserved for the header at the start of the file; rows start here.
pub const HEADER_BYTES: usize = 4096;
/// File name prefix of every ring, the pattern [`remove_stale`] looks for.
pub const RING_PREFIX: &str = "eha-";
/// File name suffix of every ring.
pub const RING_SUFFIX: &str = ".ring";

/// Longest path accepted (bytes, without the terminating NUL), so paths are converted on the stack and
/// opening a ring allocates nothing.
const PATH_MAX_BYTES: usize = 4095;

/// Why a ring could not be created, opened or inspected. Every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum RingError {
    /// A system call failed.
    #[error("record ring {}: cannot {what}: {source}", .path.display())]
    Io {
        path: PathBuf,
        what: &'static str,
        source: io::Error,
    },
    /// `create` found the file already there: another run's ring, or a stale one.
    #[error(
        "record ring {}: already exists (another run's ring, or a stale one that `eha clean` removes)",
        .path.display()
    )]
    AlreadyExists { path: PathBuf },
    /// The path has a NUL byte or is longer than 4095 bytes.
    #[error("record ring {}: unusable path ({reason})", .path.display())]
    BadPath { path: PathBuf, reason: &'static str },
    /// The requested geometry is empty or does not fit in memory.
    #[error(
        "record ring {}: cannot hold {capacity_rows} rows of {row_len} values: {reason}",
        .path.display()
    )]
    InvalidSize {
        path: PathBuf,
        row_len: usize,
        capacity_rows: u64,
        reason: &'static str,
    },
    /// The file is not a ring: short, wrong magic, or a header that contradicts the file.
    #[error("record ring {}: not a valid ring: {reason}", .path.display())]
    BadHeader { path: PathBuf, reason: String },
    /// The file is a ring of another layout version.
    #[error(
        "record ring {}: layout version {found}, this build reads version {expected}",
        .path.display()
    )]
    Version {
        path: PathBuf,
        found: u32,
        expected: u32,
    },
    /// The ring's rows have another length than the writer's.
    #[error(
        "record ring {}: rows of {found} values, the writer writes rows of {expected}",
        .path.display()
    )]
    RowLen {
        path: PathBuf,
        found: u64,
        expected: usize,
    },
    /// Another writer opened this ring already (a ring has exactly one writer).
    #[error("record ring {}: already opened by writer pid {pid}", .path.display())]
    WriterTaken { path: PathBuf, pid: u32 },
}

/// Directory for rings: `/dev/shm` when it is a directory, else [`std::env::temp_dir`].
pub fn ring_dir() -> PathBuf {
    let shm = Path::new("/dev/shm");
    if shm.is_dir() {
        shm.to_path_buf()
    } else {
        std::env::temp_dir()
    }
}

/// The conventional ring path of one process of one run: `<ring_dir>/eha-<run_id>-<process>.ring`.
pub fn ring_path(run_id: &str, process: &str) -> PathBuf {
    ring_dir().join(format!("{RING_PREFIX}{run_id}-{process}{RING_SUFFIX}"))
}

// ---------------------------------------------------------------------------------------------------------
// Header

/// Identity: written once by the creator, before the magic is published.
#[repr(C)]
struct Identity {
    magic: AtomicU64,
    version: AtomicU32,
    header_bytes: AtomicU32,
    row_len: AtomicU64,
    capacity_rows: AtomicU64,
    creator_pid: AtomicU32,
    creator_start_ticks: AtomicU64,
}

/// The writer's cache line.
#[repr(C, align(64))]
struct WriterLine {
    written: AtomicU64,
    dropped: AtomicU64,
    writer_pid: AtomicU32,
    writer_closed: AtomicU32,
}

/// The reader's cache line.
#[repr(C, align(64))]
struct ReaderLine {
    read: AtomicU64,
}

/// The header at offset 0 of the file. All fields are atomics, so a shared reference to memory that
/// another process writes is sound.
#[repr(C, align(64))]
struct Header {
    id: Identity,
    writer: WriterLine,
    reader: ReaderLine,
}

const _: () = assert!(std::mem::size_of::<Header>() <= HEADER_BYTES);

/// Bytes of a ring of `row_len` values times `capacity_rows` rows, if that geometry is usable.
fn ring_bytes(row_len: u64, capacity_rows: u64) -> Result<usize, &'static str> {
    if row_len == 0 {
        return Err("rows must have at least one value");
    }
    if capacity_rows == 0 {
        return Err("the capacity must be at least one row");
    }
    let total = row_len
        .checked_mul(8)
        .and_then(|row_bytes| row_bytes.checked_mul(capacity_rows))
        .and_then(|data| data.checked_add(HEADER_BYTES as u64))
        .ok_or("the size overflows 64 bits")?;
    if total > i64::MAX as u64 || usize::try_from(total).is_err() {
        return Err("the size exceeds the address space");
    }
    Ok(total as usize)
}

// ---------------------------------------------------------------------------------------------------------
// System calls

/// Calls `f` with `path` as a NUL-terminated C string built on the stack (no allocation).
fn with_c_path<R>(path: &Path, f: impl FnOnce(*const c_char) -> R) -> Result<R, RingError> {
    let bytes = path.as_os_str().as_bytes();
    if bytes.len() > PATH_MAX_BYTES {
        return Err(RingError::BadPath {
            path: path.to_path_buf(),
            reason: "longer than 4095 bytes",
        });
    }
    if bytes.contains(&0) {
        return Err(RingError::BadPath {
            path: path.to_path_buf(),
            reason: "contains a NUL byte",
        });
    }
    let mut buf = [0u8; PATH_MAX_BYTES + 1];
    buf[..bytes.len()].copy_from_slice(bytes);
    Ok(f(buf.as_ptr().cast()))
}

fn io_err(path: &Path, what: &'static str, source: io::Error) -> RingError {
    RingError::Io {
        path: path.to_path_buf(),
        what,
        source,
    }
}

fn bad_header(path: &Path, reason: String) -> RingError {
    RingError::BadHeader {
        path: path.to_path_buf(),
        reason,
    }
}

fn open_fd(path: &Path, flags: libc::c_int, mode: libc::mode_t) -> Result<OwnedFd, RingError> {
    let flags = flags | libc::O_CLOEXEC | libc::O_NOFOLLOW;
    // SAFETY: `p` is a NUL-terminated path valid during the call; `mode` is passed as the variadic
    // argument open(2) reads when O_CREAT is set.
    let fd = with_c_path(path, |p| unsafe {
        libc::open(p, flags, libc::c_uint::from(mode))
    })?;
    if fd < 0 {
        let err = io::Error::last_os_error();
        if err.raw_os_error() == Some(libc::EEXIST) {
            return Err(RingError::AlreadyExists {
                path: path.to_path_buf(),
            });
        }
        return Err(io_err(path, "open the file", err));
    }
    // SAFETY: `fd` is a freshly opened descriptor that nothing else owns.
    Ok(unsafe { OwnedFd::from_raw_fd(fd) })
}

fn unlink(path: &Path) -> Result<(), RingError> {
    // SAFETY: `p` is a NUL-terminated path valid during the call.
    let rc = with_c_path(path, |p| unsafe { libc::unlink(p) })?;
    if rc != 0 {
        return Err(io_err(path, "remove the file", io::Error::last_os_error()));
    }
    Ok(())
}

/// A shared mapping of a whole ring file, unmapped on drop.
struct Mapping {
    base: NonNull<u8>,
    len: usize,
}

// SAFETY: the mapping is plain shared memory; which thread unmaps it does not matter. Concurrent access is
// governed by the ring protocol (atomics in the header, slot ownership by counters).
unsafe impl Send for Mapping {}

impl Mapping {
    /// Maps `len` bytes of `fd` shared. `populate` pre-faults the pages (MAP_POPULATE) so that the real-time
    /// writer takes no page fault on its first pass over the ring.
    fn map(
        fd: &OwnedFd,
        len: usize,
        writable: bool,
        populate: bool,
        path: &Path,
    ) -> Result<Mapping, RingError> {
        let prot = if writable {
            libc::PROT_READ | libc::PROT_WRITE
        } else {
            libc::PROT_READ
        };
        #[cfg(any(target_os = "linux", target_os = "android"))]
        let populate_flag = if populate { libc::MAP_POPULATE } else { 0 };
        #[cfg(not(any(target_os = "linux", target_os = "android")))]
        let populate_flag = {
            let _ = populate;
            0
        };
        // SAFETY: a fresh mapping chosen by the kernel (addr null) of an open descriptor; no existing
        // memory is affected.
        let addr = unsafe {
            libc::mmap(
                ptr::null_mut(),
                len,
                prot,
                libc::MAP_SHARED | populate_flag,
                fd.as_raw_fd(),
                0,
            )
        };
        if addr == libc::MAP_FAILED {
            return Err(io_err(path, "map the file", io::Error::last_os_error()));
        }
        let base = NonNull::new(addr.cast::<u8>())
            .ok_or_else(|| io_err(path, "map the file", io::Error::other("null mapping")))?;
        Ok(Mapping { base, len })
    }

    /// Maps an existing ring file whole, after checking it is at least a header long.
    fn map_existing(
        fd: &OwnedFd,
        writable: bool,
        populate: bool,
        path: &Path,
    ) -> Result<Mapping, RingError> {
        // SAFETY: `st` is written by fstat before it is read; zeroed is a valid `stat`.
        let mut st: libc::stat = unsafe { std::mem::zeroed() };
        // SAFETY: `fd` is open and `st` is a valid out-pointer.
        if unsafe { libc::fstat(fd.as_raw_fd(), &mut st) } != 0 {
            return Err(io_err(path, "stat the file", io::Error::last_os_error()));
        }
        let size = u64::try_from(st.st_size).unwrap_or(0);
        if size < HEADER_BYTES as u64 {
            return Err(bad_header(
                path,
                format!("{size} bytes, shorter than the {HEADER_BYTES}-byte header"),
            ));
        }
        let len = usize::try_from(size)
            .map_err(|_| bad_header(path, format!("{size} bytes exceed the address space")))?;
        Mapping::map(fd, len, writable, populate, path)
    }

    fn header(&self) -> &Header {
        // SAFETY: the mapping is at least HEADER_BYTES long (checked by every constructor), page-aligned
        // (so aligned for Header), and every Header field is an atomic, valid for any bit pattern.
        unsafe { &*self.base.as_ptr().cast::<Header>() }
    }

    /// Pointer to the first value of slot 0.
    fn rows(&self) -> *mut f64 {
        // SAFETY: HEADER_BYTES is within the mapping (constructors check it); the result is 8-aligned.
        unsafe { self.base.as_ptr().add(HEADER_BYTES).cast::<f64>() }
    }
}

impl Drop for Mapping {
    fn drop(&mut self) {
        // SAFETY: `base`/`len` describe a mapping this value made and nothing else unmaps; nothing borrows
        // it any more (borrows are tied to `&self`).
        unsafe {
            libc::munmap(self.base.as_ptr().cast(), self.len);
        }
    }
}

/// The identity of a mapped ring, after checking that the header is complete and agrees with the file.
#[derive(Debug, Clone, Copy)]
struct Geometry {
    row_len: u64,
    capacity_rows: u64,
    creator_pid: u32,
    creator_start_ticks: u64,
}

fn validate(map: &Mapping, path: &Path) -> Result<Geometry, RingError> {
    let id = &map.header().id;
    let magic = id.magic.load(Ordering::Acquire);
    if magic != RING_MAGIC {
        return Err(bad_header(
            path,
            format!("magic {magic:#018x}, expected {RING_MAGIC:#018x} (\"EHA-RING\")"),
        ));
    }
    let version = id.version.load(Ordering::Relaxed);
    if version != RING_VERSION {
        return Err(RingError::Version {
            path: path.to_path_buf(),
            found: version,
            expected: RING_VERSION,
        });
    }
    let header_bytes = id.header_bytes.load(Ordering::Relaxed);
    if header_bytes as usize != HEADER_BYTES {
        return Err(bad_header(
            path,
            format!("header of {header_bytes} bytes, expected {HEADER_BYTES}"),
        ));
    }
    let row_len = id.row_len.load(Ordering::Relaxed);
    let capacity_rows = id.capacity_rows.load(Ordering::Relaxed);
    let bytes = ring_bytes(row_len, capacity_rows).map_err(|reason| {
        bad_header(
            path,
            format!("{capacity_rows} rows of {row_len} values: {reason}"),
        )
    })?;
    if bytes != map.len {
        return Err(bad_header(
            path,
            format!(
                "{capacity_rows} rows of {row_len} values need {bytes} bytes, the file has {}",
                map.len
            ),
        ));
    }
    let creator_pid = id.creator_pid.load(Ordering::Relaxed);
    if creator_pid == 0 || creator_pid > i32::MAX as u32 {
        return Err(bad_header(path, format!("creator pid {creator_pid}")));
    }
    Ok(Geometry {
        row_len,
        capacity_rows,
        creator_pid,
        creator_start_ticks: id.creator_start_ticks.load(Ordering::Relaxed),
    })
}

// ---------------------------------------------------------------------------------------------------------
// Writer

/// The real-time side of a ring: pushes one row per tick. `push` makes no allocation, no system call and
/// takes no lock.
pub struct RingWriter {
    map: Mapping,
    rows: *mut f64,
    row_len: usize,
    capacity_rows: u64,
    /// Rows accepted so far (the shared `written` is a copy of this).
    written: u64,
    /// Rows refused so far (the shared `dropped` is a copy of this).
    dropped: u64,
    /// The reader's `read` as last loaded.
    read_seen: u64,
    /// `written % capacity_rows`, kept incrementally (no division per push).
    next_slot: usize,
}

// SAFETY: `rows` points into `map`, which the writer owns; moving both to another thread (the real-time
// thread) is fine. The writer is not `Sync`: `push` takes `&mut self`.
unsafe impl Send for RingWriter {}

impl std::fmt::Debug for RingWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RingWriter")
            .field("row_len", &self.row_len)
            .field("capacity_rows", &self.capacity_rows)
            .field("written", &self.written)
            .field("dropped", &self.dropped)
            .finish()
    }
}

impl RingWriter {
    /// Maps the ring at `path` (created by the supervisor) for writing rows of `row_len` values. Checks the
    /// magic, the version, the geometry against the file's size, the row length and the counters, and
    /// claims the ring: a second writer gets [`RingError::WriterTaken`]. The pages are pre-faulted. Allocates
    /// nothing unless it fails.
    pub fn open(path: &Path, row_len: usize) -> Result<RingWriter, RingError> {
        let fd = open_fd(path, libc::O_RDWR, 0)?;
        let map = Mapping::map_existing(&fd, true, true, path)?;
        drop(fd); // the mapping keeps the file's pages
        let geo = validate(&map, path)?;
        if geo.row_len != row_len as u64 {
            return Err(RingError::RowLen {
                path: path.to_path_buf(),
                found: geo.row_len,
                expected: row_len,
            });
        }
        let h = map.header();
        let pid = std::process::id();
        if let Err(other) =
            h.writer
                .writer_pid
                .compare_exchange(0, pid, Ordering::AcqRel, Ordering::Acquire)
        {
            return Err(RingError::WriterTaken {
                path: path.to_path_buf(),
                pid: other,
            });
        }
        let written = h.writer.written.load(Ordering::Acquire);
        let dropped = h.writer.dropped.load(Ordering::Acquire);
        let read = h.reader.read.load(Ordering::Acquire);
        if read > written || written - read > geo.capacity_rows {
            return Err(bad_header(
                path,
                format!(
                    "counters written {written}, read {read} impossible for {} rows",
                    geo.capacity_rows
                ),
            ));
        }
        let rows = map.rows();
        Ok(RingWriter {
            map,
            rows,
            row_len,
            capacity_rows: geo.capacity_rows,
            written,
            dropped,
            read_seen: read,
            // `written % capacity_rows < capacity_rows`, which fits usize (ring_bytes checked).
            next_slot: (written % geo.capacity_rows) as usize,
        })
    }

    /// Appends `row` and returns true, or, when the ring is full (the reader is `capacity_rows` behind),
    /// drops it, counts it in `dropped` and returns false. A row whose length is not `row_len` is dropped
    /// and counted the same way. Never blocks, never overwrites an unread row, allocates nothing, makes no
    /// system call.
    #[inline]
    pub fn push(&mut self, row: &[f64]) -> bool {
        if row.len() != self.row_len {
            return self.refuse();
        }
        // Wrapping: a reader that stored an impossible `read` (> written) makes the ring look full, never
        // makes the writer overwrite anything it should not.
        if self.written.wrapping_sub(self.read_seen) >= self.capacity_rows {
            // Acquire: the reader's copies of every row below `read` happened before we reuse their slots.
            self.read_seen = self.map.header().reader.read.load(Ordering::Acquire);
            if self.written.wrapping_sub(self.read_seen) >= self.capacity_rows {
                return self.refuse();
            }
        }
        // SAFETY: `next_slot < capacity_rows`, so the slot's `row_len` values lie inside the mapping
        // (ring_bytes matched the file's size); `row` has `row_len` values. The slot is outside
        // `read..written`, so the reader does not touch it until `written` below publishes it.
        unsafe {
            ptr::copy_nonoverlapping(
                row.as_ptr(),
                self.rows.add(self.next_slot * self.row_len),
                self.row_len,
            );
        }
        self.written += 1;
        self.next_slot += 1;
        if self.next_slot as u64 == self.capacity_rows {
            self.next_slot = 0;
        }
        // Release: the row's values are visible to a reader that sees this count.
        self.map
            .header()
            .writer
            .written
            .store(self.written, Ordering::Release);
        true
    }

    #[inline]
    fn refuse(&mut self) -> bool {
        self.dropped += 1;
        self.map
            .header()
            .writer
            .dropped
            .store(self.dropped, Ordering::Release);
        false
    }

    /// Rows accepted since the ring was created.
    pub fn written(&self) -> u64 {
        self.written
    }

    /// Rows refused since the ring was created.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Values per row.
    pub fn row_len(&self) -> usize {
        self.row_len
    }

    /// Rows the ring holds.
    pub fn capacity_rows(&self) -> u64 {
        self.capacity_rows
    }

    /// Marks a clean finish (`writer_closed`) and unmaps the ring. Every row pushed before is visible to a
    /// reader that sees the flag. Dropping a writer without `close` (or dying) leaves the flag clear, which
    /// the reader reports as "died".
    pub fn close(self) {
        // Release, after the last `written` store: a reader that sees the flag sees every row.
        self.map
            .header()
            .writer
            .writer_closed
            .store(1, Ordering::Release);
    }
}

// ---------------------------------------------------------------------------------------------------------
// Reader

/// The supervisor's side of a ring: creates the file, drains rows while the run goes on, reports the
/// writer's counters, and removes the file on drop (unless [`keep`](RingReader::keep)).
pub struct RingReader {
    path: PathBuf,
    map: Mapping,
    row_len: usize,
    capacity_rows: u64,
    /// Rows consumed (the shared `read` is a copy of this).
    read: u64,
    /// `read % capacity_rows`, kept incrementally.
    next_slot: usize,
    /// One row copied out of shared memory, handed to the drain callback.
    scratch: Vec<f64>,
    violation: bool,
    keep: bool,
}

// SAFETY: the reader owns its mapping; moving it to another thread is fine. Not `Sync`: `drain` takes
// `&mut self`.
unsafe impl Send for RingReader {}

impl std::fmt::Debug for RingReader {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RingReader")
            .field("path", &self.path)
            .field("row_len", &self.row_len)
            .field("capacity_rows", &self.capacity_rows)
            .field("read", &self.read)
            .finish()
    }
}

impl RingReader {
    /// Creates the ring file at `path` (`O_CREAT | O_EXCL`, mode 0600: an existing file is
    /// [`RingError::AlreadyExists`], so two runs never share a ring), sized for `capacity_rows` rows of
    /// `row_len` values and allocated up front (`posix_fallocate`), so that a full `/dev/shm` fails here
    /// rather than as a SIGBUS in the writer. Records this process as the creator. On failure the file is
    /// removed again.
    pub fn create(
        path: &Path,
        row_len: usize,
        capacity_rows: u64,
    ) -> Result<RingReader, RingError> {
        let len =
            ring_bytes(row_len as u64, capacity_rows).map_err(|reason| RingError::InvalidSize {
                path: path.to_path_buf(),
                row_len,
                capacity_rows,
                reason,
            })?;
        let fd = open_fd(path, libc::O_RDWR | libc::O_CREAT | libc::O_EXCL, 0o600)?;
        match Self::init(&fd, path, len, row_len, capacity_rows) {
            Ok(map) => Ok(RingReader {
                path: path.to_path_buf(),
                map,
                row_len,
                capacity_rows,
                read: 0,
                next_slot: 0,
                scratch: vec![0.0; row_len],
                violation: false,
                keep: false,
            }),
            Err(e) => {
                let _ = unlink(path);
                Err(e)
            }
        }
    }

    fn init(
        fd: &OwnedFd,
        path: &Path,
        len: usize,
        row_len: usize,
        capacity_rows: u64,
    ) -> Result<Mapping, RingError> {
        // `len <= i64::MAX` (ring_bytes), so it fits off_t.
        let off_len = len as libc::off_t;
        // SAFETY: plain system calls on an open descriptor.
        if unsafe { libc::ftruncate(fd.as_raw_fd(), off_len) } != 0 {
            return Err(io_err(path, "size the file", io::Error::last_os_error()));
        }
        // SAFETY: as above. posix_fallocate returns the error number instead of setting errno.
        let rc = unsafe { libc::posix_fallocate(fd.as_raw_fd(), 0, off_len) };
        if rc != 0 && rc != libc::EOPNOTSUPP && rc != libc::EINVAL {
            return Err(io_err(
                path,
                "allocate the file's pages",
                io::Error::from_raw_os_error(rc),
            ));
        }
        let map = Mapping::map(fd, len, true, false, path)?;
        let id = &map.header().id;
        id.version.store(RING_VERSION, Ordering::Relaxed);
        id.header_bytes
            .store(HEADER_BYTES as u32, Ordering::Relaxed);
        id.row_len.store(row_len as u64, Ordering::Relaxed);
        id.capacity_rows.store(capacity_rows, Ordering::Relaxed);
        let pid = std::process::id();
        id.creator_pid.store(pid, Ordering::Relaxed);
        id.creator_start_ticks
            .store(process_start_ticks(pid).unwrap_or(0), Ordering::Relaxed);
        // Counters are zero in a fresh file. Release: an opener that sees the magic sees the fields above.
        id.magic.store(RING_MAGIC, Ordering::Release);
        Ok(map)
    }

    /// Hands every row written and not yet read to `f`, oldest first, then publishes them as read (freeing
    /// their slots for the writer). Returns the number of rows handed over. `f` gets a copy of the row in
    /// the reader's own memory. If the writer's counter is impossible (more than `capacity_rows` unread, or
    /// below `read`), nothing is read and [`protocol_violation`](RingReader::protocol_violation) turns true.
    pub fn drain(&mut self, mut f: impl FnMut(&[f64])) -> usize {
        // Acquire: rows below `written` are complete.
        let written = self.map.header().writer.written.load(Ordering::Acquire);
        let available = written.wrapping_sub(self.read);
        if available > self.capacity_rows {
            self.violation = true;
            return 0;
        }
        let rows = self.map.rows();
        for _ in 0..available {
            // SAFETY: `next_slot < capacity_rows`, so the slot lies inside the mapping; it is in
            // `read..written`, which the writer does not touch until `read` is published below.
            unsafe {
                ptr::copy_nonoverlapping(
                    rows.add(self.next_slot * self.row_len),
                    self.scratch.as_mut_ptr(),
                    self.row_len,
                );
            }
            f(&self.scratch);
            self.next_slot += 1;
            if self.next_slot as u64 == self.capacity_rows {
                self.next_slot = 0;
            }
        }
        self.read = written;
        // Release: our copies of these rows happen before the writer reuses their slots.
        self.map
            .header()
            .reader
            .read
            .store(written, Ordering::Release);
        // `available <= capacity_rows`, which fits usize (ring_bytes checked).
        available as usize
    }

    /// Rows the writer has accepted so far.
    pub fn written(&self) -> u64 {
        self.map.header().writer.written.load(Ordering::Acquire)
    }

    /// Rows the writer has refused so far (ring full, or a row of the wrong length).
    pub fn dropped(&self) -> u64 {
        self.map.header().writer.dropped.load(Ordering::Acquire)
    }

    /// Rows consumed by [`drain`](RingReader::drain) so far.
    pub fn read(&self) -> u64 {
        self.read
    }

    /// Rows written and not yet drained.
    pub fn pending(&self) -> u64 {
        self.written().saturating_sub(self.read)
    }

    /// True once the writer called [`RingWriter::close`]. When this is true, a following `drain` gets every
    /// row the writer ever accepted; a writer that is gone with this false died (or dropped its writer
    /// without closing).
    pub fn writer_closed(&self) -> bool {
        self.map
            .header()
            .writer
            .writer_closed
            .load(Ordering::Acquire)
            != 0
    }

    /// The pid of the process that opened the ring for writing, if one has.
    pub fn writer_pid(&self) -> Option<u32> {
        match self.map.header().writer.writer_pid.load(Ordering::Acquire) {
            0 => None,
            pid => Some(pid),
        }
    }

    /// True when the writer's counters were ever seen impossible (a corrupted or foreign writer).
    pub fn protocol_violation(&self) -> bool {
        self.violation
    }

    /// The ring's file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Values per row.
    pub fn row_len(&self) -> usize {
        self.row_len
    }

    /// Rows the ring holds.
    pub fn capacity_rows(&self) -> u64 {
        self.capacity_rows
    }

    /// Leaves the file in place when the reader is dropped (for inspection after a failure).
    pub fn keep(&mut self) {
        self.keep = true;
    }

    /// Removes the file now and unmaps the ring. A writer still mapping it keeps writing into its own
    /// mapping, unseen.
    pub fn remove(mut self) -> Result<(), RingError> {
        self.keep = true; // Drop must not unlink a second time
        unlink(&self.path)
    }
}

impl Drop for RingReader {
    fn drop(&mut self) {
        if !self.keep {
            let _ = unlink(&self.path);
        }
    }
}

// ---------------------------------------------------------------------------------------------------------
// Stale rings

/// What [`remove_stale`] found.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct StaleSweep {
    /// Rings whose creator is dead, now removed.
    pub removed: Vec<PathBuf>,
    /// Rings whose creator is alive, left alone.
    pub live: Vec<PathBuf>,
    /// Files named like rings that are not valid rings (of this version), left alone: one may be a ring
    /// that another supervisor is creating at this instant, or one of another build.
    pub unreadable: Vec<PathBuf>,
}

/// Removes every ring `eha-*.ring` in `dir` whose creator process no longer exists (a supervisor that was
/// killed). A creator counts as dead when its pid does not exist, is a zombie, or belongs to a process
/// started at another time than the one recorded (pid reuse). Rings of live creators and files that are
/// not valid rings are left alone and listed. Call it with [`ring_dir`] at every start and from
/// `eha clean`.
pub fn remove_stale(dir: &Path) -> Result<StaleSweep, RingError> {
    let mut sweep = StaleSweep::default();
    let entries = std::fs::read_dir(dir).map_err(|e| io_err(dir, "list the directory", e))?;
    for entry in entries {
        let entry = entry.map_err(|e| io_err(dir, "list the directory", e))?;
        let name = entry.file_name();
        let name = name.as_bytes();
        let is_ring_name = name.len() > RING_PREFIX.len() + RING_SUFFIX.len()
            && name.starts_with(RING_PREFIX.as_bytes())
            && name.ends_with(RING_SUFFIX.as_bytes());
        if !is_ring_name || !entry.file_type().is_ok_and(|t| t.is_file()) {
            continue;
        }
        let path = entry.path();
        match probe(&path) {
            Ok(geo) if creator_alive(geo.creator_pid, geo.creator_start_ticks) => {
                sweep.live.push(path)
            }
            Ok(_) => match unlink(&path) {
                Ok(()) => sweep.removed.push(path),
                // Removed meanwhile by another sweep: gone either way.
                Err(RingError::Io { source, .. }) if source.kind() == io::ErrorKind::NotFound => {
                    sweep.removed.push(path)
                }
                Err(e) => return Err(e),
            },
            // Removed meanwhile: nothing to report.
            Err(RingError::Io { source, .. }) if source.kind() == io::ErrorKind::NotFound => {}
            // Not a ring, another version, or not ours to open.
            Err(_) => sweep.unreadable.push(path),
        }
    }
    sweep.removed.sort();
    sweep.live.sort();
    sweep.unreadable.sort();
    Ok(sweep)
}

/// Reads a ring's identity through a read-only mapping.
fn probe(path: &Path) -> Result<Geometry, RingError> {
    let fd = open_fd(path, libc::O_RDONLY, 0)?;
    let map = Mapping::map_existing(&fd, false, false, path)?;
    validate(&map, path)
}

/// Whether the process `pid`, started at `start_ticks` (0: unknown), still runs.
fn creator_alive(pid: u32, start_ticks: u64) -> bool {
    // pid 0 (and anything above pid_t's range) is no process: kill(0, ..) would address our own group.
    let pid_t = match libc::pid_t::try_from(pid) {
        Ok(p) if p > 0 => p,
        _ => return false,
    };
    // SAFETY: signal 0 only checks that the process exists.
    if unsafe { libc::kill(pid_t, 0) } != 0
        && io::Error::last_os_error().raw_os_error() == Some(libc::ESRCH)
    {
        return false;
    }
    // The pid exists (or belongs to another user: EPERM). Check it is the same process and not a zombie.
    match proc_stat(pid) {
        Some((state, start)) => {
            !matches!(state, 'Z' | 'X') && (start_ticks == 0 || start == start_ticks)
        }
        None => true, // no /proc: trust the pid
    }
}

/// Start time of process `pid` in clock ticks since boot (`/proc/<pid>/stat` field 22).
fn process_start_ticks(pid: u32) -> Option<u64> {
    proc_stat(pid).map(|(_, start)| start)
}

/// State letter and start time of process `pid`, from `/proc/<pid>/stat`.
fn proc_stat(pid: u32) -> Option<(char, u64)> {
    let text = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    parse_proc_stat(&text)
}

/// Parses the state (field 3) and start time (field 22) of a `/proc/<pid>/stat` line. The command name
/// (field 2) is in parentheses and may itself contain spaces and parentheses, so fields are counted after
/// the last `)`.
fn parse_proc_stat(text: &str) -> Option<(char, u64)> {
    let after = &text[text.rfind(')')? + 1..];
    let mut fields = after.split_whitespace();
    let state = fields.next()?.chars().next()?;
    // `fields` now stands after field 3; field 22 is 19 further on.
    let start = fields.nth(18)?.parse().ok()?;
    Some((state, start))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::mem::offset_of;

    #[test]
    fn header_layout_is_the_documented_one() {
        assert_eq!(offset_of!(Header, id) + offset_of!(Identity, magic), 0);
        assert_eq!(offset_of!(Identity, version), 8);
        assert_eq!(offset_of!(Identity, header_bytes), 12);
        assert_eq!(offset_of!(Identity, row_len), 16);
        assert_eq!(offset_of!(Identity, capacity_rows), 24);
        assert_eq!(offset_of!(Identity, creator_pid), 32);
        assert_eq!(offset_of!(Identity, creator_start_ticks), 40);
        let w = offset_of!(Header, writer);
        assert_eq!(w, 64);
        assert_eq!(w + offset_of!(WriterLine, written), 64);
        assert_eq!(w + offset_of!(WriterLine, dropped), 72);
        assert_eq!(w + offset_of!(WriterLine, writer_pid), 80);
        assert_eq!(w + offset_of!(WriterLine, writer_closed), 84);
        assert_eq!(
            offset_of!(Header, reader) + offset_of!(ReaderLine, read),
            128
        );
        assert_eq!(std::mem::size_of::<Header>(), 192);
    }

    #[test]
    fn magic_spells_eha_ring() {
        assert_eq!(&RING_MAGIC.to_le_bytes(), b"EHA-RING");
    }

    #[test]
    fn sizes_are_checked() {
        assert_eq!(ring_bytes(40, 100), Ok(HEADER_BYTES + 40 * 8 * 100));
        assert!(ring_bytes(0, 100).is_err());
        assert!(ring_bytes(40, 0).is_err());
        assert!(ring_bytes(u64::MAX / 4, 2).is_err());
        assert!(ring_bytes(1 << 30, 1 << 30).is_err());
    }

    #[test]
    fn proc_stat_fields_are_counted_after_the_command_name() {
        // A command name with spaces and parentheses; start time 987654 at field 22.
        let line =
            "4242 (a (b) c) S 1 4242 4242 0 -1 4194560 100 0 0 0 1 2 0 0 20 0 1 0 987654 1000 10 \
                    18446744073709551615 1 1 0 0 0 0 0 0 0 0 0 0 17 1 0 0 0 0 0";
        assert_eq!(parse_proc_stat(line), Some(('S', 987654)));
        assert_eq!(parse_proc_stat("12 (x) Z 1"), None);
        assert_eq!(parse_proc_stat("garbage"), None);
    }

    #[test]
    fn this_process_is_alive_and_its_start_time_is_known() {
        let pid = std::process::id();
        let start = process_start_ticks(pid).expect("/proc/self/stat");
        assert!(creator_alive(pid, start));
        assert!(creator_alive(pid, 0));
        // Same pid, another start time: a reused pid, so the recorded creator is dead.
        assert!(!creator_alive(pid, start + 1));
        assert!(!creator_alive(0, 0));
        assert!(!creator_alive(u32::MAX, 0));
    }

    #[test]
    fn paths_are_converted_without_nul_and_within_path_max() {
        assert!(matches!(
            with_c_path(Path::new("a\0b"), |_| ()),
            Err(RingError::BadPath { .. })
        ));
        let long = PathBuf::from("x".repeat(PATH_MAX_BYTES + 1));
        assert!(matches!(
            with_c_path(&long, |_| ()),
            Err(RingError::BadPath { .. })
        ));
        let ok = with_c_path(Path::new("/dev/shm/x"), |p| {
            // SAFETY: `p` is NUL-terminated, valid during the closure.
            unsafe { std::ffi::CStr::from_ptr(p) }.to_bytes().to_vec()
        })
        .unwrap();
        assert_eq!(ok, b"/dev/shm/x");
    }

    #[test]
    fn ring_path_follows_the_naming_convention() {
        let p = ring_path("20250101-abc", "plant");
        assert_eq!(
            p.file_name().and_then(|n| n.to_str()),
            Some("eha-20250101-abc-plant.ring")
        );
        assert_eq!(p.parent(), Some(ring_dir().as_path()));
    }
}
