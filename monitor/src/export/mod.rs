//! A recording in formats other tools read: CSV (one row per cycle, units in the
//! header) and MCAP (one channel per stream, JSON messages with JSON Schemas, so
//! Foxglove plots every field without configuration). Both are written from the
//! records alone, in cycle order, one record at a time (a recording is streamed into
//! them, never held whole).

mod csv;
mod mcap;

pub use self::csv::{CsvExport, write_csv};
pub use self::mcap::{McapExport, TOPICS, write_mcap};
/// For an MCAP export into a stream that cannot seek (a pipe).
pub use ::mcap::write::NoSeek;

use crate::CycleRecord;

/// The values of the first `dof` joints.
fn joints(v: &crate::Joints, dof: usize) -> &[f64] {
    &v[..dof.min(v.len())]
}

/// The record's time in ns from the start of the run (MCAP's log time).
fn t_ns(r: &CycleRecord) -> u64 {
    (r.t * 1e9).round().max(0.0) as u64
}

#[cfg(test)]
mod tests;
