//! `monitor`: records everything of a run without being in its loop. It wakes every
//! millisecond, drains every stream, joins them into cycle records (handed to a writer
//! thread), shows progress, and at the end writes `summary.json` and the figures.

use anyhow::{Context, Result, bail};
use clap::Parser;
use ipc_types::cli::{Mode, RunArgs, run_main};
use ipc_types::link::{self, Link, PeerState, publish, receive, termination};
use ipc_types::messages::{
    Announce, AnnounceKind, Event, EventKind, Process, State, Telemetry, Torque, Truth, cycle_flags,
};
use ipc_types::services::{CONTROL_HISTORY, MONITOR_BUFFER};
use ipc_types::timing::{CycleTiming, TimingCounters};
use monitor::join::Joiner;
use monitor::{
    CycleRecord, EventRecord, MetricsAccumulator, RecordItem, RecordingHeader, RecordingWriter,
    Summary,
};
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The recorder and live view of a HIL run.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Args {
    #[command(flatten)]
    run: RunArgs,
    /// Controller name, for the summary and figure titles.
    #[arg(long, default_value = "smdob")]
    controller: String,
    /// Output directory: recording segments, summary.json, figures.
    #[arg(long)]
    out: PathBuf,
    /// Seconds without plant data after which a stalled plant is reported.
    #[arg(long, default_value_t = 0.05)]
    plant_silence: f64,
    /// Seconds without plant data after which the recording is closed.
    #[arg(long, default_value_t = 10.0)]
    plant_timeout: f64,
    /// Skip the PNG figures.
    #[arg(long)]
    no_figures: bool,
}

/// Points kept in memory for the figures (the recording has every cycle).
const FIGURE_POINTS: u64 = 20_000;

fn main() -> std::process::ExitCode {
    run_main("monitor", || run(Args::parse()))
}

/// First segment index with no recording file yet: a restarted monitor starts a new one.
fn next_segment(out: &Path) -> u32 {
    (0..)
        .find(|n| !out.join(format!("recording-{n}.bin")).exists())
        .unwrap_or(0)
}

