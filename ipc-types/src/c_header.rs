//! The contract as a C11 header (`hil contract --c-header`): every struct with
//! fixed-width types and a `static_assert` on its size, alignment and every field's
//! offset, the enumerations and flag bits as `#define`s, the service-name formats and
//! the constants. It is rendered from [`Contract`], which is read off the declared
//! types, so a C compiler checks a mirror against this build rather than trusting it.
//! Every name is prefixed `HIL_`/`hil_`; a struct `State` is `hil_state_t`.

use crate::layout::{Contract, TypeLayout};
use std::fmt::Write as _;

/// Where the header is checked in, relative to the repository.
pub const HEADER_PATH: &str = "ipc-types/include/hil_contract.h";

/// The C type of a struct of the contract: `CycleStamps` -> `hil_cycle_stamps_t`.
pub fn c_struct_name(rust_name: &str) -> String {
    format!("hil_{}_t", snake(rust_name))
}

/// `CycleStamps` -> `cycle_stamps`.
fn snake(name: &str) -> String {
    let mut out = String::new();
    for (i, c) in name.chars().enumerate() {
        if c.is_ascii_uppercase() {
            if i > 0 {
                out.push('_');
            }
            out.push(c.to_ascii_lowercase());
        } else {
            out.push(c);
        }
    }
    out
}

/// `truth.batch`, `brake_engaged`, `AnnounceKind` -> `TRUTH_BATCH`, `BRAKE_ENGAGED`,
/// `ANNOUNCE_KIND`.
fn upper(name: &str) -> String {
    let name = if name.chars().any(|c| c.is_ascii_lowercase()) && name.contains(['.', '_']) {
        name.to_string()
    } else {
        snake(name)
    };
    name.replace('.', "_").to_ascii_uppercase()
}

fn c_type(ty: &str) -> String {
    match ty {
        "u8" => "uint8_t".into(),
        "u16" => "uint16_t".into(),
        "u32" => "uint32_t".into(),
        "u64" => "uint64_t".into(),
        "i32" => "int32_t".into(),
        "i64" => "int64_t".into(),
        "f32" => "float".into(),
        "f64" => "double".into(),
        other => c_struct_name(other),
    }
}

/// A doc block as a C comment at `indent`; nothing for no doc.
fn comment(out: &mut String, indent: &str, doc: &[&str]) {
    if doc.is_empty() {
        return;
    }
    if let [line] = doc {
        let line = line.strip_prefix(' ').unwrap_or(line).replace("*/", "* /");
        let _ = writeln!(out, "{indent}/* {line} */");
        return;
    }
    let _ = writeln!(out, "{indent}/*");
    for line in doc {
        let line = line.strip_prefix(' ').unwrap_or(line).replace("*/", "* /");
        let _ = writeln!(
            out,
            "{indent} *{}{line}",
            if line.is_empty() { "" } else { " " }
        );
    }
    let _ = writeln!(out, "{indent} */");
}

/// One struct: its typedef and the assertions that pin its layout.
pub fn render_struct(t: &TypeLayout) -> String {
    let mut out = String::new();
    let name = c_struct_name(t.name);
    comment(&mut out, "", t.doc);
    let _ = writeln!(out, "typedef struct {} {{", &name[..name.len() - 2]);
    for f in &t.fields {
        comment(&mut out, "    ", f.doc);
        let array = if f.count == 1 {
            String::new()
        } else {
            format!("[{}]", f.count)
        };
        let _ = writeln!(out, "    {} {}{array};", c_type(f.ty), f.name);
    }
    let _ = writeln!(out, "}} {name};");
    let _ = writeln!(out, "HIL_CHECK_LAYOUT({name}, {}, {});", t.size, t.align);
    // The fields' offsets on one line: one check per field, no page of repeated lines.
    let offsets: Vec<String> = t
        .fields
        .iter()
        .map(|f| format!("HIL_CHECK_OFFSET({name}, {}, {});", f.name, f.offset))
        .collect();
    let _ = writeln!(out, "{}", offsets.join(" "));
    out
}

/// `hil/{run_id}/{topic}` -> `hil/%s/%s`.
fn format_string(pattern: &str) -> String {
    pattern.replace("{run_id}", "%s").replace("{topic}", "%s")
}

