//! Harness for tests that start the real binaries: finds (or builds) them, gives every
//! test its own run id and output directory, serialises real-time tests (two cores
//! cannot host two of them at once), and kills every process a test started, even
//! when the test panics.

pub mod c_build;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Output, Stdio};
use std::sync::{Mutex, MutexGuard, OnceLock};
use std::time::{Duration, Instant};

/// Binaries of the workspace the tests drive.
pub const BINARIES: [&str; 6] = [
    "hil",
    "plant",
    "controller",
    "monitor",
    "bench-peer",
    "lying-controller",
];

/// The directory with the binaries of this build profile (`target/release` when the
/// tests run with `--release`), with the client library (`libhil_client.so`). `cargo
/// test` builds the binaries of a package only for that package's own integration
/// tests, so the harness runs `cargo build --bins --lib` once (a no-op when they are up
/// to date): tests never run stale binaries.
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
            .args(["build", "--quiet", "--bins", "--lib", "--workspace"])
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
        // HIL_KEEP_TEST_DIRS=1 keeps a failed test's run directories to look into.
        if std::env::var_os("HIL_KEEP_TEST_DIRS").is_some_and(|v| v == "1") {
            eprintln!("kept {}", self.0.display());
            return;
        }
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// The file every test process that runs processes in real time locks: test binaries
/// run one after another, but the bridge's tests are another workspace's, and a CI
/// script or a developer may run both at once.
pub const REALTIME_LOCK_FILE: &str = "/tmp/hil-realtime.lock";

/// One real-time test at a time, across threads and test processes.
pub struct RealtimeLock {
    _thread: MutexGuard<'static, ()>,
    _file: std::fs::File,
}

/// Held by every test that runs processes in real time: one at a time.
pub fn realtime_lock() -> RealtimeLock {
    static LOCK: Mutex<()> = Mutex::new(());
    let thread = LOCK.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
    let file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(REALTIME_LOCK_FILE)
        .unwrap_or_else(|e| panic!("open {REALTIME_LOCK_FILE}: {e}"));
    use std::os::fd::AsRawFd;
    // SAFETY: flock(2) on a descriptor this function owns; released when it is closed.
    let rc = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX) };
    assert_eq!(rc, 0, "flock {REALTIME_LOCK_FILE} failed");
    RealtimeLock {
        _thread: thread,
        _file: file,
    }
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
    spawn_command(&bin_dir().join(binary), args, &[])
}

