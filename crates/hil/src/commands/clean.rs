//! `hil clean`: removes the shared memory and iceoryx2 files that killed runs left
//! behind. Runs with a live process are never touched. (A new run cleans its own id at
//! start; this is for the ids that are never reused.)

use anyhow::{Result, bail};
use clap::Args;

#[derive(Debug, Args)]
pub struct CleanCommand {
    /// Only runs whose id starts with this.
    #[arg(long, default_value = "", conflicts_with = "run")]
    pub prefix: String,
    /// Only the run with exactly this id.
    #[arg(long)]
    pub run: Option<String>,
}

impl CleanCommand {
    pub fn execute(self) -> Result<()> {
        let report = runtime::namespace::clean_stale_runs(|id| match &self.run {
            Some(run) => id == run,
            None => id.starts_with(&self.prefix),
        })?;
        for id in &report.cleaned {
            println!("cleaned run {id}");
        }
        for (id, left) in &report.failed {
            for (path, why) in left {
                eprintln!("run {id}: could not remove {}: {why}", path.display());
            }
        }
        println!("{} stale run(s) cleaned", report.cleaned.len());
        if !report.failed.is_empty() {
            bail!(
                "{} stale run(s) could not be cleaned whole: {}",
                report.failed.len(),
                report
                    .failed
                    .iter()
                    .map(|(id, _)| id.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
        Ok(())
    }
}
