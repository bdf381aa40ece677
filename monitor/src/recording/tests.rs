use super::*;
use crate::MAX_DOF;
use crate::record::EventRecord;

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
        scenario_toml: "[run]\n".into(),
        controller: "smdob".into(),
        gains: "k = 1.0\n".into(),
        mode: "lockstep".into(),
        rate_hz: 1000.0,
        dof: 1,
        segment: 0,
        run_id: "test-run".into(),
        git_revision: header::GIT_REVISION.into(),
        host: Host::this(),
        start_unix_ns: 1_700_000_000_000_000_000,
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
                    kind: ipc_types::messages::EventKind::DeadlineMissed,
                    source: ipc_types::messages::Process::Plant,
                    value: k,
                })
            } else {
                let mut r = CycleRecord::zeroed(k, k as f64 * 1e-3, 1);
                for j in 0..MAX_DOF {
                    r.q[j] = (k as f64 + j as f64).sin();
                    r.u[j] = -(k as f64) * 0.5 + j as f64;
                    r.u_cmd[j] = r.u[j] + 0.25;
                    r.e1[j] = 1e-7 * k as f64;
                    r.dhat[j] = 0.1 * (k as f64).cos();
                }
                r.latency_ns = 1234 + k;
                r.flags = (k % 4) as u32;
                r.stamps.tick_ns = 1_000_000 * k;
                RecordItem::Cycle(r)
            }
        })
        .collect()
}

fn write(path: &Path, items: &[RecordItem]) -> RecordingStats {
    let mut w = RecordingWriter::spawn(path.to_path_buf(), header(), items.len() + 1).unwrap();
    for i in items {
        w.send(i.clone()).unwrap();
    }
    w.finish().unwrap()
}

/// The byte offset of item `n` (0 = the first after the header) in a file of `items`.
fn offset_of(dir: &Path, items: &[RecordItem], n: usize) -> usize {
    let p = dir.join("prefix.bin");
    write(&p, &items[..n]);
    std::fs::metadata(&p).unwrap().len() as usize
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
    assert!(!rec.truncated && rec.damage.is_empty());
    assert_eq!(rec.cycles().len(), 900);
    assert_eq!(rec.events().len(), 100);
    assert_eq!(rec.end(), None);
}

#[test]
fn a_finished_segment_ends_with_its_counters() {
    let dir = TempDir::new("end");
    let path = dir.0.join("rec.bin");
    let mut w = RecordingWriter::spawn(path.clone(), header(), 8).unwrap();
    w.send(items(1).remove(0)).unwrap();
    let end = SegmentEnd {
        lost: 3,
        cycles_without_telemetry: 7,
        run_end: Some(1),
        pids: [Some(1), None, Some(3)],
        ..Default::default()
    };
    w.finish_with(end.clone()).unwrap();
    let rec = read_recording_status(&path).unwrap();
    assert_eq!(rec.items.len(), 2);
    assert_eq!(rec.end(), Some(&end));
}

#[test]
fn truncated_file_reads_whole_items() {
    let dir = TempDir::new("trunc");
    let path = dir.0.join("rec.bin");
    let sent = items(50);
    write(&path, &sent);
    let full = std::fs::read(&path).unwrap();
    let cut_at = offset_of(&dir.0, &sent, 20);
    for extra in [0usize, 2, 4, 10, 16, 30] {
        // Cut inside the mark (2), the length (4, 10), right after the head (16), the payload.
        let cut = dir.0.join(format!("cut{extra}.bin"));
        std::fs::write(&cut, &full[..cut_at + extra]).unwrap();
        let rec = read_recording_status(&cut).unwrap();
        assert_eq!(rec.items, sent[..20], "cut +{extra}");
        assert_eq!(rec.truncated, extra > 0, "cut +{extra}");
        assert_eq!(rec.truncated_bytes, extra as u64);
        assert!(rec.damage.is_empty(), "cut +{extra}: {:?}", rec.damage);
        let (h, its) = read_recording(&cut).unwrap();
        assert_eq!((h, its.len()), (header(), 20));
    }
}

/// One flipped payload byte is caught by the checksum: the damaged item is reported
/// at its offset and left out, every other item is recovered unchanged.
#[test]
fn a_flipped_byte_is_reported_at_its_frame_and_the_rest_recovered() {
    let dir = TempDir::new("flip");
    let path = dir.0.join("rec.bin");
    let sent = items(50);
    write(&path, &sent);
    let at = offset_of(&dir.0, &sent, 20);
    let mut bytes = std::fs::read(&path).unwrap();
    bytes[at + frame::FRAME_HEAD + 30] ^= 0x01;
    std::fs::write(&path, &bytes).unwrap();
    let rec = read_recording_status(&path).unwrap();
    assert_eq!(rec.damage.len(), 1, "{:?}", rec.damage);
    assert_eq!(rec.damage[0].offset, at as u64);
    assert_eq!(rec.damage[0].reason, "checksum mismatch");
    let mut expected = sent.clone();
    expected.remove(20);
    assert_eq!(rec.items, expected);
    assert!(!rec.truncated);
    assert!(
        rec.damage_summary()
            .unwrap()
            .contains(&format!("byte {at}"))
    );
}

