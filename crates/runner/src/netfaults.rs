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

mod report;
mod shaper;

pub use self::report::extend_report;
pub use self::shaper::{NetShaper, check_tools, interface_of, kernel_has_netem};
use serde::Serialize;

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

#[cfg(test)]
mod tests;
