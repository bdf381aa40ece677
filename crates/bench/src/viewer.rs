//! What watching a run costs its loop: the same real-time run without and with a live
//! view attached (`hil top RUN_ID --headless`: the viewer's subscriptions, drains and
//! frame drawing, without a terminal), alternated so drift of the host hits both alike.

use crate::report::ProcessRun;
use crate::suite::{BenchOptions, process_run};
use anyhow::{Context, Result};
use std::path::Path;
use std::process::{Child, Command, Stdio};

/// A headless `hil top` attached to run `run_id`: it waits for the run's plant and
/// leaves when the run ends; killed when dropped if it has not.
pub struct Viewer(Child);

impl Viewer {
    pub fn attach(run_id: &str) -> Result<Viewer> {
        let hil = runner::experiment::bin_dir()?.join("hil");
        let child = Command::new(&hil)
            .args(["top", run_id, "--headless", "--wait", "60"])
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .with_context(|| format!("cannot start {}", hil.display()))?;
        Ok(Viewer(child))
    }

    /// Waits for the viewer to leave (the run is over) and returns its closing line.
    pub fn finish(mut self) -> Result<String> {
        let mut line = String::new();
        if let Some(mut out) = self.0.stdout.take() {
            std::io::Read::read_to_string(&mut out, &mut line)?;
        }
        let status = self.0.wait()?;
        anyhow::ensure!(status.success(), "the viewer failed ({status})");
        Ok(line.trim().to_string())
    }
}

impl Drop for Viewer {
    fn drop(&mut self) {
        if let Ok(None) = self.0.try_wait() {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
}

/// A 1 kHz real-time run named `name` with a viewer attached for its whole length.
pub fn watched_run(opts: &BenchOptions, out: &Path, name: &str) -> Result<ProcessRun> {
    let run_id = format!("bench-view-{}-{name}", std::process::id());
    let viewer = Viewer::attach(&run_id)?;
    let run = process_run(opts, out, name, |e| e.run_id = Some(run_id.clone()))?;
    let line = viewer.finish()?;
    crate::progress(&format!("bench: {line}"));
    Ok(run)
}

/// `hil bench --viewer-cost`: `repeat` pairs of runs, without and with the viewer; prints
/// a table of the misses and latencies and returns the pairs.
pub fn cost(opts: &BenchOptions, repeat: usize) -> Result<Vec<(ProcessRun, ProcessRun)>> {
    let out = runner::run_dir::prepare_out_dir(&opts.out, runner::run_dir::Reuse::Keep)?;
    let mut pairs = Vec::new();
    for i in 0..repeat {
        let without = process_run(opts, &out, &format!("without-viewer-{i}"), |_| {})?;
        let with = watched_run(opts, &out, &format!("with-viewer-{i}"))?;
        pairs.push((without, with));
    }
    println!(
        "What the live view costs the loop: {repeat} pair(s) of {} s real-time runs at 1 kHz",
        opts.duration_s
    );
    println!(
        "| pair | viewer | cycles | misses | by cause | plant overruns | round trip p50 us | p99 us | max us |"
    );
    println!("|---:|---|---:|---:|---|---:|---:|---:|---:|");
    let (mut a, mut b) = (0, 0);
    for (i, (without, with)) in pairs.iter().enumerate() {
        for (r, viewer) in [(without, "no"), (with, "yes")] {
            println!(
                "| {i} | {viewer} | {} | {} | {} | {} | {:.1} | {:.1} | {:.1} |",
                r.cycles,
                r.misses,
                r.misses_by_cause.describe(),
                r.overruns,
                r.p50_us,
                r.p99_us,
                r.max_us
            );
        }
        a += without.misses;
        b += with.misses;
    }
    println!("misses in total: {a} without the viewer, {b} with it");
    println!("results: {}", out.display());
    Ok(pairs)
}
