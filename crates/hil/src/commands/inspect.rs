//! `hil inspect`: what a recording holds: its header, counts, and optionally every cycle
//! or every event as text (one line each, for grep and plotting tools). A damaged
//! recording is printed as far as it is intact, and the command then fails naming
//! where the damage is. The segment is streamed, never held whole.

use super::output;
use anyhow::{Result, bail};
use clap::Args;
use monitor::recording::{SegmentReader, SegmentStatus};
use monitor::{RecordItem, RecordingHeader};
use std::io::Write;
use std::path::PathBuf;

#[derive(Debug, Args)]
pub struct InspectCommand {
    /// A recording segment, e.g. runs/<run-id>/recording-0.bin.
    pub recording: PathBuf,
    /// Print every cycle: cycle, t, latency_ns, flags, then per joint q, dq, e1, u, dhat, dtilde.
    #[arg(long)]
    pub cycles: bool,
    /// Print every event: cycle, t, kind, source, value.
    #[arg(long)]
    pub events: bool,
}

/// What one pass over the segment counted.
struct Counts {
    cycles: u64,
    events: u64,
    ended: bool,
    status: SegmentStatus,
}

impl InspectCommand {
    /// Streams the segment: one pass for the counts and the damage, a second for the
    /// lines (memory does not grow with the recording's length).
    pub fn execute(self) -> Result<()> {
        let mut reader = SegmentReader::open(&self.recording)?;
        let mut counts = Counts {
            cycles: 0,
            events: 0,
            ended: false,
            status: SegmentStatus::default(),
        };
        while let Some(item) = reader.next_item()? {
            match item {
                RecordItem::Cycle(_) => counts.cycles += 1,
                RecordItem::Event(_) => counts.events += 1,
                RecordItem::End(_) => counts.ended = true,
            }
        }
        counts.status = reader.status().clone();
        let mut out = output::stdout();
        output::unless_closed(self.print_head(&mut out, reader.header(), &counts))?;
        if self.cycles || self.events {
            let mut again = SegmentReader::open(&self.recording)?;
            while let Some(item) = again.next_item()? {
                if let Err(e) = self.print_item(&mut out, &item, again.header().dof as usize) {
                    return output::unless_closed(Err(e));
                }
            }
        }
        output::unless_closed(out.flush())?;
        if let Some(damage) = counts.status.damage_summary() {
            bail!("{}: {damage}", self.recording.display());
        }
        Ok(())
    }

    fn print_head(
        &self,
        out: &mut impl Write,
        h: &RecordingHeader,
        counts: &Counts,
    ) -> std::io::Result<()> {
        let status = &counts.status;
        writeln!(
            out,
            "# {}: run {} segment {}, {} / {} ({}, {} Hz, {} joints): {} cycles, {} events{}{}",
            self.recording.display(),
            h.run_id,
            h.segment,
            h.scenario,
            h.controller,
            h.mode,
            h.rate_hz,
            h.dof,
            counts.cycles,
            counts.events,
            if counts.ended { ", ended cleanly" } else { "" },
            if status.truncated {
                format!(
                    ", last {} bytes cut off (writer stopped mid-frame)",
                    status.truncated_bytes
                )
            } else {
                String::new()
            }
        )?;
        writeln!(
            out,
            "# recorded by {} on {} ({} cores, kernel {}) at {} ns since the epoch",
            h.git_revision, h.host.cpu, h.host.cores, h.host.kernel, h.start_unix_ns
        )?;
        for d in &status.damage {
            writeln!(
                out,
                "# damage at byte {}: {} ({} bytes skipped)",
                d.offset, d.reason, d.bytes
            )?;
        }
        let more = status.damage_stretches - status.damage.len() as u64;
        if more > 0 {
            writeln!(out, "# and {more} more damaged stretch(es)")?;
        }
        Ok(())
    }

    fn print_item(
        &self,
        out: &mut impl Write,
        item: &RecordItem,
        dof: usize,
    ) -> std::io::Result<()> {
        match item {
            RecordItem::Cycle(r) if self.cycles => {
                let mut line = format!("{} {:.6} {} {}", r.cycle, r.t, r.latency_ns, r.flags);
                let dtilde = r.dtilde();
                for values in [&r.q, &r.dq, &r.e1, &r.u, &r.dhat, &dtilde] {
                    for v in &values[..dof] {
                        line.push_str(&format!(" {v:.9e}"));
                    }
                }
                writeln!(out, "{line}")
            }
            RecordItem::Event(e) if self.events => writeln!(
                out,
                "{} {:.6} {} {} {}",
                e.cycle, e.t, e.kind, e.source, e.value
            ),
            _ => Ok(()),
        }
    }
}
