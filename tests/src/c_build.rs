//! The examples in C and C++ (examples/c, examples/cpp) built with the system compilers
//! against the checked-in headers and the built client library, for the tests that run
//! them in the loop.

use crate::{assert_success, bin_dir, workspace_dir};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The directory holding `libhil_client.so` (built with the binaries, [`bin_dir`]).
pub fn library_dir() -> &'static Path {
    bin_dir()
}

/// Whether `compiler` runs here.
pub fn found(compiler: &str) -> bool {
    Command::new(compiler).arg("--version").output().is_ok()
}

/// Builds `source` (relative to the workspace) with `compiler` into `dir`, warnings as
/// errors, floating-point contraction off (an FMA would round differently from Rust).
pub fn build(compiler: &str, source: &str, dir: &Path) -> PathBuf {
    let root = workspace_dir();
    let lib = library_dir();
    let exe = dir.join(Path::new(source).file_stem().unwrap());
    let std = if compiler == "cc" {
        "-std=c11"
    } else {
        "-std=c++17"
    };
    let out = Command::new(compiler)
        .args([
            std,
            "-O2",
            "-ffp-contract=off",
            "-Wall",
            "-Wextra",
            "-Werror",
        ])
        .arg("-I")
        .arg(root.join("crates/client/include"))
        .arg("-I")
        .arg(root.join("ipc-types/include"))
        .arg(root.join(source))
        .arg("-L")
        .arg(lib)
        .arg("-lhil_client")
        .arg(format!("-Wl,-rpath,{}", lib.display()))
        .arg("-o")
        .arg(&exe)
        .output()
        .expect("run the compiler");
    assert_success(&out, &format!("{compiler} {source}"));
    exe
}