fn run(args: Args) -> Result<()> {
    let scenario = scenario::Scenario::load(&args.run.scenario)?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let delivery = args.run.mode.delivery();
    let link = Link::open(&args.run.run_id, Process::Monitor, delivery)?;
    if let PeerState::Alive(pid) = link.peer(Process::Monitor)? {
        bail!(
            "run `{}` already has a live monitor (pid {pid})",
            args.run.run_id
        );
    }
    let states = link.subscriber::<State>(MONITOR_BUFFER)?;
    let torques = link.subscriber::<Torque>(MONITOR_BUFFER)?;
    let truths = link.subscriber::<Truth>(MONITOR_BUFFER)?;
    let telemetry = link.subscriber::<Telemetry>(MONITOR_BUFFER)?;
    let events = link.subscriber::<Event>(MONITOR_BUFFER)?;
    let control = link.subscriber::<Announce>(CONTROL_HISTORY)?;
    let announce = link.publisher::<Announce>()?;

    let segment = next_segment(&args.out);
    let recording_path = args.out.join(format!("recording-{segment}.bin"));
    let header = RecordingHeader {
        format_version: monitor::recording::RECORDING_FORMAT_VERSION,
        scenario: scenario.name.clone(),
        controller: args.controller.clone(),
        mode: args.run.mode.as_str().to_string(),
        rate_hz: scenario.run.rate_hz,
        dof: scenario.dof() as u32,
        segment,
        run_id: args.run.run_id.clone(),
    };
    let writer = RecordingWriter::spawn(recording_path.clone(), header, 1 << 16)?;
    let instance_id = link::instance_id();
    publish(
        &announce,
        link::announce(Process::Monitor, AnnounceKind::Hello, instance_id, 0),
    )?;

    let lag = match args.run.mode {
        Mode::Lockstep => u64::MAX,
        Mode::Realtime => ((scenario.run.rate_hz * 0.05) as u64).max(64),
    };
    let dof = scenario.dof();
    let mut joiner = Joiner::new(dof, &scenario.controller.reference, lag);
    let mut timing = CycleTiming::new();
    let mut sink = Sink {
        metrics: MetricsAccumulator::new(dof, scenario.run.duration_s),
        figure_records: Vec::new(),
        decimation: (scenario.cycles() / FIGURE_POINTS).max(1),
        writer,
        last_abs_e1: vec![0.0; dof],
    };
    let mut processes = monitor::ProcessMap::new();
    processes.insert("plant", 0);
    processes.insert("controller", 0);
    processes.insert("monitor", std::process::id());
    let mut event_log: Vec<EventRecord> = Vec::new();
    let mut run_end: Option<u64> = None;
    let mut torques_seen: u64 = 0;
    let mut last_data = Instant::now();
    let mut last_peer_check = Instant::now();
    let mut stall_reported = false;
    let mut plant_lost: Option<String> = None;
    let mut last_progress = Instant::now();
    let tty = std::io::stdout().is_terminal();

    loop {
        let mut got_data = false;
        while let Some(s) = receive(&states)? {
            joiner.on_state(&s);
            got_data = true;
        }
        while let Some(t) = receive(&truths)? {
            if t.flags & cycle_flags::MISSED != 0 {
                timing.missed();
            } else {
                timing.on_time(t.latency_ns);
            }
            joiner.on_truth(&t);
            got_data = true;
        }
        while let Some(m) = receive(&telemetry)? {
            joiner.on_telemetry(&m);
        }
        while receive(&torques)?.is_some() {
            torques_seen += 1;
        }
        while let Some(e) = receive(&events)? {
            let record = event_record(&e);
            let _ = sink.writer.send(RecordItem::Event(record.clone()));
            if event_log.len() < 100_000 {
                event_log.push(record);
            }
        }
        while let Some(a) = receive(&control)? {
            let Some(process) = Process::from_u32(a.process) else {
                continue;
            };
            match AnnounceKind::from_u32(a.kind) {
                Some(AnnounceKind::Hello) if process != Process::Supervisor => {
                    processes.insert(process.as_str(), a.pid)
                }
                Some(AnnounceKind::RunEnd) if process == Process::Plant => run_end = Some(a.cycles),
                _ => {}
            }
        }
        joiner.drain(|record, complete| sink.take(record, complete));

        if got_data {
            last_data = Instant::now();
            stall_reported = false;
        }
        if let Some(cycles) = run_end
            && joiner.next_cycle().is_none_or(|n| n >= cycles)
        {
            break;
        }
        let silent = last_data.elapsed().as_secs_f64();
        let started = joiner.next_cycle().is_some();
        if run_end.is_none()
            && silent > args.plant_silence
            && last_peer_check.elapsed() > Duration::from_millis(20)
        {
            last_peer_check = Instant::now();
            if let PeerState::Dead(pid) = link.peer(Process::Plant)? {
                plant_lost = Some(format!("plant lost: process {pid} died"));
                break;
            }
            if started && !stall_reported {
                // A stopped plant is still "alive" to iceoryx2: only the silence shows it.
                stall_reported = true;
                let k = joiner.next_cycle().unwrap_or(0);
                let record = event_record(&link::event(
                    Process::Monitor,
                    EventKind::PlantLost,
                    k,
                    scenario.time_of_cycle(k),
                    1,
                ));
                let _ = sink.writer.send(RecordItem::Event(record.clone()));
                event_log.push(record);
                eprintln!(
                    "monitor: plant silent for {:.0} ms (stalled?)",
                    silent * 1e3
                );
            }
            if started && silent > args.plant_timeout {
                plant_lost = Some(format!("plant silent for {silent:.1} s"));
                break;
            }
            if !started && silent > args.run.startup_timeout + 5.0 {
                bail!(
                    "no data from a plant within {:.1} s (run id `{}`): is the plant running?",
                    args.run.startup_timeout + 5.0,
                    args.run.run_id
                );
            }
        }
        if run_end.is_some() && last_data.elapsed() > Duration::from_secs(2) {
            // The run ended but some cycles never completed: record what there is.
            break;
        }
        if termination::requested() {
            plant_lost = Some("interrupted".to_string());
            break;
        }
        if last_progress.elapsed() > Duration::from_millis(if tty { 250 } else { 5000 }) {
            last_progress = Instant::now();
            let t = joiner
                .next_cycle()
                .map_or(0.0, |k| scenario.time_of_cycle(k));
            let c = timing.counters();
            let line = monitor::status_line(
                t,
                scenario.run.duration_s,
                &sink.last_abs_e1,
                timing.p99_us(),
                c.deadline_misses,
                joiner.lost(),
            );
            let mut stdout = std::io::stdout();
            let _ = if tty {
                write!(stdout, "\r{line}")
            } else {
                writeln!(stdout, "{line}")
            };
            let _ = stdout.flush();
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    if tty {
        println!();
    }
    joiner.flush(|record, complete| sink.take(record, complete));
    let Sink {
        metrics,
        figure_records,
        writer,
        ..
    } = sink;
    if let Some(reason) = &plant_lost {
        eprintln!("monitor: {reason}; writing what was recorded");
        let record = event_record(&link::event(
            Process::Monitor,
            EventKind::PlantLost,
            joiner.next_cycle().unwrap_or(0),
            0.0,
            0,
        ));
        let _ = writer.send(RecordItem::Event(record.clone()));
        event_log.push(record);
    }
    let stats = writer.finish()?;

    let mut summary = Summary::new(
        &scenario,
        &args.controller,
        args.run.mode.as_str(),
        metrics.finish(),
    );
    summary.cycles = run_end.unwrap_or(stats.cycles);
    summary.recording = monitor::RecordingSummary {
        samples: stats.cycles,
        lost: joiner.lost() + stats.dropped,
    };
    summary.processes = processes;
    let counters = read_plant_timing(&args.out).unwrap_or_else(|| timing.counters());
    if args.run.mode == Mode::Realtime {
        summary.timing = monitor::Timing::from_counters(&counters);
    }
    if plant_lost.is_some() || joiner.without_telemetry() > 0 {
        summary.faults = Some(serde_json::json!({
            "plant_lost": plant_lost,
            "cycles_without_telemetry": joiner.without_telemetry(),
            "torques_recorded": torques_seen,
        }));
    }
    let summary_path = args.out.join("summary.json");
    summary.write_json(&summary_path)?;
    if !args.no_figures && !figure_records.is_empty() {
        let title = format!(
            "{} / {} ({}, {} Hz)",
            scenario.name,
            args.controller,
            args.run.mode.as_str(),
            scenario.run.rate_hz
        );
        monitor::plot_tracking(&figure_records, &args.out.join("tracking.png"), &title)?;
        monitor::plot_effort(&figure_records, &args.out.join("effort.png"), &title)?;
    }
    let _ = publish(
        &announce,
        link::announce(
            Process::Monitor,
            AnnounceKind::Goodbye,
            instance_id,
            stats.cycles,
        ),
    );
    eprintln!(
        "monitor: {} cycles recorded, {} lost -> {}",
        stats.cycles,
        summary.recording.lost,
        summary_path.display()
    );
    Ok(())
}

/// Where joined cycles go: metrics, the recording, the figures' sample, the live view.
struct Sink {
    metrics: MetricsAccumulator,
    figure_records: Vec<CycleRecord>,
    decimation: u64,
    writer: RecordingWriter,
    last_abs_e1: Vec<f64>,
}

impl Sink {
    fn take(&mut self, record: &CycleRecord, complete: bool) {
        if complete {
            self.metrics.push(record);
        } else {
            self.metrics.push_without_estimate(record);
        }
        for (j, e) in self.last_abs_e1.iter_mut().enumerate() {
            *e = record.e1[j].abs();
        }
        if record.cycle.is_multiple_of(self.decimation) {
            self.figure_records.push(*record);
        }
        let _ = self.writer.send(RecordItem::Cycle(*record));
    }
}

fn event_record(e: &Event) -> EventRecord {
    EventRecord {
        cycle: e.seq,
        t: e.t,
        stamp_ns: e.stamp_ns,
        kind: EventKind::from_u32(e.kind)
            .map_or("unknown", |k| k.as_str())
            .to_string(),
        detail: format!(
            "{} value={}",
            Process::from_u32(e.source).map_or("unknown", |p| p.as_str()),
            e.value
        ),
    }
}

/// The plant's own counters, if it wrote them (they include stale torques, which the
/// truth stream only flags).
fn read_plant_timing(out: &Path) -> Option<TimingCounters> {
    let text = std::fs::read_to_string(out.join("plant_timing.json")).ok()?;
    let value: serde_json::Value = serde_json::from_str(&text).ok()?;
    serde_json::from_value(value.get("counters")?.clone()).ok()
}
