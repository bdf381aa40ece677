//! The run's recording: a bincode file written by a background thread so that disk
//! I/O never stalls the monitor's receive loop.
//!
//! File layout: the magic `SMDOBREC`, the format version (u32 little endian), then
//! frames (`recording/frame.rs`: a mark, the length twice, a CRC-32 of the payload, then
//! the bincode 2 payload, standard config, serde). The first frame is the
//! [`RecordingHeader`] (`recording/header.rs`), every later one a [`RecordItem`]; a
//! segment that ended cleanly ends with [`RecordItem::End`]. A file cut short (monitor
//! killed mid-write) reads up to its last whole frame; a damaged one reports where the
//! damage is and recovers every intact frame around it (`recording/stream.rs` reads a
//! segment frame by frame, `recording/read.rs` a run).

mod frame;
mod header;
mod limit;
mod read;
mod stream;
#[cfg(test)]
mod tests;

pub use header::{Host, RecordingHeader};
pub use limit::{WRITE_LIMIT_ENV, WriteLimit, write_limit_from_env};
pub use read::{
    Damage, Recording, RunReader, SegmentSummary, read_recording, read_recording_status,
    read_segments,
};
pub use stream::{SegmentReader, SegmentStatus};

use crate::record::{CycleRecord, EventRecord};
use crossbeam::channel::{self, Receiver, Sender, TrySendError};
use serde::{Deserialize, Serialize};
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Version of the file layout and of the record types; bump when either changes.
/// 3: checksummed frames, the header's provenance, the record's commanded torque,
/// state flags, controller id and stamps, the segment's end.
/// 4: the segment's end no longer counts torques (the monitor does not receive them).
/// 5: the record's `qd`, `e1` and `nominal_acc` are the monitor's, from the plant's
/// truth and the scenario; the telemetry's are kept as `claimed_qd`, `claimed_e1` and
/// `claimed_nominal_acc`.
pub const RECORDING_FORMAT_VERSION: u32 = 5;
const MAGIC: &[u8; 8] = b"SMDOBREC";
/// How long encoded items may wait on the caller's side before the writer gets them.
const FLUSH_INTERVAL: Duration = Duration::from_millis(50);

/// The file name of segment `n` of a run.
pub fn segment_file(n: u32) -> String {
    format!("recording-{n}.bin")
}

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
    #[error(
        "{path}: recording format version {found} is not readable by this build (it reads version {expected}); use the hil that wrote it"
    )]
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
    #[error("{path}: an item of {bytes} bytes is too large to record")]
    TooLarge { path: PathBuf, bytes: usize },
    #[error("recording encode: {0}")]
    Encode(#[from] bincode::error::EncodeError),
    #[error("recording writer thread panicked")]
    WriterPanicked,
}

/// One item of a recording after the header.
// Cycles are the hot path: boxing the large variant would allocate once per cycle.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum RecordItem {
    Cycle(CycleRecord),
    Event(EventRecord),
    /// The last item of a segment whose monitor finished: its own counters.
    End(SegmentEnd),
}

/// What the monitor knew when its segment ended: what the records alone cannot say.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SegmentEnd {
    /// Samples lost in transport (gaps in the state, truth and telemetry streams).
    pub lost: u64,
    /// Telemetry samples among them.
    pub telemetry_lost: u64,
    /// Items the writer could not take (channel full).
    pub dropped: u64,
    pub cycles_without_telemetry: u64,
    /// The plant's last cycle count, when it announced the end of the run.
    pub run_end: Option<u64>,
    /// How the plant was lost, if it was.
    pub plant_lost: Option<String>,
    /// The pids of the run's plant, controller and monitor as the monitor heard them
    /// (plain options: bincode cannot read back fields a serializer skips).
    pub pids: [Option<u32>; 3],
}

impl SegmentEnd {
    pub fn processes(&self) -> crate::ProcessMap {
        let [plant, controller, monitor] = self.pids;
        crate::ProcessMap {
            plant,
            controller,
            monitor,
        }
    }

