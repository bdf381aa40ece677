//! The loop at 1 kHz with its controller in another language, on the client library
//! (`libhil_client.so`, crates/client): the C SMDOB example built with the system `cc`,
//! the Python SMDOB example, and a Python controller that only answers a constant
//! torque (what the plumbing costs Python before any law runs). Each row is the
//! built-in `realtime-1000` run's twin with `--controller-cmd`.

use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The row of the Python constant-torque controller (the plumbing's own cost).
pub const PYTHON_CONSTANT_ROW: &str = "realtime-1000-python-constant";
/// The row of the Python SMDOB example.
pub const PYTHON_SMDOB_ROW: &str = "realtime-1000-python-smdob";

/// One foreign controller: its row's name, the command `hil run --controller-cmd` starts.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ForeignController {
    pub row: &'static str,
    pub label: &'static str,
    pub command: String,
}

/// The foreign controllers this host can run, and why each other one cannot.
pub fn available(out: &Path) -> (Vec<ForeignController>, Vec<String>) {
    let (mut found, mut skipped) = (Vec::new(), Vec::new());
    match build_c_smdob(out) {
        Ok(binary) => found.push(ForeignController {
            row: "realtime-1000-c-smdob",
            label: "smdob.c",
            command: binary.to_string_lossy().into_owned(),
        }),
        Err(e) => skipped.push(format!("realtime-1000-c-smdob skipped: {e:#}")),
    }
    let python = Path::new(".venv/bin/python3");
    if python.is_file() {
        for (row, label, script) in [
            (PYTHON_SMDOB_ROW, "smdob.py", "examples/python/smdob.py"),
            (
                PYTHON_CONSTANT_ROW,
                "constant.py",
                "examples/python/constant.py",
            ),
        ] {
            found.push(ForeignController {
                row,
                label,
                command: format!("{} {script}", python.display()),
            });
        }
    } else {
        skipped.push(
            "the Python rows skipped: no .venv (./python/setup-venv.sh makes it)".to_string(),
        );
    }
    (found, skipped)
}

/// Builds examples/c/smdob.c into `out` against the library beside `hil`.
fn build_c_smdob(out: &Path) -> Result<PathBuf> {
    let source = Path::new("examples/c/smdob.c");
    if !source.is_file() {
        bail!("no examples/c/smdob.c here (run the bench from the repository's root)");
    }
    let lib = runner::experiment::bin_dir()?;
    if !lib.join("libhil_client.so").is_file() {
        bail!(
            "no libhil_client.so in {} (cargo build --release -p hil-client)",
            lib.display()
        );
    }
    let binary = out.join("smdob-c");
    let status = Command::new("cc")
        .args(["-std=c11", "-O2", "-ffp-contract=off"])
        .args(["-I", "crates/client/include", "-I", "ipc-types/include"])
        .arg(source)
        .arg("-L")
        .arg(&lib)
        .arg("-lhil_client")
        .arg(format!("-Wl,-rpath,{}", lib.display()))
        .arg("-lm")
        .arg("-o")
        .arg(&binary)
        .status()
        .context("cannot run cc (install a C compiler)")?;
    if !status.success() {
        bail!("cc could not build {}", source.display());
    }
    Ok(binary)
}
