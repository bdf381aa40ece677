//! Two "hosts" on one machine: two network namespaces joined by a veth pair, each side
//! with its own iceoryx2 tag (namespaces do not separate `/dev/shm`). Everything a test
//! makes is removed when it is dropped, also when the test panics: the processes in
//! both namespaces are killed, the namespaces (and with them the veth pair and any
//! nftables rule or qdisc inside) deleted, and the run's shared memory on both sides
//! removed.

#![allow(dead_code, unused_imports)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

pub use hil_tests::{TempDir, read_json, realtime_lock, scenario, text};

/// Address of each side on the veth pair: link-local, reachable only inside the pair.
pub const PLANT_ADDR: &str = "169.254.71.1";
pub const CONTROLLER_ADDR: &str = "169.254.71.2";
pub const PORT: u16 = 7447;

/// The directory of the binaries: cargo builds this package's `hil-bridge` for its
/// tests into the same target directory as the main workspace's binaries (a nested
/// `cargo build` would resolve other features and rebuild zenoh).
pub fn bin_dir() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = hil_tests::bin_dir().to_path_buf();
        let bridge = Path::new(env!("CARGO_BIN_EXE_hil-bridge"));
        assert!(
            bridge.parent() == Some(dir.as_path()),
            "hil-bridge was built in {}, not beside the other binaries in {}: pass \
             --target-dir target",
            bridge.display(),
            dir.display()
        );
        dir
    })
}

fn ip(args: &[&str]) {
    let out = Command::new("ip").args(args).output().expect("run ip");
    assert!(
        out.status.success(),
        "ip {} failed: {}",
        args.join(" "),
        text(&out.stderr)
    );
}

/// A unique short name (interface names have at most 15 characters).
fn unique(prefix: &str) -> String {
    static N: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let n = N.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    format!("{prefix}{}{n}", std::process::id() % 100_000)
}

/// The two hosts of one test, and the run they share.
pub struct Hosts {
    pub plant_ns: String,
    pub controller_ns: String,
    pub run_id: String,
    /// Extra environment of the controller host's processes.
    pub controller_env: Vec<(String, String)>,
    children: Vec<(Child, i32)>,
}

impl Hosts {
    pub fn new(test: &str) -> Hosts {
        let plant_ns = unique("hilp");
        let controller_ns = unique("hilc");
        let (veth_p, veth_c) = (unique("hvp"), unique("hvc"));
        let hosts = Hosts {
            plant_ns: plant_ns.clone(),
            controller_ns: controller_ns.clone(),
            run_id: hil_tests::run_id(test),
            controller_env: Vec::new(),
            children: Vec::new(),
        };
        ip(&["netns", "add", &plant_ns]);
        ip(&["netns", "add", &controller_ns]);
        ip(&[
            "link", "add", &veth_p, "type", "veth", "peer", "name", &veth_c,
        ]);
        ip(&["link", "set", &veth_p, "netns", &plant_ns]);
        ip(&["link", "set", &veth_c, "netns", &controller_ns]);
        for (ns, dev, addr) in [
            (&plant_ns, &veth_p, PLANT_ADDR),
            (&controller_ns, &veth_c, CONTROLLER_ADDR),
        ] {
            ip(&["-n", ns, "addr", "add", &format!("{addr}/30"), "dev", dev]);
            ip(&["-n", ns, "link", "set", dev, "up"]);
            ip(&["-n", ns, "link", "set", "lo", "up"]);
        }
        hosts
    }

    /// Starts `hil run ARGS` on one host: inside its namespace, with its iceoryx2 tag.
    pub fn spawn_hil(&mut self, plant_side: bool, args: &[String]) -> usize {
        use std::os::unix::process::CommandExt;
        let (ns, tag) = if plant_side {
            (&self.plant_ns, "p")
        } else {
            (&self.controller_ns, "c")
        };
        let log = std::env::temp_dir().join(format!("{}-{tag}.log", self.run_id));
        let file = std::fs::File::create(&log).expect("create log");
        let env = if plant_side {
            Vec::new()
        } else {
            self.controller_env.clone()
        };
        let child = Command::new("ip")
            .args(["netns", "exec", ns])
            .arg(bin_dir().join("hil"))
            .args(args)
            .envs(env)
            .env("HIL_IOX_TAG", tag)
            .current_dir(hil_tests::workspace_dir())
            .process_group(0)
            .stdin(Stdio::null())
            .stdout(file.try_clone().expect("log"))
            .stderr(file)
            .spawn()
            .expect("start hil in a namespace");
        let pgid = child.id() as i32;
        self.children.push((child, pgid));
        self.children.len() - 1
    }