    pub fn set_processes(&mut self, p: crate::ProcessMap) {
        self.pids = [p.plant, p.controller, p.monitor];
    }
}

/// The item was not recorded: the writer thread is behind by the writer's whole
/// capacity (or it stopped after an I/O error, which [`RecordingWriter::finish`]
/// reports). It is counted in [`RecordingWriter::dropped`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("recording channel full: item dropped")]
pub struct ItemDropped;

/// The writer thread stopped before the end (an I/O error: a full disk, say): what it
/// had written, and why it stopped.
#[derive(Debug, thiserror::Error)]
#[error("{error}")]
pub struct WriterFailed {
    pub stats: RecordingStats,
    #[source]
    pub error: RecordingError,
}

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

/// Items a block holds before it goes to the writer thread (about 70 KiB of cycles).
const BLOCK_ITEMS: u64 = 256;

/// Frames encoded on the caller's thread, handed to the writer thread whole: the
/// writer only writes bytes, and the caller pays one channel operation per block
/// rather than per cycle (at lockstep's rates the per-item hand-off, and copying each
/// 1 KiB record into and out of the channel, cost more than the encoding).
#[derive(Default)]
struct Block {
    bytes: Vec<u8>,
    cycles: u64,
    events: u64,
    /// When its first item came: a block older than `FLUSH_INTERVAL` is handed off.
    since: Option<Instant>,
}

impl Block {
    fn items(&self) -> u64 {
        self.cycles + self.events
    }
}

/// Encodes items into blocks of frames and hands them to a background writer thread
/// through a bounded channel.
pub struct RecordingWriter {
    tx: Option<Sender<Block>>,
    /// Written blocks' buffers, back from the writer thread for reuse (a fresh buffer
    /// per block would fault in and zero new pages every few hundred cycles).
    spare: Receiver<Vec<u8>>,
    handle: Option<JoinHandle<(RecordingStats, Option<RecordingError>)>>,
    pending: Block,
    /// Items the writer may be behind by before items are dropped.
    capacity: u64,
    /// A block is handed off when it holds this many items.
    block_items: u64,
    /// Payload scratch (reused: no allocation per item).
    payload: Vec<u8>,
    dropped: u64,
    /// Cycles among the dropped items.
    dropped_cycles: u64,
    /// Cycles accepted (queued for the writer thread).
    accepted_cycles: u64,
    /// Cycles the writer thread has written (it counts them as it writes).
    written_cycles: Arc<AtomicU64>,
    /// An item that could not be encoded (reported by `finish`).
    error: Option<RecordingError>,
    path: PathBuf,
}

