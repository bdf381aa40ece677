//! `monitor`: records everything of a run without being in its loop. About every
//! millisecond (in real time: in the loop's slack, half a period after a tick) it
//! drains its iceoryx2 subscribers into the recorder (join, metrics, recording on a
//! writer thread), shows progress, and watches the plant; at the end it writes
//! `summary.json` and the figures.

use anyhow::{Context, Result, bail};
use clap::Parser;
use ipc_types::messages::{Announce, AnnounceKind, EventKind, Process};
use ipc_types::services::MONITOR_BUFFER;
use monitor::faults::Faults;
use monitor::pace::DrainPace;
use monitor::recording::{WriteLimit, write_limit_from_env};
use monitor::{Recorder, RecordingHeader, RecordingWriter, RecordsKept, SegmentEnd, Summary};
use runtime::cli::{Mode, MonitorArgs, run_main};
use runtime::link::{self, Link};
use runtime::namespace::PeerState;
use runtime::reports::PlantTiming;
use runtime::termination;
use runtime::transport::iceoryx::IoxTapPort;
use scenario::Scenario;
use std::io::{IsTerminal, Write};
use std::path::Path;
use std::time::{Duration, Instant};

fn main() -> std::process::ExitCode {
    run_main("monitor", || run(MonitorArgs::parse()))
}

/// First segment index with no recording file yet: a restarted monitor starts a new one.
fn next_segment(out: &Path) -> u32 {
    (0..)
        .find(|n| !out.join(monitor::recording::segment_file(*n)).exists())
        .unwrap_or(0)
}

fn run(args: MonitorArgs) -> Result<()> {
    let scenario = Scenario::load(&args.run.scenario)?;
    let Some(out) = args.run.out.clone() else {
        bail!("the monitor needs --out (where the recording and summary go)");
    };
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    let mode = args.run.mode;
    let link = Link::open(&args.run.run_id, Process::Monitor, mode.delivery())?;
    if let PeerState::Alive(pid) = link.peer(Process::Monitor)? {
        bail!(
            "run `{}` already has a live monitor (pid {pid})",
            args.run.run_id
        );
    }
    let port = IoxTapPort::open(&link, Process::Monitor, MONITOR_BUFFER)?;
    let segment = next_segment(&out);
    let header = RecordingHeader::new(
        &scenario,
        &args.controller,
        mode.as_str(),
        segment,
        &args.run.run_id,
    );
    let writer = spawn_writer(&out.join(monitor::recording::segment_file(segment)), header)?;
    port.control.say(AnnounceKind::Hello, 0)?;

    // Real time gives up on a cycle's telemetry after 50 ms of plant progress; lockstep
    // never does (every cycle must be recorded whole).
    let lag = match mode {
        Mode::Lockstep => u64::MAX,
        Mode::Realtime => ((scenario.run.rate_hz * 0.05) as u64).max(64),
    };
    let mut recorder = Recorder::new(&scenario, lag, RecordsKept::ForFigures, Some(writer));
    let mut watch = Watch::new(&args);
    let mut live = Live::new();
    let mut wait = Wait::new(mode, scenario.run.rate_hz);
    let plant_lost = loop {
        let drained = port.drain(&mut recorder, |a| watch.announced(a))?;
        recorder.drain();
        if let Some(end) = watch.check(drained.plant_data, &mut recorder, &link, &scenario)? {
            break end;
        }
        live.show(&recorder, &scenario);
        wait.until_next_drain(drained.newest_tick_ns);
    };
    live.finish();
    recorder.flush();
    if let Some(reason) = &plant_lost {
        runtime::say!("monitor: {reason}; writing what was recorded");
        let k = recorder.joiner().next_cycle().unwrap_or(0);
        recorder.note(&link::event(
            Process::Monitor,
            EventKind::PlantLost,
            k,
            0.0,
            0,
        ));
    }
    write_results(&args, &scenario, recorder, watch, plant_lost, &out)?;
    let _ = port.control.say(AnnounceKind::Goodbye, 0);
    Ok(())
}

