//! Reading a recording frame by frame: a segment's file is read through a window that
//! holds the frame being decoded and little more, so a reader's memory does not grow
//! with the length of the run. The frames are judged as `frame::at` judges them (a
//! partial last frame is a truncation, anything else that is not an intact frame is
//! damage, and reading resumes at the next intact frame).

use super::SegmentEnd;
use super::frame::{self, FRAME_HEAD, Found, MARK, MAX_FRAME};
use super::read::Damage;
use super::{MAGIC, RECORDING_FORMAT_VERSION, RecordItem, RecordingError, RecordingHeader};
use std::fs::File;
use std::io::{self, Read};
use std::path::{Path, PathBuf};

/// Bytes asked of the file at a time.
const READ_CHUNK: usize = 1 << 16;
/// Damaged stretches kept with their offsets (a pathological file has one per frame;
/// the counts stay exact beyond this).
pub const MAX_DAMAGE_KEPT: usize = 1000;

/// What reading a segment found wrong with it, so far.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct SegmentStatus {
    /// Intact items read.
    pub items: u64,
    /// The file ended inside a frame (the writer stopped mid-frame).
    pub truncated: bool,
    /// Bytes of that partial last frame.
    pub truncated_bytes: u64,
    /// The first [`MAX_DAMAGE_KEPT`] damaged stretches, in file order.
    pub damage: Vec<Damage>,
    /// Damaged stretches in all, and the bytes they skipped.
    pub damage_stretches: u64,
    pub damage_bytes: u64,
}

impl SegmentStatus {
    /// One line on the damage, if there is any: the first damage's offset and how much
    /// was skipped.
    pub fn damage_summary(&self) -> Option<String> {
        let first = self.damage.first()?;
        Some(format!(
            "damaged at byte {} ({}); {} damaged stretch(es), {} bytes skipped, {} intact items recovered",
            first.offset, first.reason, self.damage_stretches, self.damage_bytes, self.items
        ))
    }
}

/// What the bytes at the reader's position are (`Found` without the borrow).
enum Here {
    Frame(usize),
    CutShort,
    Damaged(&'static str),
}

/// A segment's bytes as they are read: `buf[pos..]` is read and not yet consumed, and
/// `buf[0]` is at file offset `base`.
struct Window {
    file: File,
    buf: Vec<u8>,
    pos: usize,
    base: u64,
    eof: bool,
}

impl Window {
    /// The file offset of the position.
    fn offset(&self) -> u64 {
        self.base + self.pos as u64
    }

    /// The payload of the intact frame of `len` bytes at the position.
    fn payload(&self, len: usize) -> &[u8] {
        &self.buf[self.pos + FRAME_HEAD..self.pos + FRAME_HEAD + len]
    }

    /// Reads until `buf[pos..]` holds `n` bytes or the file ends; the bytes held.
    fn fill(&mut self, n: usize) -> io::Result<usize> {
        while self.buf.len() - self.pos < n && !self.eof {
            if self.pos > 0 {
                self.buf.drain(..self.pos);
                self.base += self.pos as u64;
                self.pos = 0;
            }
            let old = self.buf.len();
            self.buf.resize(old + (n - old).max(READ_CHUNK), 0);
            let got = loop {
                match self.file.read(&mut self.buf[old..]) {
                    Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                    other => break other,
                }
            };
            self.buf.truncate(old + *got.as_ref().unwrap_or(&0));
            self.eof = got? == 0;
        }
        Ok(self.buf.len() - self.pos)
    }

    /// Judges the frame at the position, having read as much of it as the file has (so
    /// that a frame found short is short in the file).
    fn here(&mut self) -> io::Result<Here> {
        if self.fill(FRAME_HEAD)? >= FRAME_HEAD {
            let rest = &self.buf[self.pos..];
            let len = u32::from_le_bytes(rest[4..8].try_into().expect("4 bytes"));
            let check = u32::from_le_bytes(rest[8..12].try_into().expect("4 bytes"));
            if len == !check && len <= MAX_FRAME {
                self.fill(FRAME_HEAD + len as usize)?;
            }
        }
        Ok(match frame::at(&self.buf[self.pos..]) {
            Found::Frame(payload) => Here::Frame(payload.len()),
            Found::CutShort => Here::CutShort,
            Found::Damaged(why) => Here::Damaged(why),
        })
    }

