//! Run ids and output directories.

use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};

/// A fresh run id: UTC date and time plus the pid, e.g. `20261214-034414-12345`.
pub fn new_run_id() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let (days, rem) = ((secs / 86_400) as i64, secs % 86_400);
    let (y, m, d) = civil_from_days(days);
    format!(
        "{y:04}{m:02}{d:02}-{:02}{:02}{:02}-{}",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60,
        std::process::id()
    )
}

/// Days since 1970-01-01 to (year, month, day), proleptic Gregorian (H. Hinnant's algorithm).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (yoe + era * 400 + i64::from(m <= 2), m, d)
}

/// What to do with an `--out` directory that already holds files.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reuse {
    /// Refuse it: two runs never mix in one directory.
    Refuse,
    /// Remove what an earlier run wrote there first (`--overwrite`).
    Overwrite,
    /// Keep it: the root of a suite (bench, soak, compare) whose runs each get their own
    /// subdirectory, replaced whole.
    Keep,
}

/// Creates the output directory (owner-only, when it is new) or checks an existing one:
/// it must belong to this user, and hold nothing unless `reuse` says what to do with it.
/// Checks that it is writable, so a bad `--out` fails before any process starts. An
/// existing directory's mode is left as its owner set it.
pub fn prepare_out_dir(dir: &Path, reuse: Reuse) -> Result<PathBuf> {
    use std::os::unix::fs::{DirBuilderExt, MetadataExt};
    if let Some(parent) = dir.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).with_context(|| {
            format!(
                "cannot create output directory {} (its parent {})",
                dir.display(),
                parent.display()
            )
        })?;
    }
    match std::fs::DirBuilder::new().mode(0o700).create(dir) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
            let meta = std::fs::metadata(dir)
                .with_context(|| format!("cannot read output directory {}", dir.display()))?;
            if !meta.is_dir() {
                bail!("--out {}: not a directory", dir.display());
            }
            // SAFETY: geteuid(2) cannot fail.
            let me = unsafe { libc::geteuid() };
            if meta.uid() != me {
                bail!(
                    "--out {}: the directory belongs to uid {}, not to this user (uid {me}); \
                     choose a directory of your own",
                    dir.display(),
                    meta.uid()
                );
            }
            match reuse {
                Reuse::Refuse => refuse_non_empty(dir)?,
                Reuse::Overwrite => remove_run_outputs(dir)?,
                Reuse::Keep => {}
            }
        }
        Err(e) => {
            return Err(e)
                .with_context(|| format!("cannot create output directory {}", dir.display()));
        }
    }
    let probe = dir.join(".write-test");
    runtime::out_file::create_new(&probe)
        .with_context(|| format!("output directory {} is not writable", dir.display()))?;
    std::fs::remove_file(&probe).ok();
    dir.canonicalize()
        .with_context(|| format!("cannot resolve {}", dir.display()))
}

fn entries(dir: &Path) -> Result<Vec<std::fs::DirEntry>> {
    std::fs::read_dir(dir)
        .and_then(|entries| entries.collect::<std::io::Result<Vec<_>>>())
        .with_context(|| format!("cannot list output directory {}", dir.display()))
}

fn refuse_non_empty(dir: &Path) -> Result<()> {
    let entries = entries(dir)?;
    if let Some(first) = entries.first() {
        bail!(
            "--out {} is not empty ({} entries, e.g. `{}`); pass --overwrite to replace the \
             run in it whole, or choose a new directory",
            dir.display(),
            entries.len(),
            first.file_name().to_string_lossy()
        );
    }
    Ok(())
}

/// Whether `name` is a file some run writes into its directory.
pub fn is_run_output(name: &str) -> bool {
    let json = |prefix: &str| name.starts_with(prefix) && name.ends_with(".json");
    matches!(
        name,
        "summary.json" | "scenario.toml" | "processes.json" | ".write-test" | ".plant-write-test"
    ) || name == runtime::reports::PlantTiming::FILE
        || json(runtime::reports::ControllerStats::PREFIX)
        || json("bridge_")
        || (name.starts_with("recording-") && name.ends_with(".bin"))
        || name.ends_with(".log")
        || name.ends_with(".png")
        || runtime::out_file::is_staging(name)
}

/// `--overwrite`: removes what an earlier run wrote in `dir`, never following a link
/// (a link is removed itself). Anything else in it is refused before anything is
/// removed: `--overwrite` replaces a run, not a directory of other files.
fn remove_run_outputs(dir: &Path) -> Result<()> {
    let entries = entries(dir)?;
    if let Some(other) = entries
        .iter()
        .find(|e| !is_run_output(&e.file_name().to_string_lossy()))
    {
        bail!(
            "--out {} holds `{}`, which no run writes; --overwrite replaces only a run's \
             directory: choose a new directory",
            dir.display(),
            other.file_name().to_string_lossy()
        );
    }
    for entry in entries {
        let path = entry.path();
        let kind = entry
            .file_type()
            .with_context(|| format!("cannot read {}", path.display()))?;
        let removed = if kind.is_dir() {
            // Does not follow links inside it either.
            std::fs::remove_dir_all(&path)
        } else {
            std::fs::remove_file(&path)
        };
        removed.with_context(|| format!("--overwrite: cannot remove {}", path.display()))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn civil_dates_are_right() {
        assert_eq!(civil_from_days(0), (1970, 1, 1));
        assert_eq!(civil_from_days(20_436), (2025, 12, 14));
        assert_eq!(civil_from_days(11_016), (2000, 2, 29));
    }

    #[test]
    fn run_ids_are_valid_service_namespaces() {
        let id = new_run_id();
        assert!(ipc_types::services::validate_run_id(&id).is_ok(), "{id}");
    }
}
