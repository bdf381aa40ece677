//! Carrying out the network faults with nftables and `tc netem`, and undoing them.

use super::{NetAction, NetFault};
use anyhow::{Context, Result, bail};
use std::process::Command;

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
pub(super) fn dropped(listing: &str) -> (u64, u64) {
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