/// An inflated frame length is damage, not a truncation: the frames after it are
/// recovered.
#[test]
fn an_inflated_length_is_damage_and_the_rest_is_recovered() {
    let dir = TempDir::new("inflate");
    let path = dir.0.join("rec.bin");
    let sent = items(50);
    write(&path, &sent);
    let at = offset_of(&dir.0, &sent, 30);
    let mut bytes = std::fs::read(&path).unwrap();
    bytes[at + 4..at + 8].copy_from_slice(&100_000u32.to_le_bytes());
    std::fs::write(&path, &bytes).unwrap();
    let rec = read_recording_status(&path).unwrap();
    assert!(!rec.truncated);
    assert_eq!(rec.damage.len(), 1);
    assert_eq!(rec.damage[0].offset, at as u64);
    assert_eq!(rec.items.len(), 49);
    assert_eq!(rec.items[..30], sent[..30]);
    assert_eq!(rec.items[30..], sent[31..]);
}

/// 400 random bytes in the middle: everything before and after them is recovered.
#[test]
fn corrupted_bytes_in_the_middle_lose_only_the_frames_they_hit() {
    let dir = TempDir::new("middle");
    let path = dir.0.join("rec.bin");
    let sent = items(200);
    write(&path, &sent);
    let mut bytes = std::fs::read(&path).unwrap();
    let start = bytes.len() / 2;
    let mut x: u32 = 0x9e37_79b9;
    for b in &mut bytes[start..start + 400] {
        x ^= x << 13;
        x ^= x >> 17;
        x ^= x << 5;
        *b = x as u8;
    }
    std::fs::write(&path, &bytes).unwrap();
    let rec = read_recording_status(&path).unwrap();
    assert_eq!(rec.damage.len(), 1, "{:?}", rec.damage);
    let d = &rec.damage[0];
    assert!(d.offset <= start as u64 && d.offset + d.bytes >= start as u64 + 400);
    // Each item is well under 200 bytes: at most 400 / 100 + 2 items are lost.
    assert!(rec.items.len() >= 200 - 7, "{} recovered", rec.items.len());
    for item in &rec.items {
        assert!(sent.contains(item), "an item changed: {item:?}");
    }
    assert_eq!(rec.items.first(), sent.first());
    assert_eq!(rec.items.last(), sent.last());
}

