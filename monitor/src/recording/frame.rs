//! The frame of a recording: how one item sits in the file, and how a reader finds the
//! next intact frame after damage.
//!
//! A frame is `MARK (4 bytes) | len (u32 LE) | !len (u32 LE) | crc32(payload) (u32 LE) |
//! payload (len bytes)`. The length is stored twice so that a damaged length is
//! recognised as damage at once (rather than read as a frame running past the end,
//! which looks like a benign truncation); the checksum catches a damaged payload; the
//! mark lets a reader resynchronise on the next frame after damage.

/// Starts every frame.
pub(crate) const MARK: [u8; 4] = *b"HILF";
/// Mark, length, inverted length, checksum.
pub(crate) const FRAME_HEAD: usize = 16;
/// Larger frames are damage, not data (a record is under 1 KiB, a header a few KiB).
pub(crate) const MAX_FRAME: u32 = 1 << 24;

/// Appends one frame holding `payload` to `out`.
pub(crate) fn put(out: &mut Vec<u8>, payload: &[u8]) {
    let len = payload.len() as u32;
    out.extend_from_slice(&MARK);
    out.extend_from_slice(&len.to_le_bytes());
    out.extend_from_slice(&(!len).to_le_bytes());
    out.extend_from_slice(&crc32fast::hash(payload).to_le_bytes());
    out.extend_from_slice(payload);
}

/// What the bytes at an offset are.
#[derive(Debug, PartialEq, Eq)]
pub(crate) enum Found<'a> {
    /// An intact frame of `FRAME_HEAD + payload.len()` bytes.
    Frame(&'a [u8]),
    /// A well-formed frame head whose payload runs past the end of the file: the
    /// writer was killed mid-frame.
    CutShort,
    /// Not an intact frame, for this reason.
    Damaged(&'static str),
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(b[at..at + 4].try_into().expect("4 bytes"))
}

/// Reads the frame at the start of `bytes` (which runs to the end of the file).
pub(crate) fn at(bytes: &[u8]) -> Found<'_> {
    let head = bytes.len().min(FRAME_HEAD);
    if bytes[..head.min(4)] != MARK[..head.min(4)] {
        return Found::Damaged("no frame mark");
    }
    if bytes.len() < FRAME_HEAD {
        // A head cut short: only a kill leaves one, and only at the very end.
        return Found::CutShort;
    }
    let (len, check) = (u32_at(bytes, 4), u32_at(bytes, 8));
    if len != !check {
        return Found::Damaged("frame length fails its check");
    }
    if len > MAX_FRAME {
        return Found::Damaged("frame length too large");
    }
    let end = FRAME_HEAD + len as usize;
    if bytes.len() < end {
        return Found::CutShort;
    }
    let payload = &bytes[FRAME_HEAD..end];
    if crc32fast::hash(payload) != u32_at(bytes, 12) {
        return Found::Damaged("checksum mismatch");
    }
    Found::Frame(payload)
}

/// Where the next frame mark in `bytes` starts.
pub(crate) fn find_mark(bytes: &[u8]) -> Option<usize> {
    bytes.windows(MARK.len()).position(|w| w == MARK)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frames(payloads: &[&[u8]]) -> Vec<u8> {
        let mut out = Vec::new();
        for p in payloads {
            put(&mut out, p);
        }
        out
    }

    #[test]
    fn an_intact_frame_reads_back() {
        let b = frames(&[b"hello", b"x"]);
        assert_eq!(at(&b), Found::Frame(b"hello"));
        assert_eq!(at(&b[FRAME_HEAD + 5..]), Found::Frame(b"x"));
    }

    #[test]
    fn every_single_byte_flip_is_caught() {
        let b = frames(&[b"payload bytes"]);
        for i in 0..b.len() {
            let mut d = b.clone();
            d[i] ^= 0x10;
            assert!(
                !matches!(at(&d), Found::Frame(_)),
                "a flip at byte {i} went unnoticed"
            );
        }
    }

    #[test]
    fn an_inflated_length_is_damage_not_truncation() {
        let mut b = frames(&[b"abc"]);
        b[4..8].copy_from_slice(&1000u32.to_le_bytes());
        assert_eq!(at(&b), Found::Damaged("frame length fails its check"));
    }

    #[test]
    fn a_payload_cut_short_is_a_truncation() {
        let b = frames(&[b"abcdef"]);
        for cut in [2, 4, FRAME_HEAD - 1, FRAME_HEAD, FRAME_HEAD + 3] {
            assert_eq!(at(&b[..cut]), Found::CutShort, "cut at {cut}");
        }
    }
}
