//! Faults of the network between the two hosts of a two-host run, carried out with the
//! kernel's own tools on the plant's host (root only):
//!
//! - `partition@T:DUR`: nftables drops every packet of the bridge's port, both ways
//!   (arriving at the input hook, leaving at the interface's egress hook);
//! - `netloss@T:DUR:PCT`: nftables drops that share of them at random (`numgen`), both
//!   ways, and counts what it dropped;
//! - `netdelay@T:DUR:DELAY`: `tc netem` delays everything the interface sends. A kernel
//!   built without `sch_netem` cannot; the plant-side bridge then holds every frame it
//!   sends in the window for `DELAY` after its departure stamp (told so at its start),
//!   and the report says which mechanism acted.
//!
//! Each fault has its own nftables table (`hil_<run>_<n>`) or the interface's root
//! qdisc, removed when the fault ends and, whatever happens, when the run does.

use crate::fault_report::{Answer, first_answer};
use anyhow::{Context, Result, bail};
use ipc_types::messages::{EventKind, EventRecord, Process};
use monitor::faults::{InjectedFaultReport, InjectionReport, NetworkFaultDetail};
use serde::Serialize;
use std::process::Command;

/// What happens to the link.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "action")]
pub enum NetAction {
    /// Nothing crosses.
    Partition,
    /// Every packet the plant's host sends is `delay_ns` late.
    Delay { delay_ns: u64 },
    /// This share of the packets (0-100) is lost, both ways.
    Loss { percent: f64 },
}

/// One scheduled network fault.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct NetFault {
    #[serde(flatten)]
    pub action: NetAction,
    /// Run time of its start (s since cycle 0) and how long it lasts.
    pub at_s: f64,
    pub duration_s: f64,
}

/// `1.5`, `1.5s`, `200ms`, `300us`: seconds.
fn seconds(text: &str, what: &str, spec: &str) -> Result<f64, String> {
    let (number, scale) = if let Some(n) = text.strip_suffix("us") {
        (n, 1e-6)
    } else if let Some(n) = text.strip_suffix("ms") {
        (n, 1e-3)
    } else {
        (text.strip_suffix('s').unwrap_or(text), 1.0)
    };
    match number.parse::<f64>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(v * scale),
        _ => Err(format!("fault `{spec}`: {what} `{text}` is not a time")),
    }
}

impl NetFault {
    /// Whether `spec` names a network fault (the rest are process faults).
    pub fn is_network(spec: &str) -> bool {
        ["partition@", "netdelay@", "netloss@"]
            .iter()
            .any(|p| spec.starts_with(p))
    }

    pub fn action_name(&self) -> &'static str {
        match self.action {
            NetAction::Partition => "partition",
            NetAction::Delay { .. } => "netdelay",
            NetAction::Loss { .. } => "netloss",
        }
    }

    /// Rejects faults that end beyond the run.
    pub fn check_within(&self, duration_s: f64) -> Result<(), String> {
        let end = self.at_s + self.duration_s;
        if end >= duration_s {
            return Err(format!(
                "fault {} at {} s ends at {end} s, beyond the run's duration of {duration_s} s",
                self.action_name(),
                self.at_s
            ));
        }
        Ok(())
    }
}

impl std::str::FromStr for NetFault {
    type Err = String;

    fn from_str(spec: &str) -> Result<NetFault, String> {
        let usage = "expected partition@T:DUR, netdelay@T:DUR:DELAY or netloss@T:DUR:PCT";
        let (kind, rest) = spec
            .split_once('@')
            .ok_or_else(|| format!("fault `{spec}`: {usage}"))?;
        let parts: Vec<&str> = rest.split(':').collect();
        let (at, duration, extra) = match (kind, parts.as_slice()) {
            ("partition", [at, duration]) => (at, duration, None),
            ("netdelay" | "netloss", [at, duration, extra]) => (at, duration, Some(*extra)),
            _ => return Err(format!("fault `{spec}`: {usage}")),
        };
        let at_s = seconds(at, "time", spec)?;
        let duration_s = seconds(duration, "duration", spec)?;
        if duration_s <= 0.0 {
            return Err(format!("fault `{spec}`: the duration must be positive"));
        }
        let action = match (kind, extra) {
            ("netdelay", Some(delay)) => {
                let delay_ns = (seconds(delay, "delay", spec)? * 1e9).round() as u64;
                if delay_ns == 0 || delay_ns > 10_000_000_000 {
                    return Err(format!(
                        "fault `{spec}`: the delay must be above 0 and at most 10 s"
                    ));
                }
                NetAction::Delay { delay_ns }
            }
            ("netloss", Some(pct)) => {
                let percent = pct
                    .strip_suffix('%')
                    .unwrap_or(pct)
                    .parse::<f64>()
                    .ok()
                    .filter(|p| *p > 0.0 && *p <= 100.0)
                    .ok_or_else(|| {
                        format!("fault `{spec}`: loss `{pct}` is not a percentage in (0, 100]")
                    })?;
                NetAction::Loss { percent }
            }
            _ => NetAction::Partition,
        };
        Ok(NetFault {
            action,
            at_s,
            duration_s,
        })
    }
}

