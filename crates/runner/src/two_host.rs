//! One host's side of a two-host run: which processes this host starts (the plant's
//! host: monitor, bridge, plant; the controller's host: bridge, controller), the
//! network faults the plant's host injects, and the network's share of the latency in
//! its summary, from the plant-side bridge's report.

use crate::netfaults::{InjectedNetFault, NetFault, NetShaper};
use anyhow::{Context, Result};
use ipc_types::messages::Process;
use runtime::clock::now_ns;
use runtime::two_host::{BridgeArgs, BridgeReport, Role};
use std::path::Path;

/// The part of a run's plan that makes it one side of a two-host run.
#[derive(Debug, Clone)]
pub struct Side {
    pub role: Role,
    pub bridge: BridgeArgs,
    /// Network faults (plant's host only) and how they are carried out.
    pub net_faults: Vec<NetFault>,
    /// The interface `tc netem` delays (the one towards the controller's host).
    pub net_dev: Option<String>,
    /// The kernel has `sch_netem`; without it delays are emulated by the bridge.
    pub netem: bool,
}

/// The processes this host starts after the monitor, in order: each waits for the
/// previous one's hello. The bridge comes before the process it stands in for the
/// other host's side of.
pub fn start_order(role: Option<Role>) -> &'static [Process] {
    match role {
        None => &[Process::Controller, Process::Plant],
        Some(Role::Plant) => &[Process::Bridge, Process::Plant],
        Some(Role::Controller) => &[Process::Bridge, Process::Controller],
    }
}

/// The network faults of a run, begun and ended at their run times. Dropping it ends
/// whatever is still in force (the kernel's rules outlive no run).
pub struct NetSchedule {
    /// (fault, its index in the outcome once begun)
    pending: Vec<(NetFault, Option<usize>)>,
    shaper: Option<NetShaper>,
}

impl NetSchedule {
    pub fn new(side: Option<&Side>) -> Result<NetSchedule> {
        let Some(side) = side.filter(|s| !s.net_faults.is_empty()) else {
            return Ok(NetSchedule {
                pending: Vec::new(),
                shaper: None,
            });
        };
        let endpoint = side
            .bridge
            .link
            .listen
            .as_deref()
            .or(side.bridge.link.connect.as_deref())
            .context("a bridge needs an endpoint")?;
        Ok(NetSchedule {
            pending: side.net_faults.iter().map(|f| (*f, None)).collect(),
            shaper: Some(NetShaper::new(
                &side.bridge.run.run_id,
                endpoint,
                side.net_dev.clone(),
                side.netem,
            )?),
        })
    }

    /// Begins and ends the faults due at `run_time_s`.
    pub fn step(
        &mut self,
        run_time_s: f64,
        injected: &mut Vec<InjectedNetFault>,
        echo: bool,
    ) -> Result<()> {
        let Some(shaper) = self.shaper.as_mut() else {
            return Ok(());
        };
        for (fault, begun) in self.pending.iter_mut() {
            match begun {
                None if run_time_s >= fault.at_s => {
                    let index = injected.len();
                    let stamp_ns = now_ns();
                    let mechanism = shaper.begin(index, fault)?;
                    if echo {
                        eprintln!(
                            "hil: network fault {} at {run_time_s:.3} s ({mechanism})",
                            fault.action_name()
                        );
                    }
                    injected.push(InjectedNetFault {
                        fault: *fault,
                        mechanism,
                        stamp_ns,
                        ended_ns: None,
                        dropped_in: None,
                        dropped_out: None,
                    });
                    *begun = Some(index);
                }
                Some(index)
                    if injected[*index].ended_ns.is_none()
                        && run_time_s >= fault.at_s + fault.duration_s =>
                {
                    let (dropped_in, dropped_out) = shaper.end(*index, fault);
                    let record = &mut injected[*index];
                    record.ended_ns = Some(now_ns());
                    record.dropped_in = dropped_in;
                    record.dropped_out = dropped_out;
                    if echo {
                        eprintln!(
                            "hil: network fault {} ended at {run_time_s:.3} s",
                            fault.action_name()
                        );
                    }
                }
                _ => {}
            }
        }
        Ok(())
    }
}

/// Puts the network's share of the latency (from the plant-side bridge's report) into
/// the plant's host's `summary.json`, against the plant's own median latency.
pub fn merge_network_share(out: &Path) -> Result<()> {
    let Ok(report) = BridgeReport::read(out, Role::Plant) else {
        return Ok(());
    };
    let Some(mut network) = report.network else {
        return Ok(());
    };
    let path = out.join("summary.json");
    let Ok(mut summary) = monitor::Summary::read_json(&path) else {
        return Ok(());
    };
    let loop_p50 = summary
        .timing
        .as_ref()
        .and_then(|t| t.latency_us)
        .map(|l| l.p50);
    network.share_of_latency_p50 = loop_p50
        .filter(|p| *p > 0.0)
        .map(|p| network.network_us.p50 / p);
    summary.network = Some(network);
    summary.write_json(&path)?;
    Ok(())
}

