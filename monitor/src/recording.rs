//! The run's recording: a bincode file written by a background thread so that disk
//! I/O never stalls the monitor's receive loop.
//!
//! File layout: the magic `SMDOBREC`, the format version (u32 little endian), then
//! frames (`recording/frame.rs`: a mark, the length twice, a CRC-32 of the payload, then
//! the bincode 2 payload, standard config, serde). The first frame is the
//! [`RecordingHeader`] (`recording/header.rs`), every later one a [`RecordItem`]; a
//! segment that ended cleanly ends with [`RecordItem::End`]. A file cut short (monitor
//! killed mid-write) reads up to its last whole frame; a damaged one reports where the
//! damage is and recovers every intact frame around it (`recording/read.rs`).

mod frame;
mod header;
mod read;
#[cfg(test)]
mod tests;

pub use header::{Host, RecordingHeader};
pub use read::{
    Damage, Recording, RunRecording, read_recording, read_recording_status, read_run, read_segments,
};

use crate::record::{CycleRecord, EventRecord};
use crossbeam::channel::{self, Receiver, RecvTimeoutError, Sender, TrySendError};
use serde::{Deserialize, Serialize};
use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Version of the file layout and of the record types; bump when either changes.
/// 3: checksummed frames, the header's provenance, the record's commanded torque,
/// state flags, controller id and stamps, the segment's end.
/// 4: the segment's end no longer counts torques (the monitor does not receive them).
pub const RECORDING_FORMAT_VERSION: u32 = 4;
const MAGIC: &[u8; 8] = b"SMDOBREC";
/// How long written items may sit in the BufWriter while the channel is idle.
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
            frame: Vec::new(),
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

    /// [`finish`](Self::finish) after ending the segment with `end` (waiting for room in
    /// the channel: the end must not be dropped). `end.dropped` is filled in here.
    pub fn finish_with(mut self, mut end: SegmentEnd) -> Result<RecordingStats, RecordingError> {
        end.dropped = self.dropped();
        if let Some(tx) = &self.tx {
            // A writer thread that already stopped reports its error from join.
            let _ = tx.send(RecordItem::End(end));
        }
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
    /// The payload being encoded, and its frame.
    buf: Vec<u8>,
    frame: Vec<u8>,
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
        if self.buf.len() > frame::MAX_FRAME as usize {
            return Err(RecordingError::Corrupt {
                path: path.to_path_buf(),
                offset: self.bytes,
                reason: format!("item of {} bytes is too large", self.buf.len()),
            });
        }
        self.frame.clear();
        frame::put(&mut self.frame, &self.buf);
        self.w
            .write_all(&self.frame)
            .map_err(|source| RecordingError::Io {
                path: path.to_path_buf(),
                source,
            })?;
        self.bytes += self.frame.len() as u64;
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
            RecordItem::End(_) => {}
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
