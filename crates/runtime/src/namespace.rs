//! A run's iceoryx2 namespace: its config (the run's own file prefix), the nodes in it
//! (alive, or dead and leaving resources behind) and its files in `/dev/shm` and
//! `/tmp/iceoryx2`. What lets a killed run be cleaned up without touching a live one.

use crate::run_files;
use anyhow::{Result, anyhow, bail};
use iceoryx2::node::NodeView;
use iceoryx2::prelude::ipc::Service as Ipc;
use iceoryx2::prelude::*;
use ipc_types::services;
use std::time::Duration;

/// Environment variable naming this host's side of a run: every process of one side
/// carries the same tag, and the run's iceoryx2 namespace on this machine becomes
/// `<run-id>_<tag>`. Two sides of one two-host run on one machine (two network
/// namespaces, which do not separate `/dev/shm`) can then never meet through shared
/// memory. Unset (every single-host run), the namespace is the run id itself.
pub const HOST_TAG_ENV: &str = "HIL_IOX_TAG";

/// The iceoryx2 namespace of run `run_id` on this side: the run id, plus the host tag
/// when one is set (see [`HOST_TAG_ENV`]).
pub fn local_id(run_id: &str) -> Result<String> {
    let id = match std::env::var(HOST_TAG_ENV) {
        Ok(tag) if !tag.is_empty() => {
            if tag.len() > 8 || !tag.bytes().all(|b| b.is_ascii_alphanumeric()) {
                bail!("{HOST_TAG_ENV}=`{tag}` must be 1 to 8 letters or digits");
            }
            format!("{run_id}_{tag}")
        }
        _ => run_id.to_string(),
    };
    services::validate_run_id(&id).map_err(|e| anyhow!(e))?;
    run_files::check_run_id(&id)?;
    Ok(id)
}

/// The iceoryx2 config of a run: defaults plus the run's prefix (of its namespace on
/// this side, [`local_id`]). Built from `Config::default()` so no config file is needed
/// (and no warning printed).
pub fn run_config(run_id: &str) -> Result<Config> {
    services::validate_run_id(run_id).map_err(|e| anyhow!(e))?;
    let id = local_id(run_id)?;
    prefix_config(&services::run_prefix(&id))
        .map_err(|e| anyhow!("run id `{run_id}` does not make a valid file prefix: {e}"))
}

/// The iceoryx2 config of the namespace with file prefix `prefix`, ours or not.
fn prefix_config(prefix: &str) -> Result<Config> {
    let mut config = Config::default();
    config.global.prefix =
        FileName::new(prefix.as_bytes()).map_err(|e| anyhow!("prefix `{prefix}`: {e:?}"))?;
    if std::env::var_os(run_files::ROOT_ENV).is_some() {
        let root = run_files::iceoryx_root();
        let path = iceoryx2::prelude::Path::new(root.as_os_str().as_encoded_bytes())
            .map_err(|e| anyhow!("{}={}: {e:?}", run_files::ROOT_ENV, root.display()))?;
        config.global.set_root_path(&path);
    }
    Ok(config)
}

/// A node seen in a run's namespace.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeInfo {
    pub name: String,
    pub pid: u32,
    pub alive: bool,
}

/// Lists the nodes of a run (alive and dead).
pub fn list_nodes(run_id: &str) -> Result<Vec<NodeInfo>> {
    nodes_of(&run_config(run_id)?)
}

/// Lists the nodes under any iceoryx2 prefix (another program's, too).
pub fn list_nodes_with_prefix(prefix: &str) -> Result<Vec<NodeInfo>> {
    nodes_of(&prefix_config(prefix)?)
}

fn nodes_of(config: &Config) -> Result<Vec<NodeInfo>> {
    let mut nodes = Vec::new();
    Node::<Ipc>::list(config, |state| {
        let (details, alive) = match &state {
            NodeState::Alive(view) => (view.details().clone(), true),
            NodeState::Dead(view) => (view.details().clone(), false),
            NodeState::Inaccessible(_) | NodeState::Undefined(_) => (None, false),
        };
        if let Some(d) = details {
            nodes.push(NodeInfo {
                name: d.name().as_str().to_string(),
                pid: d.process_id().value() as u32,
                alive,
            });
        }
        CallbackProgression::Continue
    })
    .map_err(cannot_list_nodes)?;
    Ok(nodes)
}