/// Checks a two-host experiment before anything starts: a role needs its endpoint,
/// network faults need the plant's host (and root, and the kernel's tools).
pub fn check_spec(e: &crate::experiment::Experiment) -> Result<()> {
    let Some(spec) = &e.two_host else {
        if !e.net_faults.is_empty() {
            anyhow::bail!(
                "network faults need a two-host run: --role plant --listen tcp/ADDR:PORT"
            );
        }
        return Ok(());
    };
    if e.mode == crate::experiment::RunMode::Offline {
        anyhow::bail!("--role needs two processes on two hosts: not --mode offline");
    }
    let endpoint = match (&spec.link.listen, &spec.link.connect) {
        (Some(e), None) | (None, Some(e)) => e,
        (Some(_), Some(_)) => anyhow::bail!("give --listen or --connect, not both"),
        (None, None) => anyhow::bail!(
            "--role {} needs --listen tcp/ADDR:PORT (or --connect)",
            spec.role.as_str()
        ),
    };
    runtime::two_host::check_endpoint(endpoint).map_err(anyhow::Error::msg)?;
    spec.link.check().map_err(anyhow::Error::msg)?;
    if e.mode == crate::experiment::RunMode::Lockstep && endpoint.starts_with("udp/") {
        anyhow::bail!("lockstep needs lossless delivery: use a tcp/ endpoint, not udp/");
    }
    if !e.net_faults.is_empty() && spec.role != Role::Plant {
        anyhow::bail!("network faults are injected on the plant's host (--role plant)");
    }
    if spec.role == Role::Controller && e.faults.iter().any(|f| f.process != Process::Controller) {
        anyhow::bail!("the controller's host can only inject faults on its controller");
    }
    if spec.role == Role::Plant && e.faults.iter().any(|f| f.process == Process::Controller) {
        anyhow::bail!(
            "the controller runs on the other host: inject its faults there (--role controller)"
        );
    }
    let netem = crate::netfaults::kernel_has_netem();
    let dev = net_dev(spec);
    crate::netfaults::check_tools(&e.net_faults, dev.as_deref(), netem)?;
    let bridge = bin_dir_of_hil()?.join(runtime::two_host::BRIDGE_BINARY);
    if !bridge.exists() {
        anyhow::bail!(
            "{} is not built: ./launch.sh builds it for --role runs (cargo build --release --manifest-path crates/bridge/Cargo.toml --target-dir target)",
            bridge.display()
        );
    }
    Ok(())
}

/// The run id both hosts use when none is given: `two-host-<port>`.
pub fn default_run_id(spec: &crate::experiment::TwoHostSpec) -> Option<String> {
    let endpoint = spec
        .link
        .listen
        .as_deref()
        .or(spec.link.connect.as_deref())?;
    runtime::two_host::endpoint_port(endpoint).map(|port| format!("two-host-{port}"))
}

fn bin_dir_of_hil() -> Result<std::path::PathBuf> {
    crate::experiment::bin_dir()
}

/// The interface delayed by `netdelay`: given, or the one holding the listen address.
fn net_dev(spec: &crate::experiment::TwoHostSpec) -> Option<String> {
    spec.net_dev.clone().or_else(|| {
        let endpoint = spec.link.listen.as_ref()?;
        let (_, address) = endpoint.split_once('/')?;
        let (host, _) = address.rsplit_once(':')?;
        crate::netfaults::interface_of(host)
    })
}

/// The bridge's part of the plan, if the experiment is one side of a two-host run.
pub fn side(e: &crate::experiment::Experiment, run: &runtime::cli::RunArgs) -> Option<Side> {
    let spec = e.two_host.as_ref()?;
    let netem = e.net_faults.is_empty() || crate::netfaults::kernel_has_netem();
    // Without netem the plant-side bridge holds what it sends in each delay window.
    let emulate_delay = if netem {
        Vec::new()
    } else {
        e.net_faults
            .iter()
            .filter_map(|f| match f.action {
                crate::netfaults::NetAction::Delay { delay_ns } => {
                    Some(format!("{}:{}:{delay_ns}ns", f.at_s, f.duration_s))
                }
                _ => None,
            })
            .collect()
    };
    Some(Side {
        role: spec.role,
        bridge: BridgeArgs {
            run: run.clone(),
            role: spec.role,
            link: spec.link.clone(),
            cpu: None,
            emulate_delay,
        },
        net_faults: e.net_faults.clone(),
        net_dev: net_dev(spec),
        netem,
    })
}
