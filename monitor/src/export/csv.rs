//! CSV: one row per cycle, a header naming each column with its unit.

use super::joints;
use crate::CycleRecord;
use std::io::{self, Write};

/// Per-joint columns: name, unit, value.
type Column = (
    &'static str,
    &'static str,
    fn(&CycleRecord) -> &crate::Joints,
);

const JOINT_COLUMNS: [Column; 14] = [
    ("q", "rad", |r| &r.q),
    ("dq", "rad/s", |r| &r.dq),
    ("qd", "rad", |r| &r.qd),
    ("e1", "rad", |r| &r.e1),
    ("u", "N m", |r| &r.u),
    ("u_cmd", "N m", |r| &r.u_cmd),
    ("dhat", "rad/s^2", |r| &r.dhat),
    ("xhat", "rad/s", |r| &r.xhat),
    ("qdd_true", "rad/s^2", |r| &r.qdd_true),
    ("disturbance", "N m", |r| &r.disturbance),
    ("nominal_acc", "rad/s^2", |r| &r.nominal_acc),
    ("claimed_qd", "rad", |r| &r.claimed_qd),
    ("claimed_e1", "rad", |r| &r.claimed_e1),
    ("claimed_nominal_acc", "rad/s^2", |r| &r.claimed_nominal_acc),
];

/// Writes `records` of `dof` joints as CSV (see [`CsvExport`] for the columns).
pub fn write_csv(out: &mut impl Write, records: &[CycleRecord], dof: usize) -> io::Result<()> {
    let mut csv = CsvExport::new(out, dof)?;
    for r in records {
        csv.row(r)?;
    }
    csv.finish()
}

/// CSV written row by row: `cycle`, `t [s]`, `latency [ns]`, `flags`, `state_flags`,
/// then per joint each of q, dq, qd, e1, u (applied), u_cmd (commanded), dhat, xhat,
/// qdd_true, disturbance, nominal_acc, the telemetry's claimed_qd, claimed_e1 and
/// claimed_nominal_acc, and dtilde as `NAME_JOINT [UNIT]`, then the cycle's stamps.
pub struct CsvExport<W: Write> {
    out: W,
    dof: usize,
    line: String,
}

impl<W: Write> CsvExport<W> {
    /// Writes the header line.
    pub fn new(mut out: W, dof: usize) -> io::Result<Self> {
        let mut head = String::from("cycle,t [s],latency [ns],flags,state_flags");
        let names = JOINT_COLUMNS.iter().map(|c| (c.0, c.1));
        for (name, unit) in names.chain([("dtilde", "rad/s^2")]) {
            for j in 1..=dof {
                head.push_str(&format!(",{name}_{j} [{unit}]"));
            }
        }
        for stamp in STAMPS {
            head.push_str(&format!(",{stamp} [ns]"));
        }
        writeln!(out, "{head}")?;
        Ok(CsvExport {
            out,
            dof,
            line: String::new(),
        })
    }

    /// Writes one cycle's row.
    pub fn row(&mut self, r: &CycleRecord) -> io::Result<()> {
        let line = &mut self.line;
        line.clear();
        line.push_str(&format!(
            "{},{},{},{},{}",
            r.cycle, r.t, r.latency_ns, r.flags, r.state_flags
        ));
        let dtilde = r.dtilde();
        for values in JOINT_COLUMNS.iter().map(|c| (c.2)(r)).chain([&dtilde]) {
            for v in joints(values, self.dof) {
                // `{}` prints the shortest text that reads back to the same f64.
                line.push_str(&format!(",{v}"));
            }
        }
        let s = &r.stamps;
        for v in [
            s.tick_ns,
            s.state_sent_ns,
            s.state_received_ns,
            s.torque_sent_ns,
            s.torque_seen_ns,
            s.deadline_ns,
        ] {
            line.push_str(&format!(",{v}"));
        }
        writeln!(self.out, "{line}")
    }

    pub fn finish(mut self) -> io::Result<()> {
        self.out.flush()
    }
}

const STAMPS: [&str; 6] = [
    "tick",
    "state_sent",
    "state_received",
    "torque_sent",
    "torque_seen",
    "deadline",
];