    /// Waits for child `i` (at most `timeout`), returning its status and output.
    pub fn wait(&mut self, i: usize, timeout: Duration, plant_side: bool) -> Output {
        let start = Instant::now();
        let tag = if plant_side { "p" } else { "c" };
        let log = std::env::temp_dir().join(format!("{}-{tag}.log", self.run_id));
        let status = loop {
            if let Some(status) = self.children[i].0.try_wait().expect("try_wait") {
                break status;
            }
            if start.elapsed() > timeout {
                hil_tests::kill_group(self.children[i].1);
                panic!(
                    "hil ({tag}) did not finish within {timeout:?}:\n{}",
                    std::fs::read_to_string(&log).unwrap_or_default()
                );
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        let output = std::fs::read(&log).unwrap_or_default();
        let _ = std::fs::remove_file(&log);
        Output {
            status,
            stdout: output,
            stderr: Vec::new(),
        }
    }

    /// `hil run` arguments of one side: the run, its output, the role and its endpoint.
    pub fn side_args(
        &self,
        out: &Path,
        plant_side: bool,
        endpoint: &str,
        extra: &[&str],
    ) -> Vec<String> {
        let (role, flag) = if plant_side {
            ("plant", "--listen")
        } else {
            ("controller", "--connect")
        };
        let mut a: Vec<String> = ["run", "--quiet", "--run-id", &self.run_id, "--out"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        a.push(out.to_string_lossy().into_owned());
        a.extend(["--role", role, flag, endpoint].map(String::from));
        a.extend(extra.iter().map(|s| s.to_string()));
        a
    }

    /// Runs both sides of one run to their end over `proto` (`tcp` or `udp`): `common`
    /// are both sides' extra arguments of `hil run`, `plant` and `controller` each
    /// side's own. Returns both outputs.
    #[allow(clippy::too_many_arguments)]
    pub fn run(
        &mut self,
        proto: &str,
        out_plant: &Path,
        out_controller: &Path,
        common: &[&str],
        plant: &[&str],
        controller: &[&str],
        timeout: Duration,
    ) -> (Output, Output) {
        let endpoint = format!("{proto}/{PLANT_ADDR}:{PORT}");
        let args = |out: &Path, role: &str, flag: &str, extra: &[&str]| {
            let mut a: Vec<String> = ["run", "--quiet", "--run-id", &self.run_id, "--out"]
                .iter()
                .map(|s| s.to_string())
                .collect();
            a.push(out.to_string_lossy().into_owned());
            a.extend(["--role", role, flag, &endpoint, "--peer-timeout", "30"].map(String::from));
            a.extend(common.iter().map(|s| s.to_string()));
            a.extend(extra.iter().map(|s| s.to_string()));
            a
        };
        let p = args(out_plant, "plant", "--listen", plant);
        let c = args(out_controller, "controller", "--connect", controller);
        let ip = self.spawn_hil(true, &p);
        let ic = self.spawn_hil(false, &c);
        let plant_out = self.wait(ip, timeout, true);
        if !plant_out.status.success() {
            // A plant host that failed (a refused flag, a missing tool) says why; its
            // controller host would only wait out its peer timeout.
            hil_tests::kill_group(self.children[ic].1);
        }
        let controller_out = self.wait(ic, Duration::from_secs(30), false);
        (plant_out, controller_out)
    }

    /// Asserts that neither side left a process or shared memory behind.
    pub fn assert_nothing_left(&self) {
        for tag in ["p", "c"] {
            let files = runtime::namespace::run_files(&format!("{}_{tag}", self.run_id));
            assert!(files.is_empty(), "shared memory left ({tag}): {files:?}");
        }
        let left = hil_tests::processes_mentioning(&self.run_id);
        assert!(left.is_empty(), "processes left: {left:?}");
    }
}

impl Drop for Hosts {
    fn drop(&mut self) {
        for (child, pgid) in &mut self.children {
            hil_tests::kill_group(*pgid);
            let _ = child.wait();
        }
        for ns in [&self.plant_ns, &self.controller_ns] {
            // Whatever still runs inside (a grandchild that left the group).
            if let Ok(out) = Command::new("ip").args(["netns", "pids", ns]).output() {
                for pid in text(&out.stdout).split_whitespace() {
                    if let Ok(pid) = pid.parse::<i32>() {
                        // SAFETY: kill(2) on a process inside this test's own namespace.
                        unsafe { libc::kill(pid, libc::SIGKILL) };
                    }
                }
            }
            let _ = Command::new("ip").args(["netns", "del", ns]).status();
        }
        for tag in ["p", "c"] {
            let id = format!("{}_{tag}", self.run_id);
            let _ = runtime::namespace::remove_dead_nodes(&id);
            let _ = runtime::namespace::remove_run_files(&id);
        }
    }
}

/// Asserts a process succeeded, printing its output otherwise.
pub fn assert_ok(out: &Output, what: &str) {
    assert!(
        out.status.success(),
        "{what} failed ({}):\n{}",
        out.status,
        text(&out.stdout)
    );
}