#[test]
fn full_channel_is_counted_and_does_not_block() {
    let dir = TempDir::new("full");
    let path = dir.0.join("rec.bin");
    let mut w = RecordingWriter::spawn(path.clone(), header(), 4).unwrap();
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
fn wrong_magic_version_or_header_is_an_error() {
    let dir = TempDir::new("bad");
    let p = dir.0.join("junk.bin");
    std::fs::write(&p, b"not a recording at all").unwrap();
    assert!(matches!(
        read_recording(&p),
        Err(RecordingError::BadMagic { .. })
    ));
    let mut bytes = MAGIC.to_vec();
    bytes.extend_from_slice(&2u32.to_le_bytes());
    std::fs::write(&p, &bytes).unwrap();
    let err = read_recording(&p).unwrap_err();
    assert!(matches!(err, RecordingError::Version { found: 2, .. }));
    assert!(
        err.to_string().contains("version 2 is not readable"),
        "{err}"
    );
    // A damaged header: nothing can be made of the rest.
    let good = dir.0.join("good.bin");
    write(&good, &items(3));
    let mut bytes = std::fs::read(&good).unwrap();
    bytes[12 + frame::FRAME_HEAD + 2] ^= 0x40;
    std::fs::write(&p, &bytes).unwrap();
    assert!(matches!(
        read_recording(&p),
        Err(RecordingError::Corrupt { offset: 12, .. })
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
        let mut w = RecordingWriter::spawn(path.clone(), header(), 64).unwrap();
        for i in &sent {
            w.send(i.clone()).unwrap();
        }
    }
    let (_, back) = read_recording(&path).unwrap();
    assert_eq!(back, sent);
}

#[test]
fn segments_are_read_in_order_up_to_the_first_gap() {
    let dir = TempDir::new("segments");
    write(&dir.0.join(segment_file(0)), &items(3));
    write(&dir.0.join(segment_file(1)), &items(5));
    write(&dir.0.join(segment_file(3)), &items(7));
    let segs = read_segments(&dir.0).unwrap();
    assert_eq!(
        segs.iter().map(|(_, r)| r.items.len()).collect::<Vec<_>>(),
        [3, 5]
    );
}

/// What a live writer has handed off is in the file, before any finish: a monitor
/// killed at that point loses only what waited less than the flush interval.
#[test]
fn a_block_older_than_the_flush_interval_reaches_the_file_without_a_finish() {
    let dir = TempDir::new("handoff");
    let path = dir.0.join("rec.bin");
    let sent = items(10);
    let mut w = RecordingWriter::spawn(path.clone(), header(), 1 << 16).unwrap();
    for i in &sent {
        w.send(i.clone()).unwrap();
    }
    // Ten items are far from a full block: nothing is handed off before it is due.
    w.hand_off_if_due();
    std::thread::sleep(FLUSH_INTERVAL + Duration::from_millis(5));
    w.hand_off_if_due();
    let give_up = Instant::now() + Duration::from_secs(10);
    let back = loop {
        let rec = read_recording_status(&path).unwrap();
        if rec.items.len() == sent.len() || Instant::now() > give_up {
            break rec.items;
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    assert_eq!(back, sent, "the handed-off block is not in the file");
    let stats = w.finish().unwrap();
    assert_eq!((stats.cycles, stats.events, stats.dropped), (9, 1, 0));
}

/// A full block goes to the writer at once, whatever the time.
#[test]
fn a_full_block_is_handed_off_as_it_fills() {
    let dir = TempDir::new("fullblock");
    let path = dir.0.join("rec.bin");
    let sent = items(BLOCK_ITEMS);
    let mut w = RecordingWriter::spawn(path.clone(), header(), 1 << 16).unwrap();
    for i in &sent {
        w.send(i.clone()).unwrap();
    }
    let give_up = Instant::now() + Duration::from_secs(10);
    while read_recording_status(&path).unwrap().items.len() < sent.len() && Instant::now() < give_up
    {
        std::thread::sleep(Duration::from_millis(5));
    }
    assert_eq!(read_recording_status(&path).unwrap().items, sent);
    w.finish().unwrap();
}

/// Damage spread over a file many read windows long (frames straddling the window's
/// edges): the stream recovers exactly the intact items, as a whole-file parse would.
#[test]
fn a_long_damaged_file_streams_back_every_intact_item() {
    let dir = TempDir::new("stream");
    let path = dir.0.join("rec.bin");
    let sent = items(6000);
    write(&path, &sent);
    let mut bytes = std::fs::read(&path).unwrap();
    assert!(bytes.len() > 6 * (1 << 16), "{} bytes", bytes.len());
    // Hit items near the window's edges and one early item, by payload byte.
    let early = offset_of(&dir.0, &sent, 7) + 20;
    let hits = [early, 1 << 16, 3 << 16, (5 << 16) + 3];
    for &h in &hits {
        bytes[h] ^= 0x5a;
    }
    let damaged = dir.0.join("damaged.bin");
    std::fs::write(&damaged, &bytes).unwrap();
    let rec = read_recording_status(&damaged).unwrap();
    assert_eq!(rec.damage.len(), hits.len(), "{:?}", rec.damage);
    assert_eq!(rec.items.len(), sent.len() - hits.len());
    // What survived is in order and unchanged.
    let mut expected = sent.iter();
    for item in &rec.items {
        assert!(expected.any(|e| e == item), "an item changed or moved");
    }
    for (d, &h) in rec.damage.iter().zip(&hits) {
        assert!(
            d.offset as usize <= h && h < (d.offset + d.bytes) as usize,
            "{d:?} {h}"
        );
    }
}

#[test]
fn a_segment_s_end_is_read_from_its_tail() {
    let dir = TempDir::new("tail");
    let path = dir.0.join("rec.bin");
    let mut w = RecordingWriter::spawn(path.clone(), header(), 1 << 12).unwrap();
    for i in items(500) {
        w.send(i).unwrap();
    }
    let end = SegmentEnd {
        run_end: Some(4321),
        ..Default::default()
    };
    w.finish_with(end.clone()).unwrap();
    assert_eq!(stream::end_at_tail(&path).unwrap(), Some(end));
    let open = dir.0.join("open.bin");
    write(&open, &items(500));
    assert_eq!(stream::end_at_tail(&open).unwrap(), None);
}

/// Regression: a writer that failed (a full disk) went on counting nothing as lost,
/// and its `finish` gave the error without what had been written.
#[test]
fn a_writer_that_fails_counts_every_cycle_it_did_not_write() {
    let sink = WriteLimit::new(io::sink(), 200_000);
    let mut w = RecordingWriter::spawn_into("full.bin".into(), sink, header(), 1 << 16).unwrap();
    let sent = items(20_000);
    let cycles = sent
        .iter()
        .filter(|i| matches!(i, RecordItem::Cycle(_)))
        .count() as u64;
    for i in &sent {
        let _ = w.send(i.clone());
    }
    let give_up = Instant::now() + Duration::from_secs(30);
    while !w.failed() && Instant::now() < give_up {
        w.hand_off_if_due();
        std::thread::sleep(Duration::from_millis(5));
    }
    assert!(w.failed(), "the writer did not stop at the full sink");
    let not_recorded = w.cycles_not_recorded();
    let failed = w.finish().unwrap_err();
    assert!(failed.to_string().contains("os error 28"), "{failed}");
    let written = failed.stats.cycles;
    assert!(written > 0 && written < cycles, "{written} of {cycles}");
    assert_eq!(not_recorded, cycles - written);
}
