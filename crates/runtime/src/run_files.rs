//! A run's files in `/dev/shm` and in the iceoryx2 root directory: which run a file
//! belongs to (an exact parse of its name, so no run id ever matches another by
//! prefix), whose they are (another local user's file in a run's namespace is refused,
//! and the run's own are closed to others), and their removal.

use anyhow::{Result, bail};
use ipc_types::services;
use std::os::unix::fs::{MetadataExt, OpenOptionsExt, PermissionsExt};
use std::path::{Path, PathBuf};

/// Environment variable naming the iceoryx2 root directory in place of `/tmp/iceoryx2`
/// (where iceoryx2 keeps its node and service files): a test's private root.
pub const ROOT_ENV: &str = "HIL_IOX_ROOT";

/// Where iceoryx2's shared memory lives (not configurable: POSIX shared memory).
pub const SHM_DIR: &str = "/dev/shm";

/// The iceoryx2 root directory of this process's runs: [`ROOT_ENV`], or iceoryx2's
/// default `/tmp/iceoryx2`.
pub fn iceoryx_root() -> PathBuf {
    match std::env::var_os(ROOT_ENV) {
        Some(dir) if !dir.is_empty() => PathBuf::from(dir),
        _ => PathBuf::from("/tmp/iceoryx2"),
    }
}

/// The run id in the name of one of a run's files, `hil_<id>_<tail>`, where the tail is
/// what iceoryx2 puts after the prefix: a 40-hex hash (of a service name, or of the
/// root) then `_` or `.` (service, port and management files), a decimal node or port
/// id then `.` (node monitors, port tags, events), or `node.` (a node's details). Exact:
/// the files of run `a` and of run `a_b` never parse to the same id. The first `_`
/// followed by such a tail ends the id, which is why a run id may not hold `_` and 40
/// hex digits itself ([`check_run_id`]).
pub fn run_id_of_file(name: &str) -> Option<&str> {
    let rest = name.strip_prefix("hil_")?;
    rest.match_indices('_')
        .find(|(i, _)| is_tail(&rest[i + 1..]))
        .map(|(i, _)| &rest[..i])
}

fn is_tail(tail: &str) -> bool {
    let b = tail.as_bytes();
    let hash = b.len() >= 40
        && b[..40].iter().all(u8::is_ascii_hexdigit)
        && matches!(b.get(40), None | Some(b'_' | b'.'));
    let digits = b.iter().take_while(|c| c.is_ascii_digit()).count();
    hash || (digits > 0 && matches!(b.get(digits), None | Some(b'.'))) || tail.starts_with("node.")
}

/// Refuses a run id whose files' names would not say whose they are: one holding `_`
/// and 40 hex digits, which [`run_id_of_file`] reads as the end of an id.
pub fn check_run_id(local_id: &str) -> Result<()> {
    let ambiguous = local_id.match_indices('_').any(|(i, _)| {
        let b = &local_id.as_bytes()[i + 1..];
        b.len() >= 40 && b[..40].iter().all(u8::is_ascii_hexdigit)
    });
    if ambiguous {
        bail!(
            "run id `{local_id}` holds `_` and 40 hex digits, as the names of iceoryx2's \
             files do after a run id; choose another --run-id"
        );
    }
    Ok(())
}

/// Whether the file called `name` is one of run `local_id`'s.
pub fn is_of_run(name: &str, local_id: &str) -> bool {
    run_id_of_file(name) == Some(local_id)
}

/// Calls `found` with every file in `/dev/shm` and in the iceoryx2 root, its
/// `nodes`, `services` and each node's directory (`nodes/<node id>/`, named by the
/// node id alone: the files in it say whose node it is).
fn each_file(mut found: impl FnMut(PathBuf, &str)) {
    fn walk(dir: &Path, depth: u32, found: &mut dyn FnMut(PathBuf, &str)) {
        for entry in std::fs::read_dir(dir).into_iter().flatten().flatten() {
            let is_dir = entry.file_type().is_ok_and(|t| t.is_dir());
            if is_dir {
                if depth > 0 {
                    walk(&entry.path(), depth - 1, found);
                }
            } else {
                found(entry.path(), &entry.file_name().to_string_lossy());
            }
        }
    }
    walk(Path::new(SHM_DIR), 0, &mut found);
    walk(&iceoryx_root(), 2, &mut found);
}

/// Every file of the run with iceoryx2 namespace `local_id` in `/dev/shm` and the
/// iceoryx2 root.
pub fn files_of(local_id: &str) -> Vec<PathBuf> {
    let mut files = Vec::new();
    each_file(|path, name| {
        if is_of_run(name, local_id) {
            files.push(path);
        }
    });
    files
}

/// Run ids (iceoryx2 namespaces) that have files in `/dev/shm` or the iceoryx2 root.
pub fn namespaces_with_files() -> Vec<String> {
    let mut ids = std::collections::BTreeSet::new();
    each_file(|_, name| {
        if let Some(id) = run_id_of_file(name)
            && services::validate_run_id(id).is_ok()
        {
            ids.insert(id.to_string());
        }
    });
    ids.into_iter().collect()
}

fn euid() -> u32 {
    // SAFETY: geteuid(2) cannot fail.
    unsafe { libc::geteuid() }
}