/// The recording's writer; with `HIL_RECORDING_WRITE_LIMIT` set, on a file that fails as a full
/// disk does once it holds that many bytes.
fn spawn_writer(path: &Path, header: RecordingHeader) -> Result<RecordingWriter> {
    const CAPACITY: usize = 1 << 16;
    let Some(limit) = write_limit_from_env().map_err(anyhow::Error::msg)? else {
        return Ok(RecordingWriter::spawn(
            path.to_path_buf(),
            header,
            CAPACITY,
        )?);
    };
    let file =
        std::fs::File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
    let file = WriteLimit::new(file, limit);
    Ok(RecordingWriter::spawn_into(
        path.to_path_buf(),
        file,
        header,
        CAPACITY,
    )?)
}

/// How the monitor waits between drains: in real time until the loop's next slack,
/// in lockstep (which has no ticks) and for loops under 100 Hz a millisecond.
struct Wait {
    pace: Option<DrainPace>,
    tick_ns: Option<u64>,
}

impl Wait {
    fn new(mode: Mode, rate_hz: f64) -> Wait {
        let pace = match mode {
            Mode::Realtime => DrainPace::new(rate_hz),
            Mode::Lockstep => None,
        };
        if pace.is_some() {
            // The default 50 us slack would smear a 10 kHz loop's slack away.
            let _ = runtime::realtime::minimise_timer_slack();
        }
        Wait {
            pace,
            tick_ns: None,
        }
    }

    fn until_next_drain(&mut self, newest_tick_ns: Option<u64>) {
        self.tick_ns = newest_tick_ns.or(self.tick_ns);
        let now = runtime::clock::now_ns();
        let slack = self
            .pace
            .zip(self.tick_ns)
            .and_then(|(pace, tick)| pace.next_after(now, tick));
        match slack {
            Some(at) => runtime::clock::sleep_until_ns(at),
            None => std::thread::sleep(Duration::from_millis(1)),
        }
    }
}

/// What the monitor knows of the run's processes: who said hello, whether the plant
/// ended the run, and whether it is alive, silent (stopped) or gone.
struct Watch {
    plant_silence: f64,
    plant_timeout: f64,
    startup_timeout: f64,
    run_id: String,
    processes: monitor::ProcessMap,
    run_end: Option<u64>,
    last_data: Instant,
    last_peer_check: Instant,
    stall_reported: bool,
    /// The plant's node was absent at the last look.
    plant_absent: bool,
}

impl Watch {
    fn new(args: &MonitorArgs) -> Watch {
        let mut processes = monitor::ProcessMap::new();
        processes.insert(Process::Plant, 0);
        processes.insert(Process::Controller, 0);
        processes.insert(Process::Monitor, std::process::id());
        Watch {
            plant_silence: args.plant_silence,
            plant_timeout: args.plant_timeout,
            startup_timeout: args.run.startup_timeout,
            run_id: args.run.run_id.clone(),
            processes,
            run_end: None,
            last_data: Instant::now(),
            last_peer_check: Instant::now(),
            stall_reported: false,
            plant_absent: false,
        }
    }

    fn announced(&mut self, a: &Announce) {
        let Some(process) = Process::from_u32(a.process) else {
            return;
        };
        match AnnounceKind::from_u32(a.kind) {
            Some(AnnounceKind::Hello) if process != Process::Supervisor => {
                self.processes.insert(process, a.pid)
            }
            Some(AnnounceKind::RunEnd) if process == Process::Plant => {
                self.run_end = Some(a.cycles)
            }
            _ => {}
        }
    }

