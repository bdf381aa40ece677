//! Why a peer did not come up, for the line that says so: whether it joined the run's
//! namespace without its hello arriving, whether the run's services appeared under
//! another iceoryx2 prefix since the run started (a foreign controller with the wrong
//! prefix or run id), or whether nothing at all was seen.
//!
//! iceoryx2 keeps a service's static config in `<root>/services/<prefix><hash>.service`,
//! a TOML file holding the service's name; the framework's services are named
//! `hil/<run-id>/<topic>` (`ipc_types::services`).

use crate::namespace::{self, NodeInfo};
use crate::run_files::iceoryx_root;
use std::time::SystemTime;

/// The nodes of the framework's own processes; any other node in a run is a peer's.
const OWN_NODES: [&str; 4] = ["supervisor", "plant", "monitor", "bridge"];

/// One sentence on what was seen of a peer that did not come up in run `run_id`, which
/// started at `since`.
pub fn startup_clue(run_id: &str, since: SystemTime) -> String {
    let Ok(local) = namespace::local_id(run_id) else {
        return String::new();
    };
    let prefix = ipc_types::services::run_prefix(&local);
    let joined: Vec<NodeInfo> = namespace::list_nodes(run_id)
        .unwrap_or_default()
        .into_iter()
        .filter(|n| n.alive && !OWN_NODES.contains(&n.name.as_str()))
        .collect();
    if let Some(node) = joined.first() {
        return format!(
            "node `{}` (pid {}) joined the run, but no hello from it arrived on its announce \
             service (docs/CONTRACT.md, \"A controller's life\")",
            node.name, node.pid
        );
    }
    if let Some(stray) = services_elsewhere(&prefix, since).first() {
        return format!(
            "no hello arrived under this run's prefix `{prefix}`, but since the run started \
             `{}` appeared under the prefix `{}`: a controller must use the prefix \
             `{prefix}` and the service names `hil/{local}/...` (HIL_RUN_ID, docs/CONTRACT.md)",
            stray.service, stray.prefix
        );
    }
    format!(
        "no hello arrived, no node joined the run (prefix `{prefix}`) and no service named \
         like a run's appeared under another prefix"
    )
}

/// A service named like a run's, in a namespace that is no run's.
#[derive(Debug, Clone, PartialEq, Eq)]
struct StrayService {
    prefix: String,
    service: String,
}

/// Services named `hil/<any id>/...` made since `since` under prefixes other than
/// `prefix`, in namespaces with no live supervisor of this framework (which another
/// run would have).
fn services_elsewhere(prefix: &str, since: SystemTime) -> Vec<StrayService> {
    let dir = iceoryx_root().join("services");
    let mut found = Vec::new();
    for entry in std::fs::read_dir(&dir).into_iter().flatten().flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        let recent = entry
            .metadata()
            .and_then(|m| m.modified())
            .is_ok_and(|m| m >= since);
        let Some(other) = prefix_of_service_file(&name) else {
            continue;
        };
        if other == prefix || !recent {
            continue;
        }
        let Some(service) = std::fs::read_to_string(entry.path())
            .ok()
            .and_then(|text| service_name(&text))
        else {
            continue;
        };
        if service.starts_with("hil/") && !has_supervisor(other) {
            found.push(StrayService {
                prefix: other.to_string(),
                service,
            });
        }
    }
    found.sort_by(|a, b| a.service.cmp(&b.service));
    found
}

/// The prefix of a static service file's name, `<prefix><40 hex>.service`.
fn prefix_of_service_file(name: &str) -> Option<&str> {
    let rest = name.strip_suffix(".service")?;
    let split = rest.len().checked_sub(40)?;
    let (prefix, hash) = rest.split_at_checked(split)?;
    hash.bytes()
        .all(|b| b.is_ascii_hexdigit())
        .then_some(prefix)
}

/// The `service_name = "..."` of a static service file.
fn service_name(text: &str) -> Option<String> {
    text.lines().find_map(|line| {
        let value = line.strip_prefix("service_name")?.trim_start();
        let value = value.strip_prefix('=')?.trim();
        Some(value.strip_prefix('"')?.strip_suffix('"')?.to_string())
    })
}

/// Whether a live supervisor of this framework has a node under `prefix`.
fn has_supervisor(prefix: &str) -> bool {
    namespace::list_nodes_with_prefix(prefix)
        .is_ok_and(|nodes| nodes.iter().any(|n| n.alive && n.name == "supervisor"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_static_service_file_gives_its_prefix_and_service_name() {
        let hash = "35ab5a8a3d6e1a6b10267d2a15d7807a9f6e2b22";
        assert_eq!(
            prefix_of_service_file(&format!("iox2_{hash}.service")),
            Some("iox2_")
        );
        assert_eq!(prefix_of_service_file(&format!("{hash}.service")), Some(""));
        assert_eq!(
            prefix_of_service_file(&format!("iox2_{hash}.dynamic")),
            None
        );
        assert_eq!(prefix_of_service_file("iox2_35ab.service"), None);
        let text = "service_hash = \"093e\"\nservice_name = \"hil/wrongid/events\"\n";
        assert_eq!(service_name(text).as_deref(), Some("hil/wrongid/events"));
        assert_eq!(service_name("attributes = []\n"), None);
    }
}
