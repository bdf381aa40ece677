//! The checked-in C header is the contract of this build, and a C compiler accepts it
//! with the sizes the Rust types have. Without `cc` the compile checks are skipped,
//! saying so; under `CI=1` a missing `cc` is a failure.

use ipc_types::c_header::{self, HEADER_PATH};
use ipc_types::layout::contract;
use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

#[test]
fn the_checked_in_header_is_the_generated_one() {
    let path = repo().join(HEADER_PATH);
    let checked_in = std::fs::read_to_string(&path).unwrap_or_default();
    let generated = c_header::render(&contract());
    assert!(
        checked_in == generated,
        "{} is not the contract of this build: run `hil contract --c-header > {HEADER_PATH}`",
        path.display()
    );
}

/// The system C compiler, or `None` (skipped, saying why) outside CI.
fn cc() -> Option<&'static str> {
    let found = Command::new("cc").arg("--version").output().is_ok();
    if !found {
        assert!(
            std::env::var_os("CI").is_none_or(|v| v != "1"),
            "cc is not installed (CI=1 needs it for the C header's checks)"
        );
        eprintln!("skipped: no `cc` to compile the C header with");
        return None;
    }
    Some("cc")
}

/// Compiles `source` (after the header's include) as C11, syntax and constraints only;
/// the compiler's stderr on failure.
fn compile(name: &str, source: &str) -> Result<(), String> {
    let dir = std::env::temp_dir().join(format!("hil-c-header-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("check.c");
    let include = repo().join("ipc-types/include");
    std::fs::write(&file, format!("#include \"hil_contract.h\"\n{source}")).unwrap();
    let out = Command::new(cc().unwrap())
        .args([
            "-std=c11",
            "-pedantic",
            "-Wall",
            "-Wextra",
            "-Werror",
            "-fsyntax-only",
        ])
        .arg("-I")
        .arg(&include)
        .arg(&file)
        .output()
        .unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    if out.status.success() {
        Ok(())
    } else {
        Err(String::from_utf8_lossy(&out.stderr).into_owned())
    }
}

/// `static_assert`s that every struct has the size Rust gives it, off by `skew` bytes.
fn sizes(skew: usize) -> String {
    contract()
        .types
        .iter()
        .map(|t| {
            let name = c_header::c_struct_name(t.name);
            format!(
                "static_assert(sizeof({name}) == {}, \"{name}\");\n",
                t.size + skew
            )
        })
        .collect()
}

#[test]
fn the_header_compiles_as_c11_with_the_rust_sizes() {
    if cc().is_none() {
        return;
    }
    let uses = "static const char *service = HIL_SERVICE_NAME_FORMAT;\n\
                static const uint32_t brake = HIL_PLANT_FLAGS_BRAKED | HIL_EVENT_KIND_BRAKE_ENGAGED;\n\
                static const hil_truth_batch_t *batch;\n\
                int main(void) { return (int)(brake + HIL_CONTRACT_VERSION + HIL_MAX_DOF + \
                HIL_BATCH) + (service != 0) + (batch != 0); }\n";
    compile("sizes", &(sizes(0) + uses)).unwrap_or_else(|e| panic!("{e}"));
    // The same check with the sizes off by 8 must fail, or it checks nothing.
    let err = compile("skewed", &sizes(8)).expect_err("a wrong size compiled");
    assert!(err.contains("hil_state_t"), "{err}");
}
