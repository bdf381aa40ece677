//! The run's recording: a bincode file written by a background thread so that disk
//! I/O never stalls the monitor's receive loop.
//!
//! File layout: the magic `SMDOBREC`, the format version (u32 little endian), then
//! frames of `u32 little-endian length + bincode 2 (standard config, serde) payload`.
//! The first frame is the [`RecordingHeader`], every later one a [`RecordItem`].
//! Because every item is length-delimited, a file cut short (monitor killed mid-write)
//! is readable up to its last whole item.

use crate::record::{CycleRecord, EventRecord};
use crossbeam::channel::{self, Receiver, RecvTimeoutError, Sender, TrySendError};
use serde::{Deserialize, Serialize};
use std::fs::File;
use std::io::{self, BufReader, BufWriter, Read, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Version of the file layout and of the record types; bump when either changes.
pub const RECORDING_FORMAT_VERSION: u32 = 1;
const MAGIC: &[u8; 8] = b"SMDOBREC";
/// Larger frames are corruption, not data (a record is under 1 KiB).
const MAX_FRAME: u32 = 1 << 24;
/// How long written items may sit in the BufWriter while the channel is idle.
const FLUSH_INTERVAL: Duration = Duration::from_millis(50);

/// Errors of writing or reading a recording.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: io::Error,
    },
    #[error("{path}: not a recording (bad magic)")]
    BadMagic { path: PathBuf },
    #[error("{path}: recording format version {found}, this build reads {expected}")]
    Version {
        path: PathBuf,
        found: u32,
        expected: u32,
    },
    #[error("{path}: corrupt frame at byte {offset}: {reason}")]
    Corrupt {
        path: PathBuf,
        offset: u64,
        reason: String,
    },
    #[error("recording encode: {0}")]
    Encode(#[from] bincode::error::EncodeError),
    #[error("recording writer thread panicked")]
    WriterPanicked,
}

/// First frame of a recording: what run it is.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecordingHeader {
    /// Must be [`RECORDING_FORMAT_VERSION`].
    pub format_version: u32,
    pub scenario: String,
    pub controller: String,
    pub mode: String,
    pub rate_hz: f64,
    pub dof: u32,
    /// Index of this file when a run is split into several recordings.
    pub segment: u32,
    pub run_id: String,
}

/// One item of a recording after the header.
// Cycles are the hot path: boxing the large variant would allocate once per cycle.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum RecordItem {
    Cycle(CycleRecord),
    Event(EventRecord),
}

/// The item was not recorded: the channel was full (or the writer thread stopped
/// after an I/O error, which [`RecordingWriter::finish`] reports). It is counted in
/// [`RecordingWriter::dropped`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("recording channel full: item dropped")]
pub struct Full;

/// What the writer thread wrote.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RecordingStats {
    pub cycles: u64,
    pub events: u64,
    /// Items the caller sent that were not recorded.
    pub dropped: u64,
    /// File size in bytes.
    pub bytes: u64,
}

/// Hands items to a background writer thread through a bounded channel.
pub struct RecordingWriter {
    tx: Option<Sender<RecordItem>>,
    handle: Option<JoinHandle<Result<RecordingStats, RecordingError>>>,
    dropped: AtomicU64,
}

impl RecordingWriter {
    /// Creates the file, writes the header, and starts the writer thread with a
    /// channel of `capacity` items (size it for the longest drain gap of the caller).
    pub fn spawn(
        path: PathBuf,
        header: RecordingHeader,
        capacity: usize,
    ) -> Result<RecordingWriter, RecordingError> {
        if header.format_version != RECORDING_FORMAT_VERSION {
            return Err(RecordingError::Version {
                path,
                found: header.format_version,
                expected: RECORDING_FORMAT_VERSION,
            });
        }
        let io_err = |source| RecordingError::Io {
            path: path.clone(),
            source,
        };
        let file = File::create(&path).map_err(io_err)?;
        let mut out = FrameWriter {
            w: BufWriter::with_capacity(1 << 16, file),
            buf: Vec::new(),
            bytes: 0,
        };
        out.raw(MAGIC).map_err(io_err)?;
        out.raw(&RECORDING_FORMAT_VERSION.to_le_bytes())
            .map_err(io_err)?;
        out.frame(&header, &path)?;
        out.w.flush().map_err(io_err)?;

        let (tx, rx) = channel::bounded(capacity.max(1));
        let handle = std::thread::Builder::new()
            .name("recording-writer".into())
            .spawn(move || write_loop(rx, out, path))
            .map_err(|source| RecordingError::Io {
                path: PathBuf::from("<writer thread>"),
                source,
            })?;
        Ok(RecordingWriter {
            tx: Some(tx),
            handle: Some(handle),
            dropped: AtomicU64::new(0),
        })
    }