/// A network fault as it was carried out.
#[derive(Debug, Clone, Serialize)]
pub struct InjectedNetFault {
    #[serde(flatten)]
    pub fault: NetFault,
    /// `nftables`, `netem` or `emulated in the bridge`.
    pub mechanism: &'static str,
    /// `CLOCK_MONOTONIC` ns when it began and ended.
    pub stamp_ns: u64,
    pub ended_ns: Option<u64>,
    /// Packets nftables dropped, into and out of the plant's host (partition, loss).
    pub dropped_in: Option<u64>,
    pub dropped_out: Option<u64>,
}

fn run_tool(program: &str, args: &[&str]) -> Result<String> {
    let out = Command::new(program)
        .args(args)
        .output()
        .with_context(|| format!("cannot run {program} (is it installed?)"))?;
    if !out.status.success() {
        bail!(
            "{program} {} failed: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
}

/// Whether this kernel has `sch_netem` (built in or as a module).
pub fn kernel_has_netem() -> bool {
    let built = Command::new("sh")
        .args([
            "-c",
            "zcat /proc/config.gz 2>/dev/null | grep -Eq '^CONFIG_NET_SCH_NETEM=(y|m)'",
        ])
        .status()
        .is_ok_and(|s| s.success());
    built
        || std::path::Path::new("/sys/module/sch_netem").exists()
        || Command::new("modprobe")
            .args(["-n", "-q", "sch_netem"])
            .status()
            .is_ok_and(|s| s.success())
}

/// The interface that holds `address` (the one a listening bridge's peer reaches).
pub fn interface_of(address: &str) -> Option<String> {
    let address = address.trim_start_matches('[').trim_end_matches(']');
    let out = run_tool("ip", &["-o", "addr", "show"]).ok()?;
    out.lines().find_map(|line| {
        let fields: Vec<&str> = line.split_whitespace().collect();
        let inet = fields.iter().position(|f| *f == "inet" || *f == "inet6")?;
        let holds = fields.get(inet + 1)?.split('/').next()? == address;
        holds.then(|| {
            fields
                .get(1)?
                .trim_end_matches(':')
                .split('@')
                .next()
                .map(str::to_string)
        })?
    })
}

/// Checks, before anything starts, that the faults can be carried out here.
pub fn check_tools(faults: &[NetFault], dev: Option<&str>, netem: bool) -> Result<()> {
    if faults.is_empty() {
        return Ok(());
    }
    // SAFETY: geteuid(2) cannot fail.
    if unsafe { libc::geteuid() } != 0 {
        bail!(
            "network faults need root: they change the kernel's packet filter (nftables) and queueing (tc netem)"
        );
    }
    let filters = faults
        .iter()
        .any(|f| !matches!(f.action, NetAction::Delay { .. }));
    if filters && run_tool("nft", &["--version"]).is_err() {
        bail!("partition and netloss faults need nftables (`nft`; apt-get install nftables)");
    }
    let delays = faults
        .iter()
        .any(|f| matches!(f.action, NetAction::Delay { .. }));
    if delays && netem && dev.is_none() {
        bail!(
            "netdelay needs the interface to delay: give --net-dev IFACE (the one towards the controller's host)"
        );
    }
    Ok(())
}

/// Carries out network faults and undoes them, at their end or when dropped.
pub struct NetShaper {
    table_prefix: String,
    protocol: &'static str,
    port: u16,
    dev: Option<String>,
    netem: bool,
    tables: Vec<String>,
    qdisc: bool,
}

impl NetShaper {
    pub fn new(run_id: &str, endpoint: &str, dev: Option<String>, netem: bool) -> Result<Self> {
        let protocol = if endpoint.starts_with("udp/") {
            "udp"
        } else {
            "tcp"
        };
        let port = runtime::two_host::endpoint_port(endpoint)
            .with_context(|| format!("endpoint `{endpoint}` has no port"))?;
        Ok(NetShaper {
            table_prefix: format!("hil_{}", run_id.replace('-', "_")),
            protocol,
            port,
            dev,
            netem,
            tables: Vec::new(),
            qdisc: false,
        })
    }

    fn table(&self, index: usize) -> String {
        format!("{}_{index}", self.table_prefix)
    }

    /// Begins fault number `index`; returns the mechanism.
    pub fn begin(&mut self, index: usize, fault: &NetFault) -> Result<&'static str> {
        match fault.action {
            NetAction::Partition | NetAction::Loss { .. } => {
                let table = self.table(index);
                let verdict = match fault.action {
                    NetAction::Loss { percent } => format!(
                        "numgen random mod 10000 < {} counter drop",
                        (percent * 100.0).round() as u64
                    ),
                    _ => "counter drop".to_string(),
                };
                // What arrives is dropped at the input hook. What leaves is dropped at the
                // interface's egress hook, as a wire would lose it: a packet dropped at
                // the output hook fails its send() with EPERM instead, which zenoh takes
                // for a broken link (a UDP session then closes). Without a known
                // interface the output hook is the fallback (fine for TCP, which
                // retransmits silently).
                let out_hook = match &self.dev {
                    Some(dev) => ("netdev", format!("egress device \"{dev}\"")),
                    None => ("inet", "output".to_string()),
                };
                let mut script = String::new();
                for (family, chain, hook) in [
                    ("inet", "in", "input".to_string()),
                    (out_hook.0, "out", out_hook.1),
                ] {
                    script += &format!(
                        "add table {family} {table}\n\
                         add chain {family} {table} {chain} {{ type filter hook {hook} priority -10; }}\n"
                    );
                    for end in ["sport", "dport"] {
                        script += &format!(
                            "add rule {family} {table} {chain} {} {end} {} {verdict}\n",
                            self.protocol, self.port
                        );
                    }
                }
                nft_script(&script)?;
                self.tables.push(table);
                Ok("nftables")
            }
            NetAction::Delay { delay_ns } => {
                if !self.netem {
                    return Ok("emulated in the bridge");
                }
                let dev = self.dev.clone().context("netdelay needs --net-dev")?;
                let delay = format!("{}us", delay_ns.div_ceil(1000));
                run_tool(
                    "tc",
                    &[
                        "qdisc", "replace", "dev", &dev, "root", "netem", "delay", &delay,
                    ],
                )?;
                self.qdisc = true;
                Ok("netem")
            }
        }
    }

    /// Ends fault number `index`: returns the packets dropped into and out of this host.
    pub fn end(&mut self, index: usize, fault: &NetFault) -> (Option<u64>, Option<u64>) {
        match fault.action {
            NetAction::Delay { .. } => {
                self.remove_qdisc();
                (None, None)
            }
            _ => {
                let table = self.table(index);
                let listing: Option<String> = ["inet", "netdev"]
                    .iter()
                    .filter_map(|family| run_tool("nft", &["list", "table", family, &table]).ok())
                    .reduce(|a, b| a + "\n" + &b);
                let counts = listing.map(|listing| dropped(&listing));
                delete_tables(&table);
                self.tables.retain(|t| *t != table);
                counts.map_or((None, None), |(i, o)| (Some(i), Some(o)))
            }
        }
    }

    fn remove_qdisc(&mut self) {
        if self.qdisc
            && let Some(dev) = &self.dev
        {
            let _ = run_tool("tc", &["qdisc", "del", "dev", dev, "root"]);
        }
        self.qdisc = false;
    }
}

impl Drop for NetShaper {
    fn drop(&mut self) {
        for table in std::mem::take(&mut self.tables) {
            delete_tables(&table);
        }
        self.remove_qdisc();
    }
}

/// Removes a fault's tables (its input chain's and its output chain's).
fn delete_tables(table: &str) {
    for family in ["inet", "netdev"] {
        let _ = run_tool("nft", &["delete", "table", family, table]);
    }
}

fn nft_script(script: &str) -> Result<()> {
    use std::io::Write;
    let mut child = Command::new("nft")
        .args(["-f", "-"])
        .stdin(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .context("cannot run nft (is nftables installed?)")?;
    child
        .stdin
        .take()
        .context("nft stdin")?
        .write_all(script.as_bytes())?;
    let out = child.wait_with_output()?;
    if !out.status.success() {
        bail!(
            "nft failed: {}",
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    Ok(())
}

/// Packets dropped by the `in` and `out` chains of an `nft list table` listing.
fn dropped(listing: &str) -> (u64, u64) {
    let mut counts = (0, 0);
    let mut chain_in = true;
    for line in listing.lines() {
        let line = line.trim();
        if let Some(name) = line.strip_prefix("chain ") {
            chain_in = name.starts_with("in");
        }
        if let Some(rest) = line.split("counter packets ").nth(1)
            && let Some(n) = rest
                .split_whitespace()
                .next()
                .and_then(|n| n.parse::<u64>().ok())
        {
            if chain_in {
                counts.0 += n;
            } else {
                counts.1 += n;
            }
        }
    }
    counts
}

/// Adds the network faults to the run's fault report: who detected each and when (the
/// plant's missed deadline, the bridge's silence), the plant's reaction (the brake),
/// the link's return and the re-arm that followed.
pub fn extend_report(
    report: &mut InjectionReport,
    injected: &[InjectedNetFault],
    events: &[EventRecord],
    cycle_of: impl Fn(u64) -> u64,
) {
    const PLANT: &[Process] = &[Process::Plant];
    const BRIDGE: &[Process] = &[Process::Bridge];
    for fault in injected {
        let cycle = cycle_of(fault.stamp_ns);
        let f = &fault.fault;
        // A delay below the deadline costs latency, not cycles: nothing must notice it.
        let must_detect = !matches!(f.action, NetAction::Delay { .. });
        let detected = must_detect
            .then(|| {
                first_answer(
                    events,
                    fault.stamp_ns,
                    cycle,
                    Answer {
                        kinds: &[EventKind::DeadlineMissed, EventKind::PeerBridgeLost],
                        by: &[Process::Plant, Process::Bridge],
                        ended_by: &[EventKind::DeadlineRecovered, EventKind::PeerBridgeRestored],
                    },
                )
            })
            .flatten();
        if must_detect {
            match &detected {
                Some(d) => report.max_detection_us = report.max_detection_us.max(d.after_us),
                None => report.all_detected = false,
            }
        }
        let link_lost = first_answer(
            events,
            fault.stamp_ns,
            cycle,
            Answer::event(&[EventKind::PeerBridgeLost], BRIDGE),
        );
        let restored_from = fault.ended_ns.unwrap_or(fault.stamp_ns);
        let link_restored = link_lost.as_ref().and_then(|_| {
            first_answer(
                events,
                fault.stamp_ns,
                cycle,
                Answer::event(&[EventKind::PeerBridgeRestored], BRIDGE),
            )
        });
        let safe_reaction = matches!(f.action, NetAction::Partition)
            .then(|| {
                first_answer(
                    events,
                    fault.stamp_ns,
                    cycle,
                    Answer::event(&[EventKind::BrakeEngaged], PLANT),
                )
            })
            .flatten();
        let rearmed = safe_reaction.as_ref().and_then(|_| {
            first_answer(
                events,
                restored_from,
                cycle,
                Answer::event(&[EventKind::Rearmed], PLANT),
            )
        });
        report.injected.push(InjectedFaultReport {
            index: report.injected.len(),
            action: f.action_name().to_string(),
            process: Process::Bridge,
            at_s: f.at_s,
            pid: 0,
            cycle,
            detection_required: must_detect,
            detected,
            safe_reaction,
            network: Some(NetworkFaultDetail {
                mechanism: fault.mechanism.to_string(),
                duration_s: f.duration_s,
                link_lost,
                link_restored,
                rearmed,
                dropped_in: fault.dropped_in,
                dropped_out: fault.dropped_out,
            }),
        });
    }
}

#[cfg(test)]
mod tests;
