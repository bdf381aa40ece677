//! What the two sides of a two-host run agree on without linking zenoh: the bridge's
//! command line (the supervisor builds it, the `hil-bridge` binary parses it), the
//! zenoh key expressions of a run, and the bridge's report, which the plant side's
//! summary reads its network share from. The bridge itself is its own workspace
//! (`crates/bridge`), so that no core process links zenoh.

use crate::cli::RunArgs;
use crate::timing::LatencyUs;
use anyhow::Result;
use clap::{Args, Parser, ValueEnum};
use ipc_types::messages::EventRecord;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The bridge's binary, built beside `hil` when a two-host run first asks for it.
pub const BRIDGE_BINARY: &str = "hil-bridge";

/// Which host of a two-host run this is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Role {
    /// The robot's host: plant, monitor and bridge.
    Plant,
    /// The controller's host: controller and bridge.
    Controller,
}

impl Role {
    pub fn as_str(self) -> &'static str {
        match self {
            Role::Plant => "plant",
            Role::Controller => "controller",
        }
    }

    pub fn peer(self) -> Role {
        match self {
            Role::Plant => Role::Controller,
            Role::Controller => Role::Plant,
        }
    }
}

/// A zenoh endpoint as the user gives it: `tcp/ADDR:PORT` or `udp/ADDR:PORT`.
pub fn check_endpoint(endpoint: &str) -> Result<(), String> {
    let Some((proto, address)) = endpoint.split_once('/') else {
        return Err(format!(
            "endpoint `{endpoint}` must be tcp/ADDR:PORT or udp/ADDR:PORT"
        ));
    };
    if proto != "tcp" && proto != "udp" {
        return Err(format!(
            "endpoint `{endpoint}`: protocol `{proto}` is not tcp or udp"
        ));
    }
    let Some((host, port)) = address.rsplit_once(':') else {
        return Err(format!("endpoint `{endpoint}` has no :PORT"));
    };
    if host.is_empty() || port.parse::<u16>().is_err() {
        return Err(format!(
            "endpoint `{endpoint}`: `{host}:{port}` is not ADDR:PORT"
        ));
    }
    Ok(())
}

/// The port of an endpoint (what the firewall must let through).
pub fn endpoint_port(endpoint: &str) -> Option<u16> {
    endpoint.rsplit_once(':')?.1.parse().ok()
}

/// Where the bridge meets its peer, and how it judges the link.
#[derive(Debug, Clone, PartialEq, Args, Serialize)]
pub struct LinkArgs {
    /// Two hosts: listen for the other host's bridge, e.g. tcp/0.0.0.0:7447 (the
    /// plant's host, usually).
    #[arg(long)]
    pub listen: Option<String>,
    /// Two hosts: connect to the other host's bridge, e.g. tcp/192.0.2.1:7447 (the
    /// controller's host, usually).
    #[arg(long)]
    pub connect: Option<String>,
    /// Two hosts: seconds to wait for the other host's bridge (and its controller) at
    /// start-up.
    #[arg(long, default_value_t = 60.0)]
    pub peer_timeout: f64,
    /// Two hosts: seconds without any frame from the peer's bridge after which the
    /// link is reported lost (a partition, or the peer gone).
    #[arg(long, default_value_t = 0.05)]
    pub peer_silence: f64,
    /// Two hosts: milliseconds between heartbeats to the peer (the link is heard even
    /// when idle).
    #[arg(long, default_value_t = 5)]
    pub heartbeat_ms: u64,
}

impl LinkArgs {
    /// The link's timing as the user gave it, refused in one line when it cannot be
    /// a duration (negative, zero or not a number).
    pub fn check(&self) -> Result<(), String> {
        for (flag, seconds) in [
            ("--peer-timeout", self.peer_timeout),
            ("--peer-silence", self.peer_silence),
        ] {
            if !(seconds.is_finite() && seconds > 0.0 && seconds < 1e9) {
                return Err(format!(
                    "{flag} {seconds}: give a positive number of seconds"
                ));
            }
        }
        if self.heartbeat_ms == 0 {
            return Err("--heartbeat-ms 0: give at least 1 ms".into());
        }
        Ok(())
    }
}

