//! Two "hosts" on one machine for the benchmark: two network namespaces joined by a
//! veth pair, each side of a two-host run in its own namespace with its own iceoryx2
//! tag ([`runtime::namespace::HOST_TAG_ENV`]), so the sides meet only through the
//! bridges and the link. Needs root and `ip` (iproute2). Everything is removed when
//! the pair is dropped: the processes inside, the namespaces and with them the veth.

use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// The plant side's and the controller side's addresses on the veth pair (link-local).
pub const PLANT_ADDR: &str = "169.254.72.1";
pub const CONTROLLER_ADDR: &str = "169.254.72.2";
pub const PORT: u16 = 7447;

fn ip(args: &[&str]) -> Result<()> {
    let out = Command::new("ip")
        .args(args)
        .output()
        .context("cannot run ip (apt-get install iproute2)")?;
    if !out.status.success() {
        bail!(
            "ip {} failed: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    Ok(())
}

/// Whether this machine can make the pair: root, and `ip` installed.
pub fn available() -> Result<(), String> {
    // SAFETY: geteuid(2) cannot fail.
    if unsafe { libc::geteuid() } != 0 {
        return Err("needs root (network namespaces)".into());
    }
    if Command::new("ip")
        .arg("-V")
        .output()
        .map_or(true, |o| !o.status.success())
    {
        return Err("needs iproute2 (`ip`)".into());
    }
    Ok(())
}

/// Two namespaces and the veth between them.
pub struct NetnsPair {
    pub plant_ns: String,
    pub controller_ns: String,
}

impl NetnsPair {
    pub fn create() -> Result<NetnsPair> {
        let tag = std::process::id() % 100_000;
        let pair = NetnsPair {
            plant_ns: format!("hilbp{tag}"),
            controller_ns: format!("hilbc{tag}"),
        };
        let (veth_p, veth_c) = (format!("hbp{tag}"), format!("hbc{tag}"));
        ip(&["netns", "add", &pair.plant_ns])?;
        ip(&["netns", "add", &pair.controller_ns])?;
        ip(&[
            "link", "add", &veth_p, "type", "veth", "peer", "name", &veth_c,
        ])?;
        ip(&["link", "set", &veth_p, "netns", &pair.plant_ns])?;
        ip(&["link", "set", &veth_c, "netns", &pair.controller_ns])?;
        for (ns, dev, addr) in [
            (&pair.plant_ns, &veth_p, PLANT_ADDR),
            (&pair.controller_ns, &veth_c, CONTROLLER_ADDR),
        ] {
            ip(&["-n", ns, "addr", "add", &format!("{addr}/30"), "dev", dev])?;
            ip(&["-n", ns, "link", "set", dev, "up"])?;
            ip(&["-n", ns, "link", "set", "lo", "up"])?;
        }
        Ok(pair)
    }

    /// Runs `hil run` on both sides to their end: `args` are both sides' options
    /// (scenario, controller, duration, ...), each side's output goes to its own
    /// directory and log.
    pub fn run(
        &self,
        hil: &Path,
        run_id: &str,
        outs: (&Path, &Path),
        args: &[String],
        timeout: Duration,
    ) -> Result<()> {
        let endpoint = format!("tcp/{PLANT_ADDR}:{PORT}");
        let spawn = |name, ns: &str, tag: &str, out: &Path, role: &[&str]| -> Result<Side> {
            // The side's own log goes beside its run directory, which `hil run` wants empty
            // or, with --overwrite, holding only an earlier run of this row.
            let log = out.with_file_name(format!(
                "{}.hil.log",
                out.file_name().unwrap_or_default().to_string_lossy()
            ));
            if let Some(parent) = log.parent() {
                std::fs::create_dir_all(parent)?;
            }
            let _ = std::fs::remove_file(&log);
            let file = runtime::out_file::create_new(&log)?;
            let child = Command::new("ip")
                .args(["netns", "exec", ns])
                .arg(hil)
                .args(["run", "--quiet", "--overwrite", "--run-id", run_id, "--out"])
                .arg(out)
                .args(role)
                .args(args)
                .env(runtime::namespace::HOST_TAG_ENV, tag)
                .stdin(Stdio::null())
                .stdout(file.try_clone()?)
                .stderr(file)
                .spawn()
                .context("cannot start hil in a network namespace")?;
            Ok(Side { name, child, log })
        };
        let sides = vec![
            spawn(
                "plant side",
                &self.plant_ns,
                "p",
                outs.0,
                &["--role", "plant", "--listen", &endpoint],
            )?,
            spawn(
                "controller side",
                &self.controller_ns,
                "c",
                outs.1,
                &["--role", "controller", "--connect", &endpoint],
            )?,
        ];
        wait_all(sides, timeout)
    }
}

/// One side of a two-namespace run: its `hil run` and the log it writes.
struct Side {
    name: &'static str,
    child: Child,
    log: PathBuf,
}

/// How long the other side may take to end after one side failed: it usually fails
/// too, later and for a reason that follows from the first (a monitor that heard no
/// plant because the other host's bridge refused to start).
const AFTER_FAILURE: Duration = Duration::from_secs(3);

/// Waits for every side to end. A side that fails is reported with the last line of its
/// log, the first to fail first: its reason is the cause, the others' follow from it.
/// Sides still running after a failure (and [`AFTER_FAILURE`]) or at `timeout` are
/// killed.
fn wait_all(sides: Vec<Side>, timeout: Duration) -> Result<()> {
    let start = Instant::now();
    let mut sides = Guard(sides);
    let mut ended = vec![false; sides.0.len()];
    let mut failures: Vec<String> = Vec::new();
    let mut first_failure: Option<Instant> = None;
    while ended.contains(&false) {
        for (side, ended) in sides.0.iter_mut().zip(&mut ended) {
            if *ended {
                continue;
            }
            if let Some(status) = side.child.try_wait()? {
                *ended = true;
                // A run that ended in a safe stop (exit 3) ran to its end: its misses are
                // the result, as in a single-host row.
                if !(status.success() || status.code() == Some(3)) {
                    let text = std::fs::read_to_string(&side.log).unwrap_or_default();
                    let line = text.lines().rev().find(|l| !l.trim().is_empty());
                    failures.push(format!("{} ({status}): {}", side.name, line.unwrap_or("")));
                    first_failure.get_or_insert_with(Instant::now);
                }
            }
        }
        if first_failure.is_some_and(|t| t.elapsed() > AFTER_FAILURE) {
            break;
        }
        if start.elapsed() > timeout {
            bail!("the two-namespace run did not end within {timeout:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    if !failures.is_empty() {
        bail!("the two-namespace run failed: {}", failures.join("; then "));
    }
    sides.0.clear();
    Ok(())
}

/// Kills what is still running when a run fails.
struct Guard(Vec<Side>);

impl Drop for Guard {
    fn drop(&mut self) {
        for side in &mut self.0 {
            let _ = side.child.kill();
            let _ = side.child.wait();
        }
    }
}

impl Drop for NetnsPair {
    fn drop(&mut self) {
        for ns in [&self.plant_ns, &self.controller_ns] {
            if let Ok(out) = Command::new("ip").args(["netns", "pids", ns]).output() {
                for pid in String::from_utf8_lossy(&out.stdout).split_whitespace() {
                    if let Ok(pid) = pid.parse::<i32>() {
                        // SAFETY: kill(2) on a process inside this pair's own namespace.
                        unsafe { libc::kill(pid, libc::SIGKILL) };
                    }
                }
            }
            let _ = Command::new("ip").args(["netns", "del", ns]).status();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn side(name: &'static str, dir: &Path, script: &str) -> Side {
        let log = dir.join(format!("{}.log", name.replace(' ', "_")));
        let child = Command::new("sh")
            .args(["-c", script])
            .stdout(std::fs::File::create(&log).unwrap())
            .spawn()
            .unwrap();
        Side { name, child, log }
    }

    #[test]
    fn the_side_that_failed_first_is_named_first_with_its_reason() {
        // Seen: a controller host whose bridge spoke another contract failed at once;
        // the plant host's monitor gave up 15 s later, and only its line was reported.
        let dir = std::env::temp_dir().join(format!("hil-netns-wait-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let sides = vec![
            side(
                "plant side",
                &dir,
                "sleep 1; echo 'monitor: no data from a plant within 15.0 s'; exit 1",
            ),
            side(
                "controller side",
                &dir,
                "echo 'hil: bridge (pid 7) speaks contract version 3; this hil speaks 4'; exit 1",
            ),
        ];
        let error = wait_all(sides, Duration::from_secs(30))
            .unwrap_err()
            .to_string();
        let contract = error.find("controller side (exit status: 1): hil: bridge");
        let monitor = error.find("plant side (exit status: 1): monitor: no data");
        assert!(
            contract.is_some() && monitor.is_some() && contract < monitor,
            "{error}"
        );

        // A side still running long after the other failed is stopped, not waited for.
        let sides = vec![
            side("plant side", &dir, "exec sleep 60"),
            side("controller side", &dir, "echo 'refused'; exit 2"),
        ];
        let start = Instant::now();
        let error = wait_all(sides, Duration::from_secs(30))
            .unwrap_err()
            .to_string();
        assert!(
            error.ends_with("controller side (exit status: 2): refused"),
            "{error}"
        );
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "waited for the live side"
        );

        // Both sides ending well, or in a safe stop (exit 3), is success.
        let sides = vec![
            side("plant side", &dir, "exit 3"),
            side("controller side", &dir, "exit 0"),
        ];
        wait_all(sides, Duration::from_secs(30)).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