/// Refuses to work in an iceoryx2 root directory another user owns or may write to:
/// its owner could rename or replace a live run's node files.
pub fn check_root() -> Result<()> {
    let root = iceoryx_root();
    for dir in [root.clone(), root.join("nodes"), root.join("services")] {
        let Ok(meta) = std::fs::symlink_metadata(&dir) else {
            continue; // iceoryx2 creates it, as this user.
        };
        let mode = meta.mode() & 0o7777;
        if meta.file_type().is_symlink() || !meta.is_dir() {
            bail!(
                "the iceoryx2 directory {} is not a directory; remove it when none of \
                 its runs is live",
                dir.display()
            );
        }
        if meta.uid() != euid() || mode & 0o022 != 0 {
            bail!(
                "the iceoryx2 directory {} belongs to uid {} (mode {mode:o}), and this \
                 user (uid {}) must own it alone: remove it when none of its runs is \
                 live, or run as its owner",
                dir.display(),
                meta.uid(),
                euid()
            );
        }
    }
    Ok(())
}

/// Refuses a run whose files (in `/dev/shm` or the iceoryx2 root) another user made:
/// they could hang the run or feed it their own data. One line, naming the first.
pub fn check_owned(local_id: &str) -> Result<()> {
    check_root()?;
    let me = euid();
    for path in files_of(local_id) {
        let Ok(meta) = std::fs::symlink_metadata(&path) else {
            continue; // removed meanwhile
        };
        if meta.uid() != me {
            bail!(
                "run id `{local_id}`: {} belongs to uid {}, not to this user (uid {me}); \
                 choose another --run-id",
                path.display(),
                meta.uid()
            );
        }
    }
    Ok(())
}

/// Closes the run's files in `/dev/shm` to other users (iceoryx2 makes its per-prefix
/// management counter readable and writable by everyone): opened without following a
/// link, checked to be this user's, then changed through the descriptor. Returns how
/// many were changed.
pub fn close_to_others(local_id: &str) -> Result<usize> {
    let me = euid();
    let mut changed = 0;
    for entry in std::fs::read_dir(SHM_DIR).into_iter().flatten().flatten() {
        if !is_of_run(&entry.file_name().to_string_lossy(), local_id) {
            continue;
        }
        let path = entry.path();
        let file = match std::fs::OpenOptions::new()
            .read(true)
            .custom_flags(libc::O_NOFOLLOW | libc::O_NONBLOCK)
            .open(&path)
        {
            Ok(file) => file,
            Err(_) => continue, // removed meanwhile, or a link: check_owned refuses it
        };
        let meta = file.metadata()?;
        if meta.uid() != me || !meta.is_file() {
            bail!(
                "run id `{local_id}`: {} belongs to uid {}, not to this user (uid {me}); \
                 choose another --run-id",
                path.display(),
                meta.uid()
            );
        }
        let mode = meta.mode() & 0o7777;
        if mode & 0o077 != 0 {
            file.set_permissions(std::fs::Permissions::from_mode(mode & 0o700))?;
            changed += 1;
        }
    }
    Ok(changed)
}

/// Removes every file of run `local_id` that is left, and each node directory that
/// this leaves empty; returns what could not be removed, and why.
pub fn remove_all(local_id: &str) -> Vec<(PathBuf, String)> {
    let nodes = iceoryx_root().join("nodes");
    let mut failed = Vec::new();
    for path in files_of(local_id) {
        match std::fs::remove_file(&path) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => {
                failed.push((path, e.to_string()));
                continue;
            }
        }
        // A node's own directory: removed once empty (never one with another file).
        if let Some(dir) = path.parent()
            && dir.parent() == Some(nodes.as_path())
        {
            let _ = std::fs::remove_dir(dir);
        }
    }
    failed
}

#[cfg(test)]
mod tests {
    use super::*;

    const HASH: &str = "9204dd183d1c4d8e1ff592a30766ffa6765aa8b5";

    /// The names iceoryx2 0.10 gives a run's files, read off a live run of id `id`.
    fn names_of(id: &str) -> Vec<String> {
        [
            format!("hil_{id}_{HASH}_node.0_10_0.global_mgmt"),
            format!("hil_{id}_{HASH}_158456794628650308561363011309.data"),
            format!("hil_{id}_{HASH}_237684956774016676669039838955.dynamic"),
            format!("hil_{id}_{HASH}_1584567_1584565.connection"),
            format!("hil_{id}_{HASH}.service"),
            format!("hil_{id}_{HASH}.service_tag"),
            format!("hil_{id}_633825769714906875111346800365.event"),
            format!("hil_{id}_469230364158795523819243.node_monitor"),
            format!("hil_{id}_469230364158795523819243.node_monitor_owner_lock"),
            format!("hil_{id}_316913119288318427709814343403.port_tag"),
            format!("hil_{id}_node.details"),
        ]
        .into()
    }

    #[test]
    fn run_ids_are_read_from_every_kind_of_file_name() {
        for id in ["r-1", "a_b", "t-x-1-2", "x_5", "a_node", "n_1_2"] {
            for name in names_of(id) {
                assert_eq!(run_id_of_file(&name), Some(id), "{name}");
            }
        }
        assert_eq!(run_id_of_file("iox2_something"), None);
        assert_eq!(run_id_of_file("hil_nodigits_abc.node"), None);
        assert_eq!(run_id_of_file("hil_x"), None);
    }

    #[test]
    fn no_run_id_matches_another_by_prefix() {
        for name in names_of("isoB_y") {
            assert!(is_of_run(&name, "isoB_y"), "{name}");
            assert!(!is_of_run(&name, "isoB"), "{name}");
        }
        for name in names_of("isoB") {
            assert!(is_of_run(&name, "isoB"), "{name}");
            assert!(!is_of_run(&name, "isoB_y"), "{name}");
        }
    }

    #[test]
    fn a_run_id_that_would_read_as_a_file_name_is_refused() {
        let line = check_run_id(&format!("a_{HASH}")).unwrap_err().to_string();
        assert!(line.contains("40 hex digits"), "{line}");
        assert!(check_run_id(&format!("a{HASH}")).is_ok());
        assert!(check_run_id("t-iso-12-0_y").is_ok());
    }
}