    /// Moves past damage at the position to the next intact frame (or the end of the
    /// file).
    fn resync(&mut self) -> io::Result<()> {
        self.pos += 1;
        loop {
            if self.fill(MARK.len())? < MARK.len() {
                self.pos = self.buf.len();
                return Ok(());
            }
            match frame::find_mark(&self.buf[self.pos..]) {
                Some(i) => {
                    self.pos += i;
                    if let Here::Frame(_) = self.here()? {
                        return Ok(());
                    }
                    self.pos += 1;
                }
                // A mark may straddle the end of what was read: keep its first bytes.
                None => self.pos = self.buf.len() - (MARK.len() - 1),
            }
        }
    }
}

/// One segment read item by item.
pub struct SegmentReader {
    path: PathBuf,
    window: Window,
    header: RecordingHeader,
    status: SegmentStatus,
}

impl SegmentReader {
    /// Opens `path` and reads its header. Refused: a file that is not a recording, of
    /// another format version, or whose header is damaged.
    pub fn open(path: impl AsRef<Path>) -> Result<SegmentReader, RecordingError> {
        let path = path.as_ref().to_path_buf();
        let io = |source| RecordingError::Io {
            path: path.clone(),
            source,
        };
        let mut window = Window {
            file: File::open(&path).map_err(io)?,
            buf: Vec::new(),
            pos: 0,
            base: 0,
            eof: false,
        };
        let header = read_header(&mut window, &path)?;
        Ok(SegmentReader {
            path,
            window,
            header,
            status: SegmentStatus::default(),
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    pub fn header(&self) -> &RecordingHeader {
        &self.header
    }

    /// What was found wrong so far (complete once [`next_item`](Self::next_item) gave
    /// `None`).
    pub fn status(&self) -> &SegmentStatus {
        &self.status
    }

    /// The next intact item, in file order; `None` at the end of the file.
    pub fn next_item(&mut self) -> Result<Option<RecordItem>, RecordingError> {
        self.next_inner().map_err(|source| RecordingError::Io {
            path: self.path.clone(),
            source,
        })
    }

    fn next_inner(&mut self) -> io::Result<Option<RecordItem>> {
        let w = &mut self.window;
        loop {
            if w.fill(1)? == 0 {
                return Ok(None);
            }
            let offset = w.offset();
            let reason = match w.here()? {
                Here::Frame(len) => match decode::<RecordItem>(w.payload(len)) {
                    Ok(item) => {
                        w.pos += FRAME_HEAD + len;
                        self.status.items += 1;
                        return Ok(Some(item));
                    }
                    // An intact frame of an undecodable item: a writer bug, not the disk.
                    Err(e) => format!("undecodable item: {e}"),
                },
                Here::CutShort => {
                    // `here` read to the end of the file to find the frame short.
                    self.status.truncated = true;
                    self.status.truncated_bytes = (w.buf.len() - w.pos) as u64;
                    w.pos = w.buf.len();
                    return Ok(None);
                }
                Here::Damaged(why) => why.to_string(),
            };
            w.resync()?;
            let bytes = w.offset() - offset;
            self.status.damage_stretches += 1;
            self.status.damage_bytes += bytes;
            if self.status.damage.len() < MAX_DAMAGE_KEPT {
                self.status.damage.push(Damage {
                    offset,
                    bytes,
                    reason,
                });
            }
        }
    }
}

/// Bytes at the end of a segment searched for its end (a [`SegmentEnd`] frame is a few
/// hundred bytes).
const END_TAIL: u64 = 4096;

/// The segment's end, read from the tail of the file alone (without reading the
/// segment): `None` if its last frame is not an intact end.
pub fn end_at_tail(path: &Path) -> Result<Option<SegmentEnd>, RecordingError> {
    use std::io::{Seek, SeekFrom};
    let io = |source| RecordingError::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut file = File::open(path).map_err(io)?;
    let len = file.metadata().map_err(io)?.len();
    let from = len.saturating_sub(END_TAIL);
    file.seek(SeekFrom::Start(from)).map_err(io)?;
    let mut tail = Vec::with_capacity((len - from) as usize);
    file.read_to_end(&mut tail).map_err(io)?;
    let mut at = tail.len();
    while let Some(i) = tail[..at].windows(MARK.len()).rposition(|w| w == MARK) {
        if let Found::Frame(payload) = frame::at(&tail[i..])
            && i + FRAME_HEAD + payload.len() == tail.len()
        {
            return Ok(match decode::<RecordItem>(payload) {
                Ok(RecordItem::End(end)) => Some(end),
                _ => None,
            });
        }
        at = i + MARK.len() - 1;
        if i == 0 {
            break;
        }
    }
    Ok(None)
}

/// The magic, the format version and the header frame at the start of a segment.
fn read_header(w: &mut Window, path: &Path) -> Result<RecordingHeader, RecordingError> {
    let io = |source| RecordingError::Io {
        path: path.to_path_buf(),
        source,
    };
    let prefix = MAGIC.len() + 4;
    if w.fill(prefix).map_err(io)? < prefix || &w.buf[..MAGIC.len()] != MAGIC {
        return Err(RecordingError::BadMagic {
            path: path.to_path_buf(),
        });
    }
    let found = u32::from_le_bytes(w.buf[MAGIC.len()..prefix].try_into().expect("4 bytes"));
    if found != RECORDING_FORMAT_VERSION {
        return Err(RecordingError::Version {
            path: path.to_path_buf(),
            found,
            expected: RECORDING_FORMAT_VERSION,
        });
    }
    w.pos = prefix;
    let corrupt = |reason: String| RecordingError::Corrupt {
        path: path.to_path_buf(),
        offset: prefix as u64,
        reason,
    };
    match w.here().map_err(io)? {
        Here::Frame(len) => {
            let header = decode(w.payload(len)).map_err(|e| corrupt(format!("header: {e}")))?;
            w.pos += FRAME_HEAD + len;
            Ok(header)
        }
        Here::CutShort => Err(corrupt("header is cut short".into())),
        Here::Damaged(why) => Err(corrupt(format!("header: {why}"))),
    }
}

pub(crate) fn decode<T: serde::de::DeserializeOwned>(buf: &[u8]) -> Result<T, String> {
    let (v, used) = bincode::serde::decode_from_slice(buf, bincode::config::standard())
        .map_err(|e| e.to_string())?;
    if used != buf.len() {
        return Err(format!("{} trailing bytes in frame", buf.len() - used));
    }
    Ok(v)
}