    /// `Some(None)`: the run is over and recorded; `Some(Some(reason))`: the plant was
    /// lost (or we were interrupted); `None`: keep recording.
    fn check(
        &mut self,
        got_plant_data: bool,
        recorder: &mut Recorder,
        link: &Link,
        scenario: &Scenario,
    ) -> Result<Option<Option<String>>> {
        if got_plant_data {
            self.last_data = Instant::now();
            self.stall_reported = false;
        }
        let next = recorder.joiner().next_cycle();
        if let Some(cycles) = self.run_end {
            if next.is_none_or(|n| n >= cycles) {
                return Ok(Some(None));
            }
            if self.last_data.elapsed() > Duration::from_secs(2) {
                // The run ended but some cycles never completed: record what there is.
                return Ok(Some(None));
            }
        }
        if termination::requested() {
            return Ok(Some(Some("interrupted".to_string())));
        }
        let silent = self.last_data.elapsed().as_secs_f64();
        if self.run_end.is_some()
            || silent <= self.plant_silence
            || self.last_peer_check.elapsed() < Duration::from_millis(20)
        {
            return Ok(None);
        }
        self.last_peer_check = Instant::now();
        match link.peer(Process::Plant)? {
            PeerState::Dead(pid) => {
                return Ok(Some(Some(format!("plant lost: process {pid} died"))));
            }
            // A dead node is removed by the next process that leaves the run (the
            // controller that saw it die): a plant that sent data and is gone without
            // ending the run died.
            // Seen at two looks: a plant ending the run meanwhile would have said so.
            PeerState::Absent if next.is_some() && self.plant_absent => {
                return Ok(Some(Some(
                    "plant lost: its process ended without ending the run".to_string(),
                )));
            }
            PeerState::Absent => self.plant_absent = true,
            _ => self.plant_absent = false,
        }
        match next {
            Some(k) if !self.stall_reported => {
                // A stopped plant is still "alive" to iceoryx2: only the silence shows it.
                self.stall_reported = true;
                recorder.note(&link::event(
                    Process::Monitor,
                    EventKind::PlantLost,
                    k,
                    scenario.time_of_cycle(k),
                    1,
                ));
                runtime::say!(
                    "monitor: plant silent for {:.0} ms (stalled?)",
                    silent * 1e3
                );
            }
            Some(_) if silent > self.plant_timeout => {
                return Ok(Some(Some(format!("plant silent for {silent:.1} s"))));
            }
            None if silent > self.startup_timeout + 5.0 => bail!(
                "no data from a plant within {:.1} s (run id `{}`): is the plant running?",
                self.startup_timeout + 5.0,
                self.run_id
            ),
            _ => {}
        }
        Ok(None)
    }
}

/// The one-line live status: in place on a terminal, every 5 s into a log.
struct Live {
    tty: bool,
    last: Instant,
}

impl Live {
    fn new() -> Live {
        Live {
            tty: std::io::stdout().is_terminal(),
            last: Instant::now(),
        }
    }

    fn show(&mut self, recorder: &Recorder, scenario: &Scenario) {
        let every = Duration::from_millis(if self.tty { 250 } else { 5000 });
        if self.last.elapsed() < every {
            return;
        }
        self.last = Instant::now();
        let t = recorder
            .joiner()
            .next_cycle()
            .map_or(0.0, |k| scenario.time_of_cycle(k));
        let line = monitor::status_line(
            t,
            scenario.run.duration_s,
            recorder.last_abs_e1(),
            recorder.timing().p99_us(),
            recorder.timing().counters().deadline_misses,
            recorder.lost(),
            recorder.recording_stopped(),
        );
        let mut stdout = std::io::stdout();
        let _ = if self.tty {
            write!(stdout, "\r{line}")
        } else {
            writeln!(stdout, "{line}")
        };
        let _ = stdout.flush();
    }

    fn finish(&self) {
        if self.tty {
            // stdout may be a closed pipe: the live line is best effort.
            let _ = writeln!(std::io::stdout());
        }
    }
}

