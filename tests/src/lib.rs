//! Harness for tests that start the real binaries: finds (or builds) them, gives every
//! test its own run id and output directory, serialises real-time tests (two cores
//! cannot host two of them at once), and kills every process a test started, even
//! when the test panics.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Output, Stdio};
use std::sync::{Mutex, MutexGuard, OnceLock};
use std::time::{Duration, Instant};

/// Binaries of the workspace the tests drive.
pub const BINARIES: [&str; 4] = ["hil", "plant", "controller", "monitor"];

/// The directory with the binaries of this build profile (`target/release` when the
/// tests run with `--release`). `cargo test` builds the binaries of a package only for
/// that package's own integration tests, so the harness runs `cargo build --bins` once
/// (a no-op when they are up to date): tests never run stale binaries.
pub fn bin_dir() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let exe = std::env::current_exe().expect("test executable path");
        // target/<profile>/deps/<test-exe>
        let dir = exe
            .parent()
            .and_then(Path::parent)
            .expect("target profile dir")
            .to_path_buf();
        let mut cargo = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()));
        cargo
            .args(["build", "--quiet", "--bins", "--workspace"])
            .current_dir(workspace_dir());
        if dir.ends_with("release") {
            cargo.arg("--release");
        }
        let status = cargo.status().expect("run cargo build");
        assert!(status.success(), "building the binaries failed");
        for binary in BINARIES {
            assert!(
                dir.join(binary).exists(),
                "{binary} was not built in {}",
                dir.display()
            );
        }
        dir
    })
}

/// The workspace root (scenario files are relative to it).
pub fn workspace_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("workspace root")
        .to_path_buf()
}

pub fn scenario(name: &str) -> PathBuf {
    workspace_dir()
        .join("scenarios")
        .join(format!("{name}.toml"))
}

/// A run id no other test (or test run) uses.
pub fn run_id(test: &str) -> String {
    static COUNTER: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let n = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    format!("t-{test}-{}-{n}", std::process::id())
}

/// A fresh output directory under the system temp dir, removed when dropped.
pub struct TempDir(pub PathBuf);