    /// Queues one item without blocking; a full channel drops the item and counts it.
    pub fn send(&self, item: RecordItem) -> Result<(), Full> {
        let tx = self.tx.as_ref().expect("sender lives until finish");
        match tx.try_send(item) {
            Ok(()) => Ok(()),
            Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) => {
                self.dropped.fetch_add(1, Ordering::Relaxed);
                Err(Full)
            }
        }
    }

    /// Items dropped so far.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    /// Items queued and not yet taken by the writer thread.
    pub fn backlog(&self) -> usize {
        self.tx.as_ref().map_or(0, |t| t.len())
    }

    /// Closes the channel, lets the thread write everything queued, flushes and joins.
    pub fn finish(mut self) -> Result<RecordingStats, RecordingError> {
        self.join()
    }

    fn join(&mut self) -> Result<RecordingStats, RecordingError> {
        drop(self.tx.take());
        let handle = self.handle.take().expect("joined once");
        let mut stats = handle
            .join()
            .map_err(|_| RecordingError::WriterPanicked)??;
        stats.dropped = self.dropped();
        Ok(stats)
    }
}

impl Drop for RecordingWriter {
    /// A writer dropped without `finish` (early return) still flushes what it has.
    fn drop(&mut self) {
        if self.handle.is_some() {
            let _ = self.join();
        }
    }
}

struct FrameWriter {
    w: BufWriter<File>,
    buf: Vec<u8>,
    bytes: u64,
}

impl FrameWriter {
    fn raw(&mut self, b: &[u8]) -> io::Result<()> {
        self.w.write_all(b)?;
        self.bytes += b.len() as u64;
        Ok(())
    }

    fn frame<T: Serialize>(&mut self, v: &T, path: &Path) -> Result<(), RecordingError> {
        self.buf.clear();
        bincode::serde::encode_into_std_write(v, &mut self.buf, bincode::config::standard())?;
        let len = u32::try_from(self.buf.len())
            .ok()
            .filter(|&l| l <= MAX_FRAME)
            .ok_or_else(|| RecordingError::Corrupt {
                path: path.to_path_buf(),
                offset: self.bytes,
                reason: format!("item of {} bytes is too large", self.buf.len()),
            })?;
        let io_err = |source| RecordingError::Io {
            path: path.to_path_buf(),
            source,
        };
        self.w.write_all(&len.to_le_bytes()).map_err(io_err)?;
        self.w.write_all(&self.buf).map_err(io_err)?;
        self.bytes += 4 + u64::from(len);
        Ok(())
    }
}

fn write_loop(
    rx: Receiver<RecordItem>,
    mut out: FrameWriter,
    path: PathBuf,
) -> Result<RecordingStats, RecordingError> {
    let mut stats = RecordingStats::default();
    let mut last_flush = Instant::now();
    loop {
        let item = match rx.recv_timeout(FLUSH_INTERVAL) {
            Ok(item) => item,
            Err(RecvTimeoutError::Timeout) => {
                flush(&mut out, &path)?;
                last_flush = Instant::now();
                continue;
            }
            Err(RecvTimeoutError::Disconnected) => break,
        };
        out.frame(&item, &path)?;
        match item {
            RecordItem::Cycle(_) => stats.cycles += 1,
            RecordItem::Event(_) => stats.events += 1,
        }
        // Under steady load the BufWriter flushes itself when full; this bounds what a
        // kill can lose when the load is light.
        if last_flush.elapsed() >= FLUSH_INTERVAL {
            flush(&mut out, &path)?;
            last_flush = Instant::now();
        }
    }
    flush(&mut out, &path)?;
    stats.bytes = out.bytes;
    Ok(stats)
}