/// The whole header for `c`.
pub fn render(c: &Contract) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "/*\n * The hil message contract, version {version}, as C11.\n *\n * Generated from the \
         declarations in ipc-types (`hil contract --c-header`): do not edit.\n * \
         docs/CONTRACT.md explains the fields. Every number is in the host's byte order\n * \
         ({order}-endian here); every *_ns stamp is CLOCK_MONOTONIC.\n */",
        version = c.contract_version,
        order = c.byte_order
    );
    out.push_str("#ifndef HIL_CONTRACT_H\n#define HIL_CONTRACT_H\n\n");
    out.push_str("#include <assert.h>\n#include <stddef.h>\n#include <stdint.h>\n\n");
    // The layout checks hold in C++ too (the client library's C++ wrapper includes this).
    out.push_str(
        "/* Each struct's size, alignment and field offsets are checked at compile time. */\n\
         #ifdef __cplusplus\n#define HIL_ALIGNOF alignof\n#else\n#define HIL_ALIGNOF _Alignof\n#endif\n\
         #define HIL_CHECK_LAYOUT(T, size, align) \\\n    \
         static_assert(sizeof(T) == (size) && HIL_ALIGNOF(T) == (align), #T \" size or alignment\")\n\
         #define HIL_CHECK_OFFSET(T, field, offset) \\\n    \
         static_assert(offsetof(T, field) == (offset), #T \".\" #field \" offset\")\n\n",
    );
    let s = &c.services;
    let define = |out: &mut String, name: &str, value: String| {
        let _ = writeln!(out, "#define HIL_{name} {value}");
    };
    define(
        &mut out,
        "CONTRACT_VERSION",
        format!("{}u", c.contract_version),
    );
    define(&mut out, "MAX_DOF", c.max_dof.to_string());
    define(&mut out, "BATCH", c.batch.to_string());
    define(&mut out, "MAX_RUN_ID_LEN", s.max_run_id_len.to_string());
    out.push_str(
        "\n/* The iceoryx2 prefix and service names: printf formats of (run id[, topic]). */\n",
    );
    define(
        &mut out,
        "PREFIX_FORMAT",
        format!("{:?}", format_string(&s.prefix)),
    );
    define(
        &mut out,
        "SERVICE_NAME_FORMAT",
        format!("{:?}", format_string(&s.service_name)),
    );
    for t in &s.topics {
        define(
            &mut out,
            &format!("TOPIC_{}", upper(t.topic)),
            format!("{:?}", t.topic),
        );
    }
    for w in &s.wake {
        let name = w.name.strip_suffix(".wake").unwrap_or(w.name);
        define(
            &mut out,
            &format!("WAKE_{}", upper(name)),
            format!("{:?}", w.name),
        );
    }
    out.push_str("\n/* Limits every process opens every service with. */\n");
    for (name, value) in [
        ("MAX_PUBLISHERS", s.max_publishers),
        ("MAX_SUBSCRIBERS", s.max_subscribers),
        ("MAX_NODES", s.max_nodes),
        (
            "SUBSCRIBER_MAX_BORROWED_SAMPLES",
            s.subscriber_max_borrowed_samples,
        ),
        (
            "PUBLISHER_MAX_LOANED_SAMPLES",
            s.publisher_max_loaned_samples,
        ),
        ("MAX_NOTIFIERS", s.max_notifiers),
        ("MAX_LISTENERS", s.max_listeners),
    ] {
        define(&mut out, name, value.to_string());
    }
    out.push_str("\n/* The iceoryx2 type name each payload's ports declare. */\n");
    for t in &c.types {
        if let Some(type_name) = t.type_name {
            define(
                &mut out,
                &format!("TYPE_NAME_{}", upper(t.name)),
                format!("{type_name:?}"),
            );
        }
    }
    for e in &c.enums {
        let _ = writeln!(out, "\n/* {} (carried as uint32_t). */", e.name);
        for v in &e.values {
            let name = format!("{}_{}", upper(e.name), upper(v.name));
            define(&mut out, &name, format!("{}u", v.value));
        }
    }
    for f in &c.flags {
        let _ = writeln!(out, "\n/* Bits of {}. */", f.field);
        for b in &f.bits {
            let name = format!("{}_{}", upper(f.name), b.name);
            define(&mut out, &name, format!("{:#x}u", b.value));
        }
    }
    for t in &c.types {
        out.push('\n');
        out.push_str(&render_struct(t));
    }
    out.push_str("\n#endif /* HIL_CONTRACT_H */\n");
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_prefixed_and_snake_case() {
        assert_eq!(c_struct_name("CycleStamps"), "hil_cycle_stamps_t");
        assert_eq!(c_struct_name("State"), "hil_state_t");
        assert_eq!(upper("truth.batch"), "TRUTH_BATCH");
        assert_eq!(upper("AnnounceKind"), "ANNOUNCE_KIND");
        assert_eq!(upper("brake_engaged"), "BRAKE_ENGAGED");
        assert_eq!(upper("cycle_flags"), "CYCLE_FLAGS");
        assert_eq!(format_string("hil/{run_id}/{topic}"), "hil/%s/%s");
    }
}
