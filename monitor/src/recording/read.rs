//! Reading a recording back: every intact frame, in file order. A file cut short (the
//! writer was killed) loses only its partial last frame; damage inside the file (a
//! failed checksum, a broken frame head, an undecodable payload) is reported with its
//! byte offset, and reading resumes at the next intact frame. [`RunReader`] streams a
//! run's segments item by item (what the recording tools use: their memory does not
//! grow with the run); [`Recording`] is one segment held whole.

use super::stream::{SegmentReader, SegmentStatus};
use super::{RecordItem, RecordingError, RecordingHeader, SegmentEnd, segment_file};
use crate::record::{CycleRecord, EventRecord};
use std::path::{Path, PathBuf};

/// A stretch of a file that held no intact frame.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Damage {
    /// Byte offset where the damage starts.
    pub offset: u64,
    /// Bytes skipped up to the next intact frame (or the end of the file).
    pub bytes: u64,
    pub reason: String,
}

/// A recording read back.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    pub header: RecordingHeader,
    /// Every intact item, in file order.
    pub items: Vec<RecordItem>,
    /// The file ended inside a frame (the writer was killed): that partial frame is
    /// not in `items`.
    pub truncated: bool,
    /// Bytes of the partial last frame (0 when not truncated).
    pub truncated_bytes: u64,
    /// Damaged stretches, in file order (empty for an intact file).
    pub damage: Vec<Damage>,
}

impl Recording {
    /// The cycle records, in file order.
    pub fn cycles(&self) -> Vec<CycleRecord> {
        self.pick(|i| match i {
            RecordItem::Cycle(c) => Some(*c),
            _ => None,
        })
    }

    /// The events, in file order.
    pub fn events(&self) -> Vec<EventRecord> {
        self.pick(|i| match i {
            RecordItem::Event(e) => Some(*e),
            _ => None,
        })
    }

    /// The segment's end, if its monitor finished.
    pub fn end(&self) -> Option<&SegmentEnd> {
        self.items.iter().rev().find_map(|i| match i {
            RecordItem::End(e) => Some(e),
            _ => None,
        })
    }

    fn pick<T>(&self, f: impl Fn(&RecordItem) -> Option<T>) -> Vec<T> {
        self.items.iter().filter_map(f).collect()
    }

    /// One line on what is wrong with the file, if anything is: the first damage's
    /// offset and how much was skipped.
    pub fn damage_summary(&self) -> Option<String> {
        let first = self.damage.first()?;
        let bytes: u64 = self.damage.iter().map(|d| d.bytes).sum();
        Some(format!(
            "damaged at byte {} ({}); {} damaged stretch(es), {bytes} bytes skipped, {} intact items recovered",
            first.offset,
            first.reason,
            self.damage.len(),
            self.items.len()
        ))
    }
}

/// Reads a recording; a truncated last item or damage is left out (see
/// [`read_recording_status`] to learn whether that happened).
pub fn read_recording(
    path: impl AsRef<Path>,
) -> Result<(RecordingHeader, Vec<RecordItem>), RecordingError> {
    let r = read_recording_status(path)?;
    Ok((r.header, r.items))
}

/// Every segment of the run in `dir` (`recording-0.bin`, `recording-1.bin`, ...), in
/// order, up to the first missing one.
pub fn read_segments(dir: &Path) -> Result<Vec<(PathBuf, Recording)>, RecordingError> {
    let mut out = Vec::new();
    for n in 0.. {
        let path = dir.join(segment_file(n));
        if !path.exists() {
            break;
        }
        let recording = read_recording_status(&path)?;
        out.push((path, recording));
    }
    Ok(out)
}

/// Reads a recording and says whether its last item was cut short and where it is
/// damaged. Refused: a file that is not a recording, of another format version, or
/// whose header is damaged (nothing could be made of the rest).
pub fn read_recording_status(path: impl AsRef<Path>) -> Result<Recording, RecordingError> {
    let mut reader = SegmentReader::open(path)?;
    let mut items = Vec::new();
    while let Some(item) = reader.next_item()? {
        items.push(item);
    }
    let status = reader.status().clone();
    Ok(Recording {
        header: reader.header().clone(),
        items,
        truncated: status.truncated,
        truncated_bytes: status.truncated_bytes,
        damage: status.damage,
    })
}

/// A segment of a run as [`RunReader`] read it.
#[derive(Debug, Clone)]
pub struct SegmentSummary {
    pub path: PathBuf,
    pub status: SegmentStatus,
    /// The segment's end, if its monitor finished.
    pub end: Option<SegmentEnd>,
    /// Cycle and event items it holds.
    pub cycles: u64,
    pub events: u64,
}

impl SegmentSummary {
    /// What was wrong with the file (damage, truncation), one line each.
    pub fn notes(&self) -> Vec<String> {
        let mut notes = Vec::new();
        if let Some(d) = self.status.damage_summary() {
            notes.push(format!("{}: {d}", self.path.display()));
        }
        if self.status.truncated {
            notes.push(format!(
                "{}: last {} bytes cut off (its writer stopped mid-frame: killed, or the disk was full)",
                self.path.display(),
                self.status.truncated_bytes
            ));
        }
        notes
    }
}

