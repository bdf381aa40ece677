//! `hil contract`: the message contract of this build, for bindings in other languages
//! (docs/CONTRACT.md): `--json` is the machine-readable form a binding checks itself
//! against, `--c-header` the same as a C11 header (checked in as
//! ipc-types/include/hil_contract.h); without either, a table of every payload's fields and offsets, the enums and
//! flag bits.

use anyhow::Result;
use clap::Args;
use ipc_types::layout::contract;
use std::fmt::Write as _;
use std::io::Write as _;

#[derive(Debug, Args)]
pub struct ContractCommand {
    /// Print the contract as JSON (types with sizes, alignments and field offsets, enums,
    /// flags, constants, service names and QoS).
    #[arg(long, conflicts_with = "c_header")]
    pub json: bool,
    /// Print the contract as a C11 header (structs with fixed-width types and static
    /// assertions on every size and offset, enum values, flag bits, service names).
    #[arg(long)]
    pub c_header: bool,
}

impl ContractCommand {
    pub fn execute(self) -> Result<()> {
        let text = if self.json {
            serde_json::to_string_pretty(&contract())? + "\n"
        } else if self.c_header {
            ipc_types::c_header::render(&contract())
        } else {
            table()
        };
        // A reader that stops early (`hil contract | head`) is not an error.
        match std::io::stdout().lock().write_all(text.as_bytes()) {
            Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(e.into()),
            _ => Ok(()),
        }
    }
}

/// Every payload's fields and offsets, the enums, the flag bits, the services and their
/// wake-up events.
fn table() -> String {
    let c = contract();
    let mut out = String::new();
    let _ = writeln!(
        out,
        "contract version {}, MAX_DOF {}, {}-endian, stamps on {}",
        c.contract_version, c.max_dof, c.byte_order, c.clock
    );
    for t in &c.types {
        let name = t.type_name.map_or(String::new(), |n| format!(" ({n})"));
        let _ = writeln!(
            out,
            "\n{}{name}: {} bytes, align {}",
            t.name, t.size, t.align
        );
        for f in &t.fields {
            let ty = if f.count == 1 {
                f.ty.to_string()
            } else {
                format!("[{}; {}]", f.ty, f.count)
            };
            let _ = writeln!(out, "  {:>4}  {:<20} {ty}", f.offset, f.name);
        }
    }
    for e in &c.enums {
        let _ = writeln!(out, "\n{} (u32)", e.name);
        for v in &e.values {
            let _ = writeln!(out, "  {:>4}  {}", v.value, v.name);
        }
    }
    for f in &c.flags {
        let _ = writeln!(out, "\n{} ({})", f.name, f.field);
        for b in &f.bits {
            let _ = writeln!(out, "  {:>#6x}  {}", b.value, b.name);
        }
    }
    let _ = writeln!(
        out,
        "\nservices: {} (iceoryx2 prefix {})",
        c.services.service_name, c.services.prefix
    );
    for t in &c.services.topics {
        let _ = writeln!(out, "  {:<16} {}", t.topic, t.payload);
    }
    for w in &c.services.wake {
        let _ = writeln!(out, "  {:<16} event, announces {}", w.name, w.announces);
    }
    out
}