impl RecordingWriter {
    /// Creates the file, writes the header, and starts the writer thread; the writer may
    /// fall `capacity` items behind (size it for the longest stall of the disk) before
    /// items are dropped.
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
        // A new file: a segment never overwrites one of another run, nor a link.
        let file = runtime::out_file::create_new(&path).map_err(|source| RecordingError::Io {
            path: path.clone(),
            source,
        })?;
        Self::spawn_into(path, file, header, capacity)
    }

    /// [`spawn`](Self::spawn) writing to `file` (`path` names it in errors).
    pub fn spawn_into(
        path: PathBuf,
        mut file: impl Write + Send + 'static,
        header: RecordingHeader,
        capacity: usize,
    ) -> Result<RecordingWriter, RecordingError> {
        let io_err = |source| RecordingError::Io {
            path: path.clone(),
            source,
        };
        let mut start = Vec::new();
        start.extend_from_slice(MAGIC);
        start.extend_from_slice(&RECORDING_FORMAT_VERSION.to_le_bytes());
        let mut payload = Vec::new();
        encode_frame(&mut start, &mut payload, &header, &path)?;
        file.write_all(&start).map_err(io_err)?;

        let capacity = capacity.max(1) as u64;
        let block_items = BLOCK_ITEMS.min(capacity);
        let blocks = capacity.div_ceil(block_items) as usize;
        let (tx, rx) = channel::bounded(blocks);
        let (spare_tx, spare) = channel::bounded(blocks + 1);
        let bytes = start.len() as u64;
        let thread_path = path.clone();
        let written_cycles = Arc::new(AtomicU64::new(0));
        let written = Arc::clone(&written_cycles);
        let handle = std::thread::Builder::new()
            .name("recording-writer".into())
            .spawn(move || write_loop(rx, spare_tx, file, bytes, thread_path, written))
            .map_err(|source| RecordingError::Io {
                path: PathBuf::from("<writer thread>"),
                source,
            })?;
        Ok(RecordingWriter {
            tx: Some(tx),
            spare,
            handle: Some(handle),
            pending: Block::default(),
            capacity,
            block_items,
            payload,
            dropped: 0,
            dropped_cycles: 0,
            accepted_cycles: 0,
            written_cycles,
            error: None,
            path,
        })
    }

    /// Queues one item without blocking. Items wait in the current block while the
    /// writer thread is behind; once it is `capacity` items behind, the item is dropped
    /// and counted.
    pub fn send(&mut self, item: RecordItem) -> Result<(), ItemDropped> {
        let cycle = u64::from(matches!(item, RecordItem::Cycle(_)));
        if (self.pending.items() >= self.capacity && !self.hand_off()) || !self.encode(&item) {
            self.dropped += 1;
            self.dropped_cycles += cycle;
            return Err(ItemDropped);
        }
        self.accepted_cycles += cycle;
        self.pending.since.get_or_insert_with(Instant::now);
        match item {
            RecordItem::Cycle(_) => self.pending.cycles += 1,
            RecordItem::Event(_) => self.pending.events += 1,
            RecordItem::End(_) => {}
        }
        if self.pending.items() >= self.block_items {
            self.hand_off();
        }
        Ok(())
    }

    /// Hands the current block to the writer thread if it has waited `FLUSH_INTERVAL`
    /// (call it now and then: it bounds what a killed monitor loses when the load is
    /// light).
    pub fn hand_off_if_due(&mut self) {
        if self
            .pending
            .since
            .is_some_and(|t| t.elapsed() >= FLUSH_INTERVAL)
        {
            self.hand_off();
        }
    }

    /// Hands the current block to the writer thread; false if the thread is behind
    /// (the block stays pending) or gone (its items are counted as dropped).
    fn hand_off(&mut self) -> bool {
        let tx = self.tx.as_ref().expect("sender lives until finish");
        if tx.is_full() {
            return false;
        }
        let next = Block {
            bytes: self.spare.try_recv().unwrap_or_default(),
            ..Block::default()
        };
        let block = std::mem::replace(&mut self.pending, next);
        match tx.try_send(block) {
            Ok(()) => true,
            Err(TrySendError::Full(block)) => {
                self.pending = block;
                false
            }
            Err(TrySendError::Disconnected(block)) => {
                self.count_lost(&block);
                true
            }
        }
    }

    /// A block the writer thread will never write.
    fn count_lost(&mut self, block: &Block) {
        self.dropped += block.items();
        self.dropped_cycles += block.cycles;
        self.accepted_cycles -= block.cycles;
    }

    /// The file written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Items dropped so far.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// The writer thread has stopped before the end (an I/O error, which
    /// [`finish`](Self::finish) reports): nothing more reaches the file.
    pub fn failed(&self) -> bool {
        self.handle.as_ref().is_none_or(|h| h.is_finished())
    }

    /// Cycles offered to the writer that are not (and, if it failed, will not be) in
    /// the file: those dropped, and once the writer thread has failed, every one it did
    /// not write.
    pub fn cycles_not_recorded(&self) -> u64 {
        let queued = if self.failed() {
            let written = self.written_cycles.load(Ordering::Relaxed);
            self.accepted_cycles.saturating_sub(written)
        } else {
            0
        };
        self.dropped_cycles + queued
    }

    /// Hands off what is pending, closes the channel, lets the thread write everything
    /// queued, and joins.
    pub fn finish(mut self) -> Result<RecordingStats, WriterFailed> {
        self.join()
    }

    /// [`finish`](Self::finish) after ending the segment with `end` (waiting for room in
    /// the channel: the end must not be dropped). `end.dropped` is filled in here.
    pub fn finish_with(mut self, mut end: SegmentEnd) -> Result<RecordingStats, WriterFailed> {
        end.dropped = self.dropped;
        self.encode(&RecordItem::End(end));
        self.join()
    }

    /// Appends `item` to the pending block; false (the error kept for `finish`) if it
    /// cannot be encoded.
    fn encode(&mut self, item: &RecordItem) -> bool {
        let encoded = encode_frame(&mut self.pending.bytes, &mut self.payload, item, &self.path);
        encoded.map_err(|e| self.error.get_or_insert(e)).is_ok()
    }

    fn join(&mut self) -> Result<RecordingStats, WriterFailed> {
        if let Some(tx) = self.tx.take() {
            let block = std::mem::take(&mut self.pending);
            // Waits for room: what is pending at the end is never dropped. A writer
            // thread that already stopped reports its error from join.
            if !block.bytes.is_empty()
                && let Err(channel::SendError(block)) = tx.send(block)
            {
                self.count_lost(&block);
            }
        }
        let handle = self.handle.take().expect("joined once");
        let (mut stats, error) = match handle.join() {
            Ok((stats, error)) => (stats, error),
            Err(_) => (
                RecordingStats::default(),
                Some(RecordingError::WriterPanicked),
            ),
        };
        stats.dropped = self.dropped;
        match error.or(self.error.take()) {
            Some(error) => Err(WriterFailed { stats, error }),
            None => Ok(stats),
        }
    }
}