/// A run's items streamed from one segment or from every segment of a run directory,
/// in order: segment after segment, each cycle once (segments follow each other in
/// time; a cycle an earlier segment gave is not given again), every event.
pub struct RunReader {
    header: RecordingHeader,
    /// Segments not yet finished, the one being read first.
    pending: std::collections::VecDeque<SegmentReader>,
    current: Option<SegmentSummary>,
    done: Vec<SegmentSummary>,
    last_cycle: Option<u64>,
}

impl RunReader {
    /// Opens `path`: a recording segment, or a run directory (all its segments, up to
    /// the first missing one). Every segment's header is read here, so a segment that
    /// is not a readable recording is refused before anything is read.
    pub fn open(path: &Path) -> Result<RunReader, RecordingError> {
        let mut pending = std::collections::VecDeque::new();
        if path.is_dir() {
            for n in 0.. {
                let segment = path.join(segment_file(n));
                if !segment.exists() {
                    break;
                }
                pending.push_back(SegmentReader::open(segment)?);
            }
        } else {
            pending.push_back(SegmentReader::open(path)?);
        }
        let Some(first) = pending.front() else {
            return Err(RecordingError::Io {
                path: path.join(segment_file(0)),
                source: std::io::Error::new(
                    std::io::ErrorKind::NotFound,
                    "no recording in this run directory",
                ),
            });
        };
        Ok(RunReader {
            header: first.header().clone(),
            pending,
            current: None,
            done: Vec::new(),
            last_cycle: None,
        })
    }

    /// The first segment's header.
    pub fn header(&self) -> &RecordingHeader {
        &self.header
    }

    /// Each segment's end, read from the tails of the files before the items are read
    /// (`None` for a segment that did not end cleanly): what the run's ends say is known
    /// before the run is streamed. Call it before reading.
    pub fn ends_at_tails(&self) -> Result<Vec<Option<SegmentEnd>>, RecordingError> {
        self.pending
            .iter()
            .map(|r| super::stream::end_at_tail(r.path()))
            .collect()
    }

    /// The next cycle or event of the run; `None` after the last segment. A segment's
    /// end is not given: it is in [`segments`](Self::segments).
    pub fn next_item(&mut self) -> Result<Option<RecordItem>, RecordingError> {
        loop {
            let Some(reader) = self.pending.front_mut() else {
                return Ok(None);
            };
            let summary = self.current.get_or_insert_with(|| SegmentSummary {
                path: reader.path().to_path_buf(),
                status: SegmentStatus::default(),
                end: None,
                cycles: 0,
                events: 0,
            });
            match reader.next_item()? {
                Some(RecordItem::Cycle(c)) => {
                    summary.cycles += 1;
                    if self.last_cycle.is_none_or(|last| c.cycle > last) {
                        self.last_cycle = Some(c.cycle);
                        return Ok(Some(RecordItem::Cycle(c)));
                    }
                }
                Some(RecordItem::Event(e)) => {
                    summary.events += 1;
                    return Ok(Some(RecordItem::Event(e)));
                }
                Some(RecordItem::End(end)) => summary.end = Some(end),
                None => {
                    let mut summary = self.current.take().expect("made above");
                    summary.status = reader.status().clone();
                    self.done.push(summary);
                    self.pending.pop_front();
                }
            }
        }
    }

    /// The next cycle of the run (its events are passed over).
    pub fn next_cycle(&mut self) -> Result<Option<CycleRecord>, RecordingError> {
        loop {
            match self.next_item()? {
                Some(RecordItem::Cycle(c)) => return Ok(Some(c)),
                Some(_) => {}
                None => return Ok(None),
            }
        }
    }

    /// The next event of the run (its cycles are passed over).
    pub fn next_event(&mut self) -> Result<Option<EventRecord>, RecordingError> {
        loop {
            match self.next_item()? {
                Some(RecordItem::Event(e)) => return Ok(Some(e)),
                Some(_) => {}
                None => return Ok(None),
            }
        }
    }

    /// The run's cycles as an iterator (a read error ends it, given as its last item).
    pub fn cycles(&mut self) -> impl Iterator<Item = Result<CycleRecord, RecordingError>> + '_ {
        let mut failed = false;
        std::iter::from_fn(move || {
            if failed {
                return None;
            }
            let next = self.next_cycle().transpose();
            failed = matches!(next, Some(Err(_)));
            next
        })
    }

    /// Reads what is left, for the segments' summaries.
    pub fn read_to_end(&mut self) -> Result<(), RecordingError> {
        while self.next_item()?.is_some() {}
        Ok(())
    }

    /// The segments read to their end so far, in order.
    pub fn segments(&self) -> &[SegmentSummary] {
        &self.done
    }

    /// What was wrong with the segments read so far, one line each.
    pub fn notes(&self) -> Vec<String> {
        self.done.iter().flat_map(SegmentSummary::notes).collect()
    }

    /// The plant's cycle count at the end of the run, as a segment's end recorded it.
    pub fn run_end(&self) -> Option<u64> {
        self.done.iter().rev().find_map(|s| s.end.as_ref()?.run_end)
    }
}