impl TempDir {
    pub fn new(test: &str) -> TempDir {
        let dir = std::env::temp_dir().join(run_id(test));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("create temp dir");
        TempDir(dir)
    }
    pub fn path(&self) -> &Path {
        &self.0
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Held by every test that runs processes in real time: one at a time.
pub fn realtime_lock() -> MutexGuard<'static, ()> {
    static LOCK: Mutex<()> = Mutex::new(());
    LOCK.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// A started `hil` (or other) process in its own process group; the whole group is
/// SIGKILLed when dropped, so no child outlives a failing test.
pub struct Spawned {
    pub child: Child,
    pub pgid: i32,
    /// Where the process's stdout and stderr go (files, not pipes: a long output must not
    /// block the process while the harness waits for it).
    stdout: PathBuf,
    stderr: PathBuf,
}

impl Spawned {
    /// Waits for the process with a timeout; on timeout the group is killed and the
    /// test fails with what the process printed.
    pub fn wait_output(mut self, timeout: Duration) -> Output {
        let start = Instant::now();
        loop {
            if let Some(_status) = self.child.try_wait().expect("try_wait") {
                break;
            }
            if start.elapsed() > timeout {
                kill_group(self.pgid);
                let out = self.take_output();
                panic!(
                    "process did not finish within {timeout:?}\nstdout:\n{}\nstderr:\n{}",
                    String::from_utf8_lossy(&out.stdout),
                    String::from_utf8_lossy(&out.stderr)
                );
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        self.take_output()
    }

    fn take_output(&mut self) -> Output {
        let status = self.child.wait().expect("wait");
        let stdout = std::fs::read(&self.stdout).unwrap_or_default();
        let stderr = std::fs::read(&self.stderr).unwrap_or_default();
        Output {
            status,
            stdout,
            stderr,
        }
    }
}

impl Drop for Spawned {
    fn drop(&mut self) {
        kill_group(self.pgid);
        let _ = self.child.wait();
        let _ = std::fs::remove_file(&self.stdout);
        let _ = std::fs::remove_file(&self.stderr);
    }
}

pub fn kill_group(pgid: i32) {
    // SAFETY: kill(2) on a process group this harness created.
    unsafe { libc::kill(-pgid, libc::SIGKILL) };
}

/// Starts `binary args...` in a new process group; its stdout and stderr go to
/// temporary files read back by [`Spawned::wait_output`].
pub fn spawn(binary: &str, args: &[&str]) -> Spawned {
    use std::os::unix::process::CommandExt;
    let base = std::env::temp_dir().join(run_id(&format!("{binary}-output")));
    let (stdout, stderr) = (base.with_extension("stdout"), base.with_extension("stderr"));
    let file = |path: &Path| {
        std::fs::File::create(path).unwrap_or_else(|e| panic!("create {}: {e}", path.display()))
    };
    let child = Command::new(bin_dir().join(binary))
        .args(args)
        .current_dir(workspace_dir())
        .process_group(0)
        .stdin(Stdio::null())
        .stdout(file(&stdout))
        .stderr(file(&stderr))
        .spawn()
        .unwrap_or_else(|e| panic!("cannot start {binary}: {e}"));
    let pgid = child.id() as i32;
    Spawned {
        child,
        pgid,
        stdout,
        stderr,
    }
}

/// Runs `hil <args>` to completion.
pub fn hil(args: &[&str], timeout: Duration) -> Output {
    spawn("hil", args).wait_output(timeout)
}

pub fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// Asserts success, printing the process's output otherwise.
pub fn assert_success(out: &Output, what: &str) {
    assert!(
        out.status.success(),
        "{what} failed ({}):\nstdout:\n{}\nstderr:\n{}",
        describe(&out.status),
        text(&out.stdout),
        text(&out.stderr)
    );
}

pub fn describe(status: &ExitStatus) -> String {
    format!("{status}")
}

pub fn read_json(path: &Path) -> serde_json::Value {
    let text =
        std::fs::read_to_string(path).unwrap_or_else(|e| panic!("read {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("parse {}: {e}", path.display()))
}

/// Processes (pid, command line) whose arguments mention `needle` (e.g. a run id).
pub fn processes_mentioning(needle: &str) -> Vec<(u32, String)> {
    let mut found = Vec::new();
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return found;
    };
    for entry in entries.flatten() {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        if pid == std::process::id() {
            continue;
        }
        if let Ok(cmdline) = std::fs::read(entry.path().join("cmdline")) {
            let cmdline = String::from_utf8_lossy(&cmdline).replace('\0', " ");
            let zombie = std::fs::read_to_string(entry.path().join("stat"))
                .map(|s| {
                    s.split(") ")
                        .nth(1)
                        .is_some_and(|rest| rest.starts_with('Z'))
                })
                .unwrap_or(false);
            if cmdline.contains(needle) && !zombie {
                found.push((pid, cmdline));
            }
        }
    }
    found
}

/// Files in `/dev/shm` and `/tmp/iceoryx2` that belong to run `run_id`.
pub fn shared_memory_of(run_id: &str) -> Vec<PathBuf> {
    ipc_types::link::run_files(run_id)
}

/// The arguments of `hil run --quiet` for `duration` seconds of run `run_id` writing to
/// `out`, followed by `extra`.
pub fn run_args(run_id: &str, out: &Path, duration: &str, extra: &[&str]) -> Vec<String> {
    let mut args: Vec<String> = ["run", "--quiet", "--duration", duration, "--out"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    args.push(out.to_string_lossy().into_owned());
    args.extend(["--run-id".to_string(), run_id.to_string()]);
    args.extend(extra.iter().map(|s| s.to_string()));
    args
}

/// Starts `hil run --quiet` for `duration` seconds of run `run_id` writing to `out`.
pub fn spawn_run(run_id: &str, out: &Path, duration: &str) -> Spawned {
    let args = run_args(run_id, out, duration, &[]);
    spawn("hil", &args.iter().map(String::as_str).collect::<Vec<_>>())
}

/// Waits until the plant of run `run_id` is a running process (at most 30 s).
pub fn wait_for_plant(run_id: &str) {
    let start = Instant::now();
    while !processes_mentioning(run_id)
        .iter()
        .any(|(_, c)| c.contains("/plant "))
    {
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "the plant of run {run_id} never started"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}
