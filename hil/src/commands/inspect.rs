//! `hil inspect`: what a recording holds: its header, counts, and optionally every cycle
//! or every event as text (one line each, for grep and plotting tools).

use anyhow::Result;
use clap::Args;
use monitor::RecordItem;
use std::path::PathBuf;

#[derive(Debug, Args)]
pub struct InspectCommand {
    /// A recording segment, e.g. runs/<run-id>/recording-0.bin.
    pub recording: PathBuf,
    /// Print every cycle: cycle, t, latency_ns, flags, then per joint q, dq, e1, u, dhat, dtilde.
    #[arg(long)]
    pub cycles: bool,
    /// Print every event: cycle, t, kind, detail.
    #[arg(long)]
    pub events: bool,
}

impl InspectCommand {
    pub fn execute(self) -> Result<()> {
        let recording = monitor::read_recording_status(&self.recording)?;
        let h = &recording.header;
        let cycles = recording
            .items
            .iter()
            .filter(|i| matches!(i, RecordItem::Cycle(_)))
            .count();
        println!(
            "# {}: run {} segment {}, {} / {} ({}, {} Hz, {} joints): {cycles} cycles, {} events{}",
            self.recording.display(),
            h.run_id,
            h.segment,
            h.scenario,
            h.controller,
            h.mode,
            h.rate_hz,
            h.dof,
            recording.items.len() - cycles,
            if recording.truncated {
                format!(
                    ", last {} bytes cut off (writer killed)",
                    recording.truncated_bytes
                )
            } else {
                String::new()
            }
        );
        let dof = h.dof as usize;
        for item in &recording.items {
            match item {
                RecordItem::Cycle(r) if self.cycles => {
                    let mut line = format!("{} {:.6} {} {}", r.cycle, r.t, r.latency_ns, r.flags);
                    let dtilde = r.dtilde();
                    for values in [&r.q, &r.dq, &r.e1, &r.u, &r.dhat, &dtilde] {
                        for v in &values[..dof] {
                            line.push_str(&format!(" {v:.9e}"));
                        }
                    }
                    println!("{line}");
                }
                RecordItem::Event(e) if self.events => {
                    println!("{} {:.6} {} {}", e.cycle, e.t, e.kind, e.detail)
                }
                _ => {}
            }
        }
        Ok(())
    }
}
