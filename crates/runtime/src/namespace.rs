//! A run's iceoryx2 namespace: its config (the run's own file prefix), the nodes in it
//! (alive, or dead and leaving resources behind) and its files in `/dev/shm` and
//! `/tmp/iceoryx2`. What lets a killed run be cleaned up without touching a live one.

use crate::link::Ipc;
use anyhow::{Result, anyhow, bail};
use iceoryx2::node::NodeView;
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
    Ok(id)
}

/// The iceoryx2 config of a run: defaults plus the run's prefix (of its namespace on
/// this side, [`local_id`]). Built from `Config::default()` so no config file is needed
/// (and no warning printed).
pub fn run_config(run_id: &str) -> Result<Config> {
    services::validate_run_id(run_id).map_err(|e| anyhow!(e))?;
    let id = local_id(run_id)?;
    let mut config = Config::default();
    config.global.prefix = FileName::new(services::run_prefix(&id).as_bytes())
        .map_err(|e| anyhow!("run id `{run_id}` does not make a valid file prefix: {e:?}"))?;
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
    let config = run_config(run_id)?;
    let mut nodes = Vec::new();
    Node::<Ipc>::list(&config, |state| {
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
    let dir = std::path::Path::new("/tmp/iceoryx2");
    match std::fs::metadata(dir) {
        Ok(meta) if error.contains("InsufficientPermissions") => {
            anyhow!("{}", permission_hint(dir, &meta, &error))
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

/// Every file of a run in `/dev/shm` and `/tmp/iceoryx2` (empty once a run has ended
/// cleanly or its leftovers were removed).
pub fn run_files(run_id: &str) -> Vec<std::path::PathBuf> {
    fn collect(dir: &std::path::Path, prefix: &str, found: &mut Vec<std::path::PathBuf>) {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        for entry in entries.flatten() {
            let path = entry.path();
            if path.is_dir() {
                collect(&path, prefix, found);
            } else if entry.file_name().to_string_lossy().starts_with(prefix) {
                found.push(path);
            }
        }
    }
    let prefix = services::run_prefix(&local_id(run_id).unwrap_or_else(|_| run_id.to_string()));
    let mut found = Vec::new();
    for dir in ["/dev/shm", "/tmp/iceoryx2"] {
        collect(std::path::Path::new(dir), &prefix, &mut found);
    }
    found
}

/// The run id in the name of one of a run's files: `hil_<id>_<40-hex hash>_...` for
/// service and management files, `hil_<id>_<node id>.<suffix>` for node files.
fn run_id_of_file(name: &str) -> Option<&str> {
    let rest = name.strip_prefix("hil_")?;
    for (i, _) in rest.match_indices('_') {
        let tail = &rest.as_bytes()[i + 1..];
        if tail.len() > 40 && tail[40] == b'_' && tail[..40].iter().all(u8::is_ascii_hexdigit) {
            return Some(&rest[..i]);
        }
    }
    // Node files: the last `_` followed by decimal digits up to a `.`.
    rest.match_indices('_').rev().find_map(|(i, _)| {
        let digits = rest[i + 1..].split('.').next()?;
        (!digits.is_empty() && digits.bytes().all(|b| b.is_ascii_digit())).then(|| &rest[..i])
    })
}

/// Run ids that have files in `/dev/shm` or `/tmp/iceoryx2` (live runs and leftovers).
pub fn runs_with_files() -> Vec<String> {
    let mut ids = std::collections::BTreeSet::new();
    for dir in ["/dev/shm", "/tmp/iceoryx2/nodes", "/tmp/iceoryx2/services"] {
        for entry in std::fs::read_dir(dir).into_iter().flatten().flatten() {
            let name = entry.file_name().to_string_lossy().into_owned();
            if let Some(id) = run_id_of_file(&name)
                && services::validate_run_id(id).is_ok()
            {
                ids.insert(id.to_string());
            }
        }
    }
    ids.into_iter().collect()
}

/// Removes what runs whose processes are all gone left behind (killed runs). Runs with
/// a live process are left alone. Returns the run ids cleaned.
pub fn clean_stale_runs(filter: impl Fn(&str) -> bool) -> Result<Vec<String>> {
    let mut cleaned = Vec::new();
    for id in runs_with_files().into_iter().filter(|id| filter(id)) {
        if list_nodes(&id)?
            .iter()
            .any(|n| n.alive && process_running(n.pid))
        {
            continue;
        }
        remove_dead_nodes(&id)?;
        remove_run_files(&id)?;
        cleaned.push(id);
    }
    Ok(cleaned)
}

/// Once no node of a run is left, removes the run's remaining files in `/dev/shm` (the
/// per-prefix management counter iceoryx2 keeps after every port is gone). Returns the
/// paths removed; does nothing while any node of the run exists.
pub fn remove_run_files(run_id: &str) -> Result<Vec<std::path::PathBuf>> {
    if !list_nodes(run_id)?.is_empty() {
        return Ok(Vec::new());
    }
    let prefix = services::run_prefix(&local_id(run_id)?);
    let mut removed = Vec::new();
    if let Ok(entries) = std::fs::read_dir("/dev/shm") {
        for entry in entries.flatten() {
            if entry.file_name().to_string_lossy().starts_with(&prefix)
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
    use super::{permission_hint, run_id_of_file};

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

    #[test]
    fn run_ids_are_read_from_every_kind_of_file_name() {
        let hash = "9204dd183d1c4d8e1ff592a30766ffa6765aa8b5";
        assert_eq!(
            run_id_of_file(&format!("hil_r-1_{hash}_node.0_10_0.global_mgmt")),
            Some("r-1")
        );
        assert_eq!(
            run_id_of_file(&format!("hil_a_b_{hash}_1584565315.data")),
            Some("a_b")
        );
        assert_eq!(
            run_id_of_file("hil_t-x-1-2_7526675645277290117417356233367.node_monitor"),
            Some("t-x-1-2")
        );
        assert_eq!(run_id_of_file("iox2_something"), None);
        assert_eq!(run_id_of_file("hil_nodigits_abc.node"), None);
    }
}