/// The error of a failed node listing. iceoryx2 keeps its node files in one directory
/// for every user, made by whoever ran first and closed to others (mode 750): a
/// second local user is refused, and is told whose it is.
fn cannot_list_nodes(e: impl std::fmt::Debug) -> anyhow::Error {
    let error = format!("{e:?}");
    let dir = run_files::iceoryx_root();
    match std::fs::metadata(&dir) {
        Ok(meta) if error.contains("InsufficientPermissions") => {
            anyhow!("{}", permission_hint(&dir, &meta, &error))
        }
        _ => anyhow!("cannot list iceoryx2 nodes: {error}"),
    }
}

fn permission_hint(dir: &std::path::Path, meta: &std::fs::Metadata, error: &str) -> String {
    use std::os::unix::fs::MetadataExt;
    format!(
        "cannot list iceoryx2 nodes ({error}): {} belongs to uid {} (mode {:o}); run as \
         that user, or remove the directory when none of its runs is live",
        dir.display(),
        meta.uid(),
        meta.mode() & 0o7777
    )
}

/// Whether `pid` is a running process: not gone, and not a zombie whose node iceoryx2
/// may still report alive until its parent reaps it.
pub fn process_running(pid: u32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(stat) => !stat
            .rsplit_once(") ")
            .is_some_and(|(_, rest)| rest.starts_with('Z') || rest.starts_with('X')),
        Err(_) => false,
    }
}

/// Removes what dead (SIGKILLed) nodes of a run left behind; returns how many were removed.
pub fn remove_dead_nodes(run_id: &str) -> Result<usize> {
    let config = run_config(run_id)?;
    let mut dead = Vec::new();
    Node::<Ipc>::list(&config, |state| {
        if let NodeState::Dead(view) = state {
            dead.push(view);
        }
        CallbackProgression::Continue
    })
    .map_err(cannot_list_nodes)?;
    let count = dead.len();
    for view in dead {
        // Another process may be cleaning the same node; that is fine.
        let _ = view.blocking_remove_stale_resources(Duration::from_secs(2));
    }
    Ok(count)
}

/// Every file of a run in `/dev/shm` and the iceoryx2 root (empty once a run has ended
/// cleanly or its leftovers were removed); the files of no other run id.
pub fn run_files(run_id: &str) -> Vec<std::path::PathBuf> {
    run_files::files_of(&local_id(run_id).unwrap_or_else(|_| run_id.to_string()))
}

/// Run ids that have files in `/dev/shm` or the iceoryx2 root (live runs and leftovers).
pub fn runs_with_files() -> Vec<String> {
    run_files::namespaces_with_files()
}

/// Refuses run `run_id` when another user owns its files or the iceoryx2 root.
pub fn check_owned(run_id: &str) -> Result<()> {
    run_files::check_owned(&local_id(run_id)?)
}

/// What `hil clean` did: the runs whose files are all gone now, and the runs that kept
/// some (each path with the reason it stayed).
#[derive(Debug, Default)]
pub struct CleanReport {
    pub cleaned: Vec<String>,
    pub failed: Vec<(String, Vec<(std::path::PathBuf, String)>)>,
}

