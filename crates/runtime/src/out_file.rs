//! How every process creates a file in a run directory (`--out`). The directory may be
//! a path another local user can reach, so no output is ever written through a link a
//! stranger left there: each file is created new (`O_CREAT | O_EXCL | O_NOFOLLOW`,
//! mode 0600), and a file a run rewrites (the summary, a figure) is made aside under a
//! fresh name and renamed over its place, which replaces a link instead of following
//! it (docs/ARCHITECTURE.md, "The run directory").

use std::fs::{File, OpenOptions};
use std::io::{self, Write};
use std::os::unix::fs::{DirBuilderExt, OpenOptionsExt};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU32, Ordering};

/// Creates `dir` if need be and checks that a file can be created in it, so a run whose
/// output cannot be written fails before its first cycle rather than at its end.
pub fn check_writable_dir(dir: &Path) -> anyhow::Result<()> {
    use anyhow::Context;
    std::fs::create_dir_all(dir)
        .with_context(|| format!("cannot create output directory {}", dir.display()))?;
    let probe = dir.join(".plant-write-test");
    create_new(&probe)
        .with_context(|| format!("output directory {} is not writable", dir.display()))?;
    let _ = std::fs::remove_file(probe);
    Ok(())
}

/// Creates `path`, which must not exist yet (not even as a dangling link), for writing.
pub fn create_new(path: &Path) -> io::Result<File> {
    OpenOptions::new()
        .write(true)
        .create_new(true)
        .custom_flags(libc::O_NOFOLLOW)
        .mode(0o600)
        .open(path)
}

/// Opens `path` to append to it, creating it if it is missing: a log that every
/// incarnation of a restarted process extends. A link in its place is refused
/// (`O_NOFOLLOW`), and so is anything but a regular file.
pub fn append(path: &Path) -> io::Result<File> {
    let file = OpenOptions::new()
        .append(true)
        .create(true)
        .custom_flags(libc::O_NOFOLLOW | libc::O_NONBLOCK)
        .mode(0o600)
        .open(path)?;
    if !file.metadata()?.is_file() {
        return Err(io::Error::other(format!(
            "{} is not a regular file",
            path.display()
        )));
    }
    Ok(file)
}

/// Writes `bytes` as the new content of `path`, replacing whatever is there (a link
/// too, without following it).
pub fn write_replacing(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let staged = Staged::new(path)?;
    let mut file = create_new(staged.path())?;
    file.write_all(bytes)?;
    file.sync_data().ok();
    drop(file);
    staged.commit()
}

/// A file made aside in a fresh private directory next to its final place, then
/// renamed there ([`Staged::commit`]): for writers that need a path to write to (a
/// plotting library). The directory is removed when the value is dropped.
pub struct Staged {
    dir: PathBuf,
    file: PathBuf,
    target: PathBuf,
}

impl Staged {
    pub fn new(target: &Path) -> io::Result<Staged> {
        static COUNTER: AtomicU32 = AtomicU32::new(0);
        let name = target
            .file_name()
            .ok_or_else(|| io::Error::other(format!("{} has no file name", target.display())))?;
        let parent = match target.parent() {
            Some(p) if !p.as_os_str().is_empty() => p,
            _ => Path::new("."),
        };
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let dir = parent.join(format!(
            ".staging-{}-{n}-{}",
            std::process::id(),
            name.to_string_lossy()
        ));
        // mkdir fails on anything already there, a link included: the directory is ours.
        std::fs::DirBuilder::new().mode(0o700).create(&dir)?;
        Ok(Staged {
            file: dir.join(name),
            dir,
            target: target.to_path_buf(),
        })
    }

    /// Where to write the file.
    pub fn path(&self) -> &Path {
        &self.file
    }

    /// Moves the written file to its place.
    pub fn commit(self) -> io::Result<()> {
        use std::os::unix::fs::PermissionsExt;
        // The writer made it with its own mode; a run's files are its owner's.
        std::fs::set_permissions(&self.file, std::fs::Permissions::from_mode(0o600))?;
        std::fs::rename(&self.file, &self.target)
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// Whether `name` is a staging directory [`Staged`] left behind (a killed writer).
pub fn is_staging(name: &str) -> bool {
    name.starts_with(".staging-")
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::{PermissionsExt, symlink};

    fn dir(test: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("hil-out-file-{test}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir(&d).unwrap();
        d
    }

    #[test]
    fn no_writer_follows_a_link_in_the_run_directory() {
        let d = dir("links");
        let victim = d.join("victim");
        std::fs::write(&victim, b"keep").unwrap();
        for name in ["summary.json", "monitor.log", "recording-0.bin"] {
            symlink(&victim, d.join(name)).unwrap();
        }
        assert!(create_new(&d.join("recording-0.bin")).is_err());
        assert!(append(&d.join("monitor.log")).is_err());
        write_replacing(&d.join("summary.json"), b"{}").unwrap();
        assert_eq!(std::fs::read(&victim).unwrap(), b"keep");
        let summary = d.join("summary.json");
        assert!(!summary.symlink_metadata().unwrap().is_symlink());
        assert_eq!(std::fs::read(&summary).unwrap(), b"{}");
        let mode = summary.metadata().unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o600);
        let left: Vec<_> = std::fs::read_dir(&d)
            .unwrap()
            .flatten()
            .filter(|e| is_staging(&e.file_name().to_string_lossy()))
            .collect();
        assert!(left.is_empty(), "{left:?}");
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_rewritten_file_replaces_the_old_one_and_a_log_is_extended() {
        let d = dir("rewrite");
        write_replacing(&d.join("a.json"), b"1").unwrap();
        write_replacing(&d.join("a.json"), b"2").unwrap();
        assert_eq!(std::fs::read(d.join("a.json")).unwrap(), b"2");
        append(&d.join("x.log")).unwrap().write_all(b"a").unwrap();
        append(&d.join("x.log")).unwrap().write_all(b"b").unwrap();
        assert_eq!(std::fs::read(d.join("x.log")).unwrap(), b"ab");
        assert!(create_new(&d.join("a.json")).is_err());
        std::fs::remove_dir_all(&d).unwrap();
    }
}