/// The bridge of one host of a two-host run.
#[derive(Debug, Clone, PartialEq, Parser, Serialize)]
#[command(name = "hil-bridge", version, about)]
pub struct BridgeArgs {
    #[command(flatten)]
    pub run: RunArgs,
    /// Which host this bridge runs on.
    #[arg(long, value_enum)]
    pub role: Role,
    #[command(flatten)]
    pub link: LinkArgs,
    /// Pin the bridge to this CPU.
    #[arg(long)]
    pub cpu: Option<usize>,
    /// Emulated wire delay on frames this bridge sends, `T:DUR:DELAY` in run time
    /// (repeatable): for kernels without `sch_netem`; the departure stamp is taken
    /// before the delay, so it counts in the network share.
    #[arg(long)]
    pub emulate_delay: Vec<String>,
}

/// `hil/<run-id>/<topic>`: every key of a run carries its id.
pub fn key(run_id: &str, topic: &str) -> String {
    ipc_types::services::service_name(run_id, topic)
}

/// `bridge_<role>.json`: one bridge's account of the run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BridgeReport {
    pub role: Role,
    /// The endpoint it listened on or connected to.
    pub endpoint: String,
    /// Frames sent to the peer and received from it, per kind.
    pub sent: FrameCounts,
    pub received: FrameCounts,
    /// Frames that could not be sent (zenoh refused them) or decoded.
    pub send_errors: u64,
    pub decode_errors: u64,
    /// The network's share of the loop (plant side only).
    pub network: Option<NetworkShare>,
    /// Link lost and restored, as the bridge saw it.
    pub events: Vec<EventRecord>,
    pub cpu_share: f64,
    pub wall_s: f64,
}

/// Frames of each kind.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct FrameCounts {
    pub state: u64,
    pub torque: u64,
    pub telemetry: u64,
    pub events: u64,
    pub control: u64,
    pub heartbeat: u64,
}

/// The network's share of the control loop, measured on the plant's host without
/// comparing the two hosts' clocks: per cycle, the time from the state leaving the
/// plant-side bridge to its torque arriving back there (`bridge_round_trip_us`), minus
/// the time the controller's host held it, from the state's arrival at the
/// controller-side bridge to the torque's departure from it, on that host's clock
/// (`controller_host_us`). What remains (`network_us`) is the wire, both ways.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NetworkShare {
    /// Cycles whose torque came back through the bridge with both measurements.
    pub cycles: u64,
    pub bridge_round_trip_us: LatencyUs,
    pub controller_host_us: LatencyUs,
    pub network_us: LatencyUs,
    /// Median network time over the median loop latency (state sent by the plant ->
    /// torque at the plant), when the plant's latency is known.
    pub share_of_latency_p50: Option<f64>,
}

impl BridgeReport {
    pub fn file(role: Role) -> String {
        format!("bridge_{}.json", role.as_str())
    }

    pub fn path(dir: &Path, role: Role) -> PathBuf {
        dir.join(Self::file(role))
    }

    pub fn read(dir: &Path, role: Role) -> Result<BridgeReport> {
        crate::reports::read_json(&Self::path(dir, role))
    }

    pub fn write(&self, dir: &Path) -> Result<()> {
        crate::reports::write_json(&Self::path(dir, self.role), self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endpoints_are_checked() {
        assert!(check_endpoint("tcp/10.0.0.1:7447").is_ok());
        assert!(check_endpoint("udp/[::1]:7447").is_ok());
        assert_eq!(endpoint_port("tcp/[::1]:7447"), Some(7447));
        for (bad, needle) in [
            ("10.0.0.1:7447", "must be"),
            ("quic/1.2.3.4:1", "not tcp or udp"),
            ("tcp/1.2.3.4", "no :PORT"),
            ("tcp/1.2.3.4:http", "not ADDR:PORT"),
            ("tcp/:7447", "not ADDR:PORT"),
        ] {
            let err = check_endpoint(bad).unwrap_err();
            assert!(err.contains(needle), "{bad}: {err}");
        }
    }

    #[test]
    fn the_bridge_command_line_survives_the_supervisor() {
        let args = BridgeArgs {
            run: RunArgs {
                scenario: "s.toml".into(),
                run_id: "r".into(),
                mode: crate::mode::Mode::Realtime,
                startup_timeout: 10.0,
                out: Some("/tmp/o".into()),
            },
            role: Role::Controller,
            link: LinkArgs {
                listen: None,
                connect: Some("tcp/127.0.0.1:7447".into()),
                peer_timeout: 3.0,
                peer_silence: 0.05,
                heartbeat_ms: 5,
            },
            cpu: Some(1),
            emulate_delay: vec!["1:0.5:300us".into()],
        };
        let argv = crate::cli::to_argv(&args);
        assert_eq!(
            BridgeArgs::try_parse_from(std::iter::once("hil-bridge".to_string()).chain(argv))
                .unwrap(),
            args
        );
    }
}