impl Drop for RecordingWriter {
    /// A writer dropped without `finish` (early return) still writes what it has.
    fn drop(&mut self) {
        if self.handle.is_some() {
            let _ = self.join();
        }
    }
}

/// Appends `v` to `out` as one frame (`payload` is scratch for its encoding).
fn encode_frame<T: Serialize>(
    out: &mut Vec<u8>,
    payload: &mut Vec<u8>,
    v: &T,
    path: &Path,
) -> Result<(), RecordingError> {
    payload.clear();
    bincode::serde::encode_into_std_write(v, payload, bincode::config::standard())?;
    if payload.len() > frame::MAX_FRAME as usize {
        return Err(RecordingError::TooLarge {
            path: path.to_path_buf(),
            bytes: payload.len(),
        });
    }
    frame::put(out, payload);
    Ok(())
}

/// The writer thread: writes each block as it comes, so that what the caller handed
/// off is in the file (the page cache) at once. It stops at the first write that fails,
/// with what it wrote up to the failing block.
fn write_loop(
    rx: Receiver<Block>,
    spare: Sender<Vec<u8>>,
    mut file: impl Write,
    header_bytes: u64,
    path: PathBuf,
    written_cycles: Arc<AtomicU64>,
) -> (RecordingStats, Option<RecordingError>) {
    let mut stats = RecordingStats {
        bytes: header_bytes,
        ..RecordingStats::default()
    };
    for block in rx {
        if let Err(source) = file.write_all(&block.bytes) {
            let path = path.clone();
            return (stats, Some(RecordingError::Io { path, source }));
        }
        stats.bytes += block.bytes.len() as u64;
        stats.cycles += block.cycles;
        stats.events += block.events;
        written_cycles.store(stats.cycles, Ordering::Relaxed);
        let mut buffer = block.bytes;
        buffer.clear();
        let _ = spare.try_send(buffer);
    }
    (stats, None)
}