/// `summary.json` and the figures, from what was recorded.
fn write_results(
    args: &MonitorArgs,
    scenario: &Scenario,
    recorder: Recorder,
    watch: Watch,
    plant_lost: Option<String>,
    out: &Path,
) -> Result<()> {
    let metrics = recorder.metrics().finish();
    let lost = recorder.joiner().lost();
    let without_telemetry = recorder.joiner().without_telemetry();
    let rebuilt_timing = recorder.timing().counters();
    let recorder_telemetry_lost = recorder.joiner().telemetry_lost();
    let mut end = SegmentEnd {
        lost,
        telemetry_lost: recorder_telemetry_lost,
        dropped: 0,
        cycles_without_telemetry: without_telemetry,
        run_end: watch.run_end,
        plant_lost: plant_lost.clone(),
        pids: [None; 3],
    };
    end.set_processes(watch.processes);
    let events = recorder.events().to_vec();
    let histogram = recorder.latency_histogram().clone();
    let seen = recorder.joiner().next_cycle();
    let (figure_records, writer) = recorder.into_parts();
    let writer = writer.expect("the monitor records");
    let segment = writer.path().to_path_buf();
    let (stats, writer_failed) = match writer.finish_with(end) {
        Ok(stats) => (stats, None),
        Err(mut failed) => {
            // The failing write may have put whole frames of its block in the file: the
            // file says what it holds.
            if let Some(cycles) = cycles_in(&segment) {
                failed.stats.cycles = cycles;
            }
            (failed.stats, Some(failed.error))
        }
    };

    let mode = args.run.mode;
    let mut summary = Summary::new(scenario, &args.controller, mode.as_str(), metrics);
    // The plant's own counters include stale torques, which the truth stream only flags.
    let plant = PlantTiming::read(out).ok();
    let have_plant = plant.is_some();
    let lost_after = plant_lost.as_ref().map(|_| seen.unwrap_or(0));
    summary.cycles =
        monitor::report::expected_cycles(watch.run_end, plant.as_ref(), lost_after, scenario);
    // The same definitions as a report from the recordings (`hil report`), which lists
    // the unrecorded cycles too: the supervisor has it rewrite a summary with any.
    let unrecorded = summary.cycles.saturating_sub(stats.cycles);
    summary.recording = monitor::RecordingSummary {
        samples: stats.cycles,
        expected: summary.cycles,
        lost: unrecorded + recorder_telemetry_lost,
        unrecorded,
        unrecorded_ranges: Vec::new(),
        writer_error: writer_failed.as_ref().map(|e| e.to_string()),
    };
    summary.processes = watch.processes;
    monitor::report::apply_plant(&mut summary, plant);
    if mode == Mode::Realtime && !have_plant {
        summary.timing = Some(monitor::Timing::from_counters(&rebuilt_timing));
    }
    if plant_lost.is_some() || without_telemetry > 0 {
        summary.faults = Some(Faults {
            plant_lost,
            cycles_without_telemetry: Some(without_telemetry),
            injection: None,
        });
    }
    let summary_path = out.join("summary.json");
    let written = summary.write_json(&summary_path);
    if let Some(error) = writer_failed {
        // The run is not recorded: the last line says how much of it is, and why not.
        let r = &summary.recording;
        let summary_note = match &written {
            Ok(()) => String::new(),
            Err(e) => format!("; no summary either: {e}"),
        };
        bail!(
            "recording stopped after {} of {} cycles ({} not recorded): {error}{summary_note}",
            r.samples,
            r.expected,
            r.unrecorded
        );
    }
    written?;
    if !args.no_figures && !figure_records.is_empty() {
        monitor::figures::RunFigures {
            records: &figure_records,
            events: &events,
            histogram: &histogram,
            title: &monitor::report::title(&summary),
            realtime: mode == Mode::Realtime,
        }
        .write(out)?;
    }
    runtime::say!(
        "monitor: {} cycles recorded, {} lost -> {}",
        stats.cycles,
        summary.recording.lost,
        summary_path.display()
    );
    Ok(())
}

/// The whole cycles a recording segment holds, read as a stream (`None` if it cannot be
/// read).
fn cycles_in(segment: &Path) -> Option<u64> {
    let mut reader = monitor::recording::SegmentReader::open(segment).ok()?;
    let mut cycles = 0;
    while let Some(item) = reader.next_item().ok()? {
        cycles += u64::from(matches!(item, monitor::RecordItem::Cycle(_)));
    }
    Some(cycles)
}