/// `hil run` options of a one-second lockstep run whose controller is `command`.
pub fn lockstep_with_controller_cmd(command: &str) -> [&str; 6] {
    [
        "--mode",
        "lockstep",
        "--duration",
        "1",
        "--controller-cmd",
        command,
    ]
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

/// Asserts that run `run_id` left no process and no shared memory behind.
pub fn assert_nothing_left(run_id: &str) {
    let processes = processes_mentioning(run_id);
    assert!(
        processes.is_empty(),
        "processes left running: {processes:?}"
    );
    let files = shared_memory_of(run_id);
    assert!(files.is_empty(), "shared memory left: {files:?}");
}

/// Files in `/dev/shm` and `/tmp/iceoryx2` that belong to run `run_id`.
pub fn shared_memory_of(run_id: &str) -> Vec<PathBuf> {
    runtime::namespace::run_files(run_id)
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

/// Starts a real-time run like [`spawn_run`] that tolerates host pauses
/// ([`TOLERATE_HOST_PAUSES`]): for tests about something else than the brake (files,
/// cleaning, viewing), which a host pause must not end in a safe stop.
pub fn spawn_tolerant_run(run_id: &str, out: &Path, duration: &str) -> Spawned {
    let args = run_args(run_id, out, duration, &TOLERATE_HOST_PAUSES);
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

/// Starts `binary args...` like [`spawn`], with `env` added to its environment.
pub fn spawn_with_env(binary: &str, args: &[&str], env: &[(&str, &str)]) -> Spawned {
    spawn_command(&bin_dir().join(binary), args, env)
}

fn spawn_command(program: &Path, args: &[&str], env: &[(&str, &str)]) -> Spawned {
    use std::os::unix::process::CommandExt;
    let name = program
        .file_name()
        .map_or("program".into(), |n| n.to_string_lossy());
    let base = std::env::temp_dir().join(run_id(&format!("{name}-output")));
    let (stdout, stderr) = (base.with_extension("stdout"), base.with_extension("stderr"));
    let file = |path: &Path| {
        std::fs::File::create(path).unwrap_or_else(|e| panic!("create {}: {e}", path.display()))
    };
    let child = Command::new(program)
        .args(args)
        .envs(env.iter().copied())
        .current_dir(workspace_dir())
        .process_group(0)
        .stdin(Stdio::null())
        .stdout(file(&stdout))
        .stderr(file(&stderr))
        .spawn()
        .unwrap_or_else(|e| panic!("cannot start {}: {e}", program.display()));
    let pgid = child.id() as i32;
    Spawned {
        child,
        pgid,
        stdout,
        stderr,
    }
}

/// Starts any program (not one of the workspace's binaries) in its own process group.
pub fn spawn_program(program: &Path, args: &[&str], env: &[(&str, &str)]) -> Spawned {
    spawn_command(program, args, env)
}

/// The repository's Python environment (`.venv/`, from `python/requirements.txt`), if it
/// has the packages the Python side needs. Without it a Python test says why and is
/// skipped, except under `CI=1`, where it must run: there it fails instead.
pub fn python() -> Option<PathBuf> {
    let python = workspace_dir().join(".venv/bin/python3");
    let missing = if !python.exists() {
        Some(format!("{} does not exist", python.display()))
    } else {
        match Command::new(&python)
            .args(["-c", "import iceoryx2, numpy"])
            .output()
        {
            Ok(out) if out.status.success() => None,
            Ok(out) => Some(format!(
                "{} lacks iceoryx2 or numpy: {}",
                python.display(),
                text(&out.stderr).lines().last().unwrap_or("")
            )),
            Err(e) => Some(format!("{} does not run: {e}", python.display())),
        }
    };
    match missing {
        None => Some(python),
        Some(why) => {
            cannot_run(&format!("{why}; create it with ./python/setup-venv.sh"));
            None
        }
    }
}

/// A test that cannot run here (`why`): skipped with a line saying so, except under
/// `CI=1`, where everything must run: there it fails.
pub fn cannot_run(why: &str) {
    if std::env::var("CI").is_ok_and(|v| !matches!(v.as_str(), "" | "0" | "false")) {
        panic!("CI=1 and this test cannot run: {why}");
    }
    // Straight to the descriptor: the test harness captures `eprintln!` of a passing
    // test, and a skip must be seen.
    use std::io::Write;
    let _ = writeln!(
        std::io::stderr(),
        "skipped: {why} (CI=1 makes this a failure)"
    );
}

/// Asserts that no process a run started (its `processes.json`) is still running: a
/// foreign controller has no run id on its command line for [`assert_nothing_left`].
pub fn assert_processes_gone(out: &Path) {
    let p = read_json(&out.join("processes.json"));
    for started in p["started"].as_array().expect("started list") {
        let pid = started["pid"].as_u64().expect("pid") as u32;
        assert!(
            !runtime::namespace::process_running(pid),
            "{} (pid {pid}) is still running",
            started["process"]
        );
    }
}

/// The one `controller_stats_<pid>.json` a run's controller left in `out`.
pub fn controller_stats(out: &Path) -> serde_json::Value {
    let stats: Vec<serde_json::Value> = std::fs::read_dir(out)
        .unwrap_or_else(|e| panic!("{}: {e}", out.display()))
        .flatten()
        .filter(|e| {
            e.file_name()
                .to_string_lossy()
                .starts_with("controller_stats_")
        })
        .map(|e| read_json(&e.path()))
        .collect();
    assert_eq!(
        stats.len(),
        1,
        "one controller's stats in {}",
        out.display()
    );
    stats[0].clone()
}

/// `hil run --quiet --out OUT --run-id ID ARGS...` to success (within two minutes), and
/// its `summary.json`.
pub fn run_summary(args: &[&str], out: &Path, id: &str) -> serde_json::Value {
    let out_s = out.to_string_lossy();
    let mut all: Vec<&str> = vec!["run", "--quiet", "--out", &out_s, "--run-id", id];
    all.extend_from_slice(args);
    let output = hil(&all, Duration::from_secs(120));
    assert_success(&output, &format!("hil {}", all.join(" ")));
    read_json(&out.join("summary.json"))
}

/// One lockstep run across the three processes and its in-process reference, of the
/// scenario `name` with `controller`; asserts that their metrics match bit for bit.
/// Returns the lockstep run: its summary, its directory and its run id.
pub fn lockstep_matching_in_process(
    name: &str,
    controller: &str,
) -> (serde_json::Value, TempDir, String) {
    let scenario = scenario(name);
    let scenario = scenario.to_string_lossy();
    let (offline_dir, lockstep_dir) = (TempDir::new("offline"), TempDir::new("lockstep"));
    let common = ["--scenario", &scenario, "--controller", controller];
    let offline = run_summary(
        &[&common[..], &["--mode", "offline"]].concat(),
        offline_dir.path(),
        &run_id("off"),
    );
    let id = run_id("lockstep");
    let lockstep = run_summary(
        &[&common[..], &["--mode", "lockstep"]].concat(),
        lockstep_dir.path(),
        &id,
    );
    assert_eq!(
        bit_for_bit_numbers(&offline),
        bit_for_bit_numbers(&lockstep),
        "{name}/{controller}: lockstep differs from in-process"
    );
    (lockstep, lockstep_dir, id)
}

/// The summary groups that must match bit for bit between runs (f64 values compared
/// through their JSON text, which serde_json writes shortest-roundtrip, so equal text
/// means equal bits).
pub fn bit_for_bit_numbers(summary: &serde_json::Value) -> String {
    ["tracking", "estimation", "effort", "controller_claims"]
        .iter()
        .map(|g| summary[g].to_string())
        .collect::<Vec<_>>()
        .join("|")
}

/// `hil run` arguments that let the plant hold 1000 misses before it brakes. The VM the
/// tests run on pauses a vCPU for up to tens of milliseconds now and then; tests about
/// something else than the brake tolerate that, so that a host pause does not end their
/// run in a safe stop (the paper scenario brakes after 10 misses).
pub const TOLERATE_HOST_PAUSES: [&str; 2] = ["--hold-misses", "1000"];

/// The cycles of the plant's events of `kind` in the run directory `out`.
pub fn plant_events(out: &Path, kind: &str) -> Vec<u64> {
    read_json(&out.join("plant_timing.json"))["events"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|e| e["kind"] == kind)
        .map(|e| e["cycle"].as_u64().unwrap())
        .collect()
}

/// How a measured process ended: its status, its standard error, and its peak
/// resident set (`ru_maxrss` from wait4(2), KiB).
pub struct Measured {
    pub status: ExitStatus,
    pub stderr: String,
    pub max_rss_kib: u64,
}

/// Runs `hil <args>` with its standard output discarded and measures its peak memory.
/// The process is killed (and the test fails) after `timeout`.
pub fn hil_peak_rss(args: &[&str], timeout: Duration) -> Measured {
    use std::os::unix::process::{CommandExt, ExitStatusExt};
    let scratch = TempDir::new("peak-rss");
    let stderr_path = scratch.path().join("stderr");
    let stderr = std::fs::File::create(&stderr_path).expect("create stderr file");
    // wait4 reaps it below (for its rusage), so `child` is never waited for there.
    #[expect(clippy::zombie_processes)]
    let mut child = Command::new(bin_dir().join("hil"))
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(stderr)
        .process_group(0)
        .spawn()
        .expect("spawn hil");
    let pid = child.id() as i32;
    let start = Instant::now();
    loop {
        let mut status = 0;
        // SAFETY: an all-zero rusage is a valid value for wait4 to overwrite.
        let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
        // SAFETY: wait4(2) on our own child, with valid pointers to locals.
        let rc = unsafe { libc::wait4(pid, &mut status, libc::WNOHANG, &mut usage) };
        assert!(rc >= 0, "wait4 failed: {}", std::io::Error::last_os_error());
        if rc == pid {
            // Reaped here: `child` is not waited for again.
            drop(child);
            return Measured {
                status: ExitStatus::from_raw(status),
                stderr: std::fs::read_to_string(&stderr_path).unwrap_or_default(),
                max_rss_kib: usage.ru_maxrss as u64,
            };
        }
        if start.elapsed() > timeout {
            kill_group(pid);
            let _ = child.wait();
            panic!("hil {args:?} did not finish within {timeout:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}
