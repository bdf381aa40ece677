//! `hil replay`: a recording's states fed to a fresh controller in one process, and its
//! torques compared with the recorded ones (per joint max and RMS difference, the first
//! cycle that differs). `--expect-identical` makes any difference a failure, so CI can
//! guard a controller change against a recorded run, and a recording that covers only
//! part of the run a failure too unless `--allow-partial`. The recording is streamed
//! into the controller, never held whole.

use anyhow::{Context, Result};
use clap::Args;
use monitor::recording::RunReader;
use runtime::cli::ExitWith;
use runtime::reports::PlantTiming;
use std::path::{Path, PathBuf};

#[derive(Debug, Args)]
pub struct ReplayCommand {
    /// A recording segment (runs/<run-id>/recording-0.bin) or a run directory (every segment).
    pub recording: PathBuf,
    /// The controller to replay (see `hil controllers`); default: the recorded one.
    #[arg(long)]
    pub controller: Option<String>,
    /// Build the controller from this scenario file instead of the recorded scenario.
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Exit with status 1 unless every torque equals the recorded one bit for bit (and,
    /// without --allow-partial, the recording covers every cycle of the run).
    #[arg(long)]
    pub expect_identical: bool,
    /// With --expect-identical: accept a recording that covers only part of the run
    /// (cut short, or cycles not recorded).
    #[arg(long, visible_alias = "allow-truncated")]
    pub allow_partial: bool,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
}

impl ReplayCommand {
    pub fn execute(self) -> Result<()> {
        let mut run = RunReader::open(&self.recording)?;
        let header = run.header().clone();
        let recorded_scenario = header.scenario().with_context(|| {
            format!(
                "{}: the recorded scenario does not load (give one with --scenario)",
                self.recording.display()
            )
        });
        let scenario = match &self.scenario {
            Some(path) => scenario::Scenario::load(path)?,
            None => header.scenario().with_context(|| {
                format!(
                    "{}: the recorded scenario does not load (give one with --scenario)",
                    self.recording.display()
                )
            })?,
        };
        let controller = self
            .controller
            .clone()
            .unwrap_or_else(|| header.controller.clone());
        let mut last_cycle = None;
        let records = run.cycles().inspect(|r| {
            if let Ok(r) = r {
                last_cycle = Some(r.cycle);
            }
        });
        let mut report = runner::replay::replay(records, &scenario, &controller)?;
        for note in run.notes() {
            eprintln!("hil: {note}");
        }
        report.run_cycles = self.run_cycles(&run, last_cycle, recorded_scenario.as_ref().ok());
        if self.json {
            println!("{}", serde_json::to_string_pretty(&report)?);
        } else {
            println!(
                "replay of {} ({} / {}, {}) with `{controller}`: {} of the run's {} cycles recorded; {} cycles replayed, {} unanswered, {} controller incarnation(s), {} identical",
                self.recording.display(),
                header.scenario,
                header.controller,
                header.mode,
                report.recorded_cycles,
                report.run_cycles,
                report.cycles,
                report.unanswered,
                report.incarnations,
                report.identical_cycles
            );
            println!("joint  max |du| (N m)  rms du (N m)");
            for (j, d) in report.joints.iter().enumerate() {
                println!("{:>5}  {:>14.3e}  {:>12.3e}", j + 1, d.max_abs, d.rms);
            }
            match &report.first_difference {
                Some(f) => println!(
                    "first difference: cycle {}, joint {}: recorded {:e}, replayed {:e}",
                    f.cycle,
                    f.joint + 1,
                    f.recorded,
                    f.replayed
                ),
                None => println!("every torque is identical bit for bit"),
            }
        }
        if self.expect_identical && !report.identical() {
            let f = report.first_difference.expect("not identical");
            return Err(ExitWith {
                code: 1,
                message: format!(
                    "replay differs from the recording from cycle {} (joint {}: recorded {:e}, replayed {:e})",
                    f.cycle,
                    f.joint + 1,
                    f.recorded,
                    f.replayed
                ),
            }
            .into());
        }
        if self.expect_identical && report.partial() && !self.allow_partial {
            return Err(ExitWith {
                code: 1,
                message: format!(
                    "the recording covers {} of the run's {} cycles ({} not recorded): the replay is not of the whole run (--allow-partial accepts it)",
                    report.recorded_cycles,
                    report.run_cycles,
                    report.run_cycles - report.recorded_cycles
                ),
            }
            .into());
        }
        Ok(())
    }

    /// The cycles the run had, as `hil report` counts them (docs/ARCHITECTURE.md): the
    /// recording's ends, the plant's report beside it, the scenario's rate x duration.
    fn run_cycles(
        &self,
        run: &RunReader,
        last_cycle: Option<u64>,
        scenario: Option<&scenario::Scenario>,
    ) -> u64 {
        let dir = if self.recording.is_dir() {
            self.recording.as_path()
        } else {
            self.recording.parent().unwrap_or(Path::new("."))
        };
        let plant = PlantTiming::read(dir).ok();
        let plant_lost = run
            .segments()
            .last()
            .and_then(|s| s.end.as_ref())
            .is_some_and(|e| e.plant_lost.is_some());
        let lost_after = plant_lost.then(|| last_cycle.map_or(0, |c| c + 1));
        match scenario {
            Some(s) => {
                monitor::report::expected_cycles(run.run_end(), plant.as_ref(), lost_after, s)
            }
            None => run
                .run_end()
                .or(plant.map(|p| p.cycles))
                .or(lost_after)
                .unwrap_or(0),
        }
    }
}
