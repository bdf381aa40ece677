//! `hil export`: a recording as MCAP (Foxglove, Rerun) or CSV (spreadsheets, pandas),
//! to a file or standard output, streamed record by record.

use super::output;
use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use monitor::RecordingHeader;
use monitor::export::{CsvExport, McapExport, NoSeek};
use monitor::recording::RunReader;
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::{Path, PathBuf};

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Format {
    /// One channel per stream, JSON messages with JSON Schemas.
    Mcap,
    /// One row per cycle, units in the header.
    Csv,
}

#[derive(Debug, Args)]
pub struct ExportCommand {
    /// A recording segment (runs/<run-id>/recording-0.bin) or a run directory (every segment).
    pub recording: PathBuf,
    #[arg(long, value_enum)]
    pub format: Format,
    /// Output file (default: standard output).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

impl ExportCommand {
    /// Streams the recording into the output (memory does not grow with its length).
    pub fn execute(self) -> Result<()> {
        let mut run = RunReader::open(&self.recording)?;
        let header = run.header().clone();
        let written = match (&self.out, self.format) {
            (Some(path), format) => {
                let file = File::create(path)
                    .with_context(|| format!("cannot write {}", path.display()))?;
                let out = BufWriter::with_capacity(1 << 16, file);
                match format {
                    Format::Csv => csv(out, &mut run, &header),
                    Format::Mcap => mcap(
                        McapExport::new(out, &header, false)?,
                        &mut run,
                        &self.recording,
                    ),
                }
                .with_context(|| format!("cannot write {}", path.display()))
            }
            (None, Format::Csv) => csv(output::stdout(), &mut run, &header),
            (None, Format::Mcap) => {
                let out = NoSeek::new(output::stdout());
                mcap(
                    McapExport::new(out, &header, true)?,
                    &mut run,
                    &self.recording,
                )
            }
        };
        // A reader that went away (`| head`) ends the export quietly.
        if let Err(e) = written
            && !e.chain().any(|c| {
                c.downcast_ref::<std::io::Error>()
                    .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
            })
        {
            return Err(e);
        }
        for note in run.notes() {
            eprintln!("hil: {note}");
        }
        Ok(())
    }
}

fn csv(out: impl Write, run: &mut RunReader, header: &RecordingHeader) -> Result<()> {
    let mut csv = CsvExport::new(out, header.dof as usize)?;
    while let Some(r) = run.next_cycle()? {
        csv.row(&r)?;
    }
    Ok(csv.finish()?)
}

/// The cycles of `run` with the events of a second pass over the same files merged in
/// by time (MCAP readers expect log-time order).
fn mcap<W: Write + Seek>(
    mut mcap: McapExport<W>,
    run: &mut RunReader,
    recording: &Path,
) -> Result<()> {
    let mut events = RunReader::open(recording)?;
    let mut next_event = events.next_event()?;
    while let Some(r) = run.next_cycle()? {
        while let Some(e) = next_event.filter(|e| e.t <= r.t) {
            mcap.event(&e).context("MCAP export")?;
            next_event = events.next_event()?;
        }
        mcap.cycle(&r).context("MCAP export")?;
    }
    while let Some(e) = next_event {
        mcap.event(&e).context("MCAP export")?;
        next_event = events.next_event()?;
    }
    mcap.finish().context("MCAP export")
}