fn flush(out: &mut FrameWriter, path: &Path) -> Result<(), RecordingError> {
    out.w.flush().map_err(|source| RecordingError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// A recording read back.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    pub header: RecordingHeader,
    /// Every whole item, in file order.
    pub items: Vec<RecordItem>,
    /// The file ended inside an item (the writer was killed): that partial item is
    /// not in `items`.
    pub truncated: bool,
    /// Bytes of the partial last item (0 when not truncated).
    pub truncated_bytes: u64,
}

impl Recording {
    /// The cycle records, in file order.
    pub fn cycles(&self) -> Vec<CycleRecord> {
        self.items
            .iter()
            .filter_map(|i| match i {
                RecordItem::Cycle(c) => Some(*c),
                RecordItem::Event(_) => None,
            })
            .collect()
    }

    /// The events, in file order.
    pub fn events(&self) -> Vec<EventRecord> {
        self.items
            .iter()
            .filter_map(|i| match i {
                RecordItem::Event(e) => Some(e.clone()),
                RecordItem::Cycle(_) => None,
            })
            .collect()
    }
}

/// Reads a recording; a truncated last item is left out (see
/// [`read_recording_status`] to learn whether that happened).
pub fn read_recording(
    path: impl AsRef<Path>,
) -> Result<(RecordingHeader, Vec<RecordItem>), RecordingError> {
    let r = read_recording_status(path)?;
    Ok((r.header, r.items))
}

/// Reads a recording and says whether its last item was cut short.
pub fn read_recording_status(path: impl AsRef<Path>) -> Result<Recording, RecordingError> {
    let path = path.as_ref();
    let io_err = |source| RecordingError::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut r = BufReader::with_capacity(1 << 16, File::open(path).map_err(io_err)?);
    let mut prefix = [0u8; 12];
    if !read_full(&mut r, &mut prefix).map_err(io_err)?.is_whole() || &prefix[..8] != MAGIC {
        return Err(RecordingError::BadMagic {
            path: path.to_path_buf(),
        });
    }
    let found = u32::from_le_bytes(prefix[8..12].try_into().expect("4 bytes"));
    if found != RECORDING_FORMAT_VERSION {
        return Err(RecordingError::Version {
            path: path.to_path_buf(),
            found,
            expected: RECORDING_FORMAT_VERSION,
        });
    }
    let mut offset = prefix.len() as u64;
    let mut buf = Vec::new();
    let header: RecordingHeader = match read_frame(&mut r, &mut buf, path, offset)? {
        Frame::Whole => decode(&buf, path, offset)?,
        Frame::End | Frame::Partial(_) => {
            return Err(RecordingError::Corrupt {
                path: path.to_path_buf(),
                offset,
                reason: "header is missing or cut short".into(),
            });
        }
    };
    offset += 4 + buf.len() as u64;
    let mut items = Vec::new();
    loop {
        match read_frame(&mut r, &mut buf, path, offset)? {
            Frame::Whole => {
                items.push(decode(&buf, path, offset)?);
                offset += 4 + buf.len() as u64;
            }
            Frame::End => {
                return Ok(Recording {
                    header,
                    items,
                    truncated: false,
                    truncated_bytes: 0,
                });
            }
            Frame::Partial(n) => {
                return Ok(Recording {
                    header,
                    items,
                    truncated: true,
                    truncated_bytes: n,
                });
            }
        }
    }
}

enum Frame {
    Whole,
    /// Clean end of file at a frame boundary.
    End,
    /// End of file inside a frame, after this many bytes of it.
    Partial(u64),
}

enum Filled {
    Whole,
    Short(usize),
}

impl Filled {
    fn is_whole(&self) -> bool {
        matches!(self, Filled::Whole)
    }
}

/// Like `read_exact`, but reports how much it got when the file ends early.
fn read_full(r: &mut impl Read, buf: &mut [u8]) -> io::Result<Filled> {
    let mut got = 0;
    while got < buf.len() {
        match r.read(&mut buf[got..]) {
            Ok(0) => return Ok(Filled::Short(got)),
            Ok(n) => got += n,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(Filled::Whole)
}

fn read_frame(
    r: &mut impl Read,
    buf: &mut Vec<u8>,
    path: &Path,
    offset: u64,
) -> Result<Frame, RecordingError> {
    let io_err = |source| RecordingError::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut len = [0u8; 4];
    match read_full(r, &mut len).map_err(io_err)? {
        Filled::Short(0) => return Ok(Frame::End),
        Filled::Short(n) => return Ok(Frame::Partial(n as u64)),
        Filled::Whole => {}
    }
    let len = u32::from_le_bytes(len);
    if len > MAX_FRAME {
        return Err(RecordingError::Corrupt {
            path: path.to_path_buf(),
            offset,
            reason: format!("frame length {len} exceeds {MAX_FRAME}"),
        });
    }
    buf.resize(len as usize, 0);
    match read_full(r, buf).map_err(io_err)? {
        Filled::Whole => Ok(Frame::Whole),
        Filled::Short(n) => Ok(Frame::Partial(4 + n as u64)),
    }
}

fn decode<T: serde::de::DeserializeOwned>(
    buf: &[u8],
    path: &Path,
    offset: u64,
) -> Result<T, RecordingError> {
    let corrupt = |reason: String| RecordingError::Corrupt {
        path: path.to_path_buf(),
        offset,
        reason,
    };
    let (v, used) = bincode::serde::decode_from_slice(buf, bincode::config::standard())
        .map_err(|e| corrupt(e.to_string()))?;
    if used != buf.len() {
        return Err(corrupt(format!(
            "{} trailing bytes in frame",
            buf.len() - used
        )));
    }
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::MAX_DOF;

    struct TempDir(PathBuf);
    impl TempDir {
        fn new(tag: &str) -> Self {
            let p = std::env::temp_dir().join(format!("monitor-rec-{tag}-{}", std::process::id()));
            std::fs::create_dir_all(&p).unwrap();
            TempDir(p)
        }
    }
    impl Drop for TempDir {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    fn header() -> RecordingHeader {
        RecordingHeader {
            format_version: RECORDING_FORMAT_VERSION,
            scenario: "one_link".into(),
            controller: "smdob".into(),
            mode: "lockstep".into(),
            rate_hz: 1000.0,
            dof: 1,
            segment: 0,
            run_id: "test-run".into(),
        }
    }

    fn items(n: u64) -> Vec<RecordItem> {
        (0..n)
            .map(|k| {
                if k % 10 == 9 {
                    RecordItem::Event(EventRecord {
                        cycle: k,
                        t: k as f64 * 1e-3,
                        stamp_ns: 1_000_000 * k,
                        kind: "deadline_miss".into(),
                        detail: format!("cycle {k} missed"),
                    })
                } else {
                    let mut r = CycleRecord::zeroed(k, k as f64 * 1e-3, 1);
                    for j in 0..MAX_DOF {
                        r.q[j] = (k as f64 + j as f64).sin();
                        r.u[j] = -(k as f64) * 0.5 + j as f64;
                        r.e1[j] = 1e-7 * k as f64;
                    }
                    r.latency_ns = 1234 + k;
                    r.flags = (k % 4) as u32;
                    RecordItem::Cycle(r)
                }
            })
            .collect()
    }

    fn write(path: &Path, items: &[RecordItem]) -> RecordingStats {
        let w = RecordingWriter::spawn(path.to_path_buf(), header(), items.len() + 1).unwrap();
        for i in items {
            w.send(i.clone()).unwrap();
        }
        w.finish().unwrap()
    }

    #[test]
    fn recording_round_trips_every_item() {
        let dir = TempDir::new("roundtrip");
        let path = dir.0.join("rec.bin");
        let sent = items(1000);
        let stats = write(&path, &sent);
        assert_eq!((stats.cycles, stats.events, stats.dropped), (900, 100, 0));
        assert_eq!(stats.bytes, std::fs::metadata(&path).unwrap().len());
        let rec = read_recording_status(&path).unwrap();
        assert_eq!(rec.header, header());
        assert_eq!(rec.items, sent);
        assert!(!rec.truncated);
        assert_eq!(rec.cycles().len(), 900);
        assert_eq!(rec.events().len(), 100);
    }

    #[test]
    fn truncated_file_reads_whole_items() {
        let dir = TempDir::new("trunc");
        let path = dir.0.join("rec.bin");
        let sent = items(50);
        write(&path, &sent);
        let full = std::fs::read(&path).unwrap();
        // Find the file length after 20 items by writing them alone.
        let prefix_path = dir.0.join("prefix.bin");
        write(&prefix_path, &sent[..20]);
        let cut_at = std::fs::metadata(&prefix_path).unwrap().len() as usize;
        for extra in [0usize, 2, 4, 10] {
            // Cut inside the length (2), right after it (4), inside the payload (10).
            let cut = dir.0.join(format!("cut{extra}.bin"));
            std::fs::write(&cut, &full[..cut_at + extra]).unwrap();
            let rec = read_recording_status(&cut).unwrap();
            assert_eq!(rec.items, sent[..20], "cut +{extra}");
            assert_eq!(rec.truncated, extra > 0, "cut +{extra}");
            assert_eq!(rec.truncated_bytes, extra as u64);
            let (h, its) = read_recording(&cut).unwrap();
            assert_eq!((h, its.len()), (header(), 20));
        }
    }

    #[test]
    fn full_channel_is_counted_and_does_not_block() {
        let dir = TempDir::new("full");
        let path = dir.0.join("rec.bin");
        let w = RecordingWriter::spawn(path.clone(), header(), 4).unwrap();
        let burst = items(20_000);
        let start = Instant::now();
        let mut refused = 0u64;
        for i in burst {
            if w.send(i).is_err() {
                refused += 1;
            }
        }
        let elapsed = start.elapsed();
        // A burst far faster than the disk fills a 4-item channel; every refusal counts.
        assert!(
            refused > 0,
            "a 4-item channel must overflow under a 20k burst"
        );
        assert_eq!(w.dropped(), refused);
        assert!(
            elapsed < Duration::from_secs(2),
            "send blocked: {elapsed:?}"
        );
        let stats = w.finish().unwrap();
        assert_eq!(stats.dropped, refused);
        assert_eq!(stats.cycles + stats.events + refused, 20_000);
        let (_, back) = read_recording(&path).unwrap();
        assert_eq!(back.len() as u64, 20_000 - refused);
    }

    #[test]
    fn wrong_magic_or_version_is_an_error() {
        let dir = TempDir::new("bad");
        let p = dir.0.join("junk.bin");
        std::fs::write(&p, b"not a recording at all").unwrap();
        assert!(matches!(
            read_recording(&p),
            Err(RecordingError::BadMagic { .. })
        ));
        let mut bytes = MAGIC.to_vec();
        bytes.extend_from_slice(&99u32.to_le_bytes());
        std::fs::write(&p, &bytes).unwrap();
        assert!(matches!(
            read_recording(&p),
            Err(RecordingError::Version { found: 99, .. })
        ));
        let mut h = header();
        h.format_version = 0;
        assert!(matches!(
            RecordingWriter::spawn(dir.0.join("x.bin"), h, 8),
            Err(RecordingError::Version { .. })
        ));
        assert!(matches!(
            RecordingWriter::spawn(dir.0.join("no/such/dir/x.bin"), header(), 8),
            Err(RecordingError::Io { .. })
        ));
    }

    #[test]
    fn dropped_writer_still_flushes() {
        let dir = TempDir::new("drop");
        let path = dir.0.join("rec.bin");
        let sent = items(30);
        {
            let w = RecordingWriter::spawn(path.clone(), header(), 64).unwrap();
            for i in &sent {
                w.send(i.clone()).unwrap();
            }
        }
        let (_, back) = read_recording(&path).unwrap();
        assert_eq!(back, sent);
    }
}