/// Removes what runs whose processes are all gone left behind (killed runs), down to the
/// node directories of a process killed while it made its node, which iceoryx2 does not
/// recognise as a node. A run with a live process (a live node, or a process with the
/// run id on its command line) is left alone.
pub fn clean_stale_runs(filter: impl Fn(&str) -> bool) -> Result<CleanReport> {
    let mut report = CleanReport::default();
    for id in runs_with_files().into_iter().filter(|id| filter(id)) {
        let live = |id: &str| -> Result<bool> {
            Ok(list_nodes(id)?
                .iter()
                .any(|n| n.alive && process_running(n.pid))
                || process_with_argument(id))
        };
        if live(&id)? {
            continue;
        }
        remove_dead_nodes(&id)?;
        remove_run_files(&id)?;
        let mut failed = if live(&id)? {
            Vec::new()
        } else {
            run_files::remove_all(&id)
        };
        for path in run_files::files_of(&id) {
            if !failed.iter().any(|(p, _)| *p == path) {
                failed.push((path, "still there".to_string()));
            }
        }
        if failed.is_empty() {
            report.cleaned.push(id);
        } else {
            report.failed.push((id, failed));
        }
    }
    Ok(report)
}

/// Whether a running process has namespace `local_id`'s run id as one whole argument of
/// its command line (every process of a run has its run id there; a two-host side's
/// namespace is the run id and its host tag, [`local_id`]).
fn process_with_argument(local_id: &str) -> bool {
    let is_run_id = |arg: &[u8]| {
        let Ok(arg) = std::str::from_utf8(arg) else {
            return false;
        };
        !arg.is_empty()
            && (arg == local_id
                || local_id
                    .strip_prefix(arg)
                    .and_then(|rest| rest.strip_prefix('_'))
                    .is_some_and(|tag| {
                        (1..=8).contains(&tag.len())
                            && tag.bytes().all(|b| b.is_ascii_alphanumeric())
                    }))
    };
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return false;
    };
    entries.flatten().any(|entry| {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<u32>() else {
            return false;
        };
        pid != std::process::id()
            && std::fs::read(entry.path().join("cmdline"))
                .is_ok_and(|cmdline| cmdline.split(|b| *b == 0).any(is_run_id))
            && process_running(pid)
    })
}

/// Once no node of a run is left, removes the run's remaining files in `/dev/shm` (the
/// per-prefix management counter iceoryx2 keeps after every port is gone), and no other
/// run's. Returns the paths removed; does nothing while any node of the run exists.
pub fn remove_run_files(run_id: &str) -> Result<Vec<std::path::PathBuf>> {
    if !list_nodes(run_id)?.is_empty() {
        return Ok(Vec::new());
    }
    let id = local_id(run_id)?;
    let mut removed = Vec::new();
    if let Ok(entries) = std::fs::read_dir(run_files::SHM_DIR) {
        for entry in entries.flatten() {
            if run_files::is_of_run(&entry.file_name().to_string_lossy(), &id)
                && std::fs::remove_file(entry.path()).is_ok()
            {
                removed.push(entry.path());
            }
        }
    }
    Ok(removed)
}

/// State of a peer process as iceoryx2 sees it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PeerState {
    Alive(u32),
    Dead(u32),
    Absent,
}

/// Whether `process`'s node in run `run_id` is alive, dead (killed without cleanup) or
/// absent; this process's own node does not count.
pub fn peer(run_id: &str, process: ipc_types::messages::Process) -> Result<PeerState> {
    let mut state = PeerState::Absent;
    for node in list_nodes(run_id)? {
        if node.name == process.as_str() && node.pid != std::process::id() {
            if node.alive && process_running(node.pid) {
                return Ok(PeerState::Alive(node.pid));
            }
            state = PeerState::Dead(node.pid);
        }
    }
    Ok(state)
}

#[cfg(test)]
mod tests {
    use super::permission_hint;

    #[test]
    fn a_refused_listing_names_the_directory_its_owner_and_mode() {
        let dir = std::env::temp_dir();
        let meta = std::fs::metadata(&dir).unwrap();
        let hint = permission_hint(&dir, &meta, "InsufficientPermissions");
        use std::os::unix::fs::MetadataExt;
        assert!(
            hint.contains(&format!("{} belongs to uid {}", dir.display(), meta.uid())),
            "{hint}"
        );
        assert!(
            hint.contains(&format!("mode {:o}", meta.mode() & 0o7777)),
            "{hint}"
        );
        assert!(hint.contains("InsufficientPermissions"), "{hint}");
    }
}
