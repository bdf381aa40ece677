//! What another local user can do to a run: make or truncate its shared-memory files,
//! plant links in its output directory, own the iceoryx2 root, or run with an id that
//! is a prefix of a live run's (docs/ARCHITECTURE.md, "Run namespaces" and "The run
//! directory"). The second user is uid 65534 (`nobody`) through `setpriv`; as another
//! user than root these tests are skipped with one line (under `CI=1` they fail).

use hil_tests::*;
use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::Duration;

const LONG: Duration = Duration::from_secs(120);
/// What a refusal may take: far beyond it is a hang.
const REFUSAL: Duration = Duration::from_secs(60);
const NOBODY: u32 = 65534;

/// Whether this test can act as root and as a second user; says why not otherwise.
fn second_user() -> bool {
    // SAFETY: geteuid(2) cannot fail.
    if unsafe { libc::geteuid() } != 0 {
        cannot_run("needs root, to act as a second user (uid 65534)");
        return false;
    }
    let works = Command::new("setpriv")
        .args([
            &format!("--reuid={NOBODY}"),
            &format!("--regid={NOBODY}"),
            "--clear-groups",
            "true",
        ])
        .status()
        .is_ok_and(|s| s.success());
    if !works {
        cannot_run("setpriv cannot switch to uid 65534");
    }
    works
}

/// Runs `program args...` as the second user.
fn as_nobody(program: &str, args: &[&str]) -> Output {
    let output = Command::new("setpriv")
        .args([
            &format!("--reuid={NOBODY}"),
            &format!("--regid={NOBODY}"),
            "--clear-groups",
            program,
        ])
        .args(args)
        .output()
        .expect("run setpriv");
    assert_success(
        &output,
        &format!("{program} {} as uid {NOBODY}", args.join(" ")),
    );
    output
}

/// The one error line of a failed command, after checking it failed and said one line.
fn one_error_line(out: &Output, what: &str) -> String {
    assert!(
        !out.status.success(),
        "{what} succeeded:\nstdout:\n{}\nstderr:\n{}",
        text(&out.stdout),
        text(&out.stderr)
    );
    let stderr = text(&out.stderr);
    let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "{what}: not one line:\n{stderr}");
    lines[0].to_string()
}

fn lockstep_args(id: &str, out: &Path, extra: &[&str]) -> Vec<String> {
    let mut args = run_args(id, out, "0.2", &["--mode", "lockstep"]);
    args.extend(extra.iter().map(|s| s.to_string()));
    args
}

fn hil_run(args: &[String], env: &[(&str, &str)], timeout: Duration) -> Output {
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    spawn_with_env("hil", &args, env).wait_output(timeout)
}

/// The name iceoryx2 gives the per-prefix management file of run `id` in `/dev/shm`:
/// read off a live lockstep run of another id (the name is the prefix and a fixed tail).
fn global_mgmt_name(id: &str) -> String {
    let probe = run_id("mgmt-probe");
    let dir = TempDir::new("mgmt-probe");
    let run = spawn(
        "hil",
        &{
            let args = run_args(&probe, dir.path(), "600", &["--mode", "lockstep"]);
            args.iter().map(|s| s.to_string()).collect::<Vec<_>>()
        }
        .iter()
        .map(String::as_str)
        .collect::<Vec<_>>(),
    );
    let start = std::time::Instant::now();
    let name = loop {
        if let Some(path) = shared_memory_of(&probe)
            .into_iter()
            .find(|p| p.to_string_lossy().ends_with(".global_mgmt"))
        {
            break path.file_name().unwrap().to_string_lossy().into_owned();
        }
        assert!(
            start.elapsed() < LONG,
            "the probe run made no management file"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    kill_group(run.pgid);
    drop(run);
    let cleaned = hil(&["clean", "--prefix", &probe], LONG);
    assert_success(&cleaned, "hil clean of the probe run");
    let tail = name
        .strip_prefix(&format!("hil_{probe}_"))
        .expect("the management file starts with the run's prefix");
    format!("hil_{id}_{tail}")
}

/// Removes this test's own file in `/dev/shm` when dropped.
struct ShmFile(PathBuf);

impl Drop for ShmFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

#[test]
fn another_users_file_in_a_run_namespace_is_refused_in_one_line_not_a_hang() {
    if !second_user() {
        return;
    }
    let id = run_id("foreign-mgmt");
    let path = Path::new("/dev/shm").join(global_mgmt_name(&id));
    let _file = ShmFile(path.clone());
    as_nobody("touch", &[&path.to_string_lossy()]);
    assert_eq!(std::fs::metadata(&path).unwrap().uid(), NOBODY);
    let dir = TempDir::new("foreign-mgmt");
    let out = hil_run(&lockstep_args(&id, dir.path(), &[]), &[], REFUSAL);
    let line = one_error_line(&out, "a run in a namespace with another user's file");
    assert!(
        line.contains(&path.to_string_lossy().into_owned()),
        "{line}"
    );
    assert!(line.contains(&format!("uid {NOBODY}")), "{line}");
    assert!(
        processes_mentioning(&id).is_empty(),
        "something was started"
    );
}

#[test]
fn an_empty_management_file_ends_node_creation_within_its_bound_naming_the_file() {
    let id = run_id("empty-mgmt");
    let path = Path::new("/dev/shm").join(global_mgmt_name(&id));
    let empty = ShmFile(path.clone());
    std::fs::File::create(&path).unwrap();
    let dir = TempDir::new("empty-mgmt");
    let out = hil_run(
        &lockstep_args(&id, dir.path(), &[]),
        &[("HIL_IOX_STALL_S", "2")],
        REFUSAL,
    );
    let stderr = text(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    assert!(
        stderr.contains(&format!("{} is empty", path.display())),
        "{stderr}"
    );
    assert!(stderr.contains("did not finish within 2.0 s"), "{stderr}");
    assert!(processes_mentioning(&id).is_empty(), "something is left");
    // What the stalled node creation made is a killed run's: `hil clean` removes it.
    drop(empty);
    let cleaned = hil(&["clean", "--run", &id], LONG);
    assert_success(&cleaned, "hil clean of the stalled run");
    assert_nothing_left(&id);
}

#[test]
fn an_iceoryx2_root_of_another_user_is_refused_in_one_line() {
    if !second_user() {
        return;
    }
    let base = TempDir::new("foreign-root");
    let root = base.path().join("iceoryx2");
    std::fs::create_dir(&root).unwrap();
    std::os::unix::fs::chown(&root, Some(NOBODY), Some(NOBODY)).unwrap();
    std::fs::set_permissions(&root, std::fs::Permissions::from_mode(0o755)).unwrap();
    let id = run_id("foreign-root");
    let out_dir = base.path().join("out");
    let root_s = root.to_string_lossy().into_owned();
    let out = hil_run(
        &lockstep_args(&id, &out_dir, &[]),
        &[("HIL_IOX_ROOT", &root_s)],
        REFUSAL,
    );
    let line = one_error_line(&out, "a run in another user's iceoryx2 root");
    assert!(line.contains(&root_s), "{line}");
    assert!(line.contains(&format!("uid {NOBODY}")), "{line}");
    // Nothing was made in it.
    assert_eq!(std::fs::read_dir(&root).unwrap().count(), 0);
}

#[test]
fn an_out_directory_of_another_user_is_refused_and_no_link_in_it_is_followed() {
    if !second_user() {
        return;
    }
    let base = TempDir::new("foreign-out");
    let victim = base.path().join("victim");
    std::fs::write(&victim, b"keep").unwrap();
    std::fs::set_permissions(&victim, std::fs::Permissions::from_mode(0o644)).unwrap();
    let theirs = base.path().join("theirs");
    std::fs::create_dir(&theirs).unwrap();
    std::fs::set_permissions(&theirs, std::fs::Permissions::from_mode(0o777)).unwrap();
    for name in [
        "summary.json",
        "scenario.toml",
        ".write-test",
        "tracking.png",
    ] {
        as_nobody(
            "ln",
            &[
                "-s",
                &victim.to_string_lossy(),
                &theirs.join(name).to_string_lossy(),
            ],
        );
    }
    std::os::unix::fs::chown(&theirs, Some(NOBODY), Some(NOBODY)).unwrap();
    let id = run_id("foreign-out");
    let args = run_args(&id, &theirs, "0.2", &["--mode", "offline"]);
    let out = hil_run(&args, &[], REFUSAL);
    let line = one_error_line(&out, "a run into another user's directory");
    assert!(line.contains(&format!("belongs to uid {NOBODY}")), "{line}");
    assert_eq!(std::fs::read(&victim).unwrap(), b"keep");
    assert_eq!(victim.metadata().unwrap().mode() & 0o777, 0o644);
}

#[test]
fn links_in_an_own_out_directory_are_replaced_by_overwrite_never_followed() {
    let base = TempDir::new("links-out");
    let victim = base.path().join("victim");
    std::fs::write(&victim, b"keep").unwrap();
    std::fs::set_permissions(&victim, std::fs::Permissions::from_mode(0o644)).unwrap();
    let out_dir = base.path().join("out");
    std::fs::create_dir(&out_dir).unwrap();
    std::fs::set_permissions(&out_dir, std::fs::Permissions::from_mode(0o750)).unwrap();
    let names = [
        "summary.json",
        "scenario.toml",
        "monitor.log",
        "plant.log",
        "recording-0.bin",
        "processes.json",
        "plant_timing.json",
        "tracking.png",
    ];
    for name in names {
        std::os::unix::fs::symlink(&victim, out_dir.join(name)).unwrap();
    }
    let id = run_id("links-out");
    let refused = hil_run(&lockstep_args(&id, &out_dir, &[]), &[], LONG);
    let line = one_error_line(&refused, "a run into a non-empty directory");
    assert!(line.contains("is not empty"), "{line}");
    assert!(line.contains("--overwrite"), "{line}");

    let id = run_id("links-out");
    let out = hil_run(&lockstep_args(&id, &out_dir, &["--overwrite"]), &[], LONG);
    assert_success(&out, "the run with --overwrite");
    assert_eq!(std::fs::read(&victim).unwrap(), b"keep");
    assert_eq!(victim.metadata().unwrap().mode() & 0o777, 0o644);
    for name in names {
        let meta = out_dir.join(name).symlink_metadata().unwrap();
        assert!(meta.is_file(), "{name} is not a file the run wrote");
        assert_eq!(meta.mode() & 0o077, 0, "{name}: {:o}", meta.mode());
    }
    let dir_mode = out_dir.metadata().unwrap().mode() & 0o777;
    assert_eq!(dir_mode, 0o750, "the directory's mode was changed");
}

/// The pids `processes.json` in `out` names as started.
fn started_pids(out: &Path) -> Vec<u64> {
    read_json(&out.join("processes.json"))["started"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["pid"].as_u64().unwrap())
        .collect()
}

#[test]
fn a_reused_out_directory_is_refused_and_overwrite_leaves_one_run_in_it() {
    let base = TempDir::new("reuse-out");
    let out_dir = base.path().join("out");
    let first = hil_run(&lockstep_args(&run_id("reuse"), &out_dir, &[]), &[], LONG);
    assert_success(&first, "the first run");
    assert_eq!(out_dir.metadata().unwrap().mode() & 0o777, 0o700);
    let first_pids = started_pids(&out_dir);
    std::fs::set_permissions(&out_dir, std::fs::Permissions::from_mode(0o755)).unwrap();

    let again = hil_run(&lockstep_args(&run_id("reuse"), &out_dir, &[]), &[], LONG);
    let line = one_error_line(&again, "a second run into the same directory");
    assert!(line.contains("--overwrite"), "{line}");

    let id = run_id("reuse");
    let replaced = hil_run(&lockstep_args(&id, &out_dir, &["--overwrite"]), &[], LONG);
    assert_success(&replaced, "the run with --overwrite");
    assert!(out_dir.join("recording-0.bin").exists());
    assert!(
        !out_dir.join("recording-1.bin").exists(),
        "two runs mixed in one directory"
    );
    assert_ne!(
        started_pids(&out_dir),
        first_pids,
        "processes.json is not the last run's"
    );
    assert_eq!(out_dir.metadata().unwrap().mode() & 0o777, 0o755);

    // A directory with files no run writes is not a run's: --overwrite refuses it.
    std::fs::write(out_dir.join("notes.txt"), b"mine").unwrap();
    let foreign = hil_run(
        &lockstep_args(&run_id("reuse"), &out_dir, &["--overwrite"]),
        &[],
        LONG,
    );
    let line = one_error_line(&foreign, "--overwrite of a directory with other files");
    assert!(line.contains("notes.txt"), "{line}");
    assert_eq!(std::fs::read(out_dir.join("notes.txt")).unwrap(), b"mine");
    assert!(
        out_dir.join("summary.json").exists(),
        "the old run was removed"
    );
}

#[test]
fn a_run_whose_id_is_a_prefix_of_a_live_run_s_id_leaves_the_live_run_alone() {
    let _rt = realtime_lock();
    let short = run_id("iso");
    let long = format!("{short}_y");
    let (dir_long, dir_short) = (TempDir::new("iso-long"), TempDir::new("iso-short"));
    let live = spawn(
        "hil",
        &run_args(
            &long,
            dir_long.path(),
            "10",
            &[
                &TOLERATE_HOST_PAUSES[..],
                &[
                    "--fault",
                    "kill:controller@5",
                    "--fault",
                    "restart:controller@6",
                ],
            ]
            .concat(),
        )
        .iter()
        .map(String::as_str)
        .collect::<Vec<_>>(),
    );
    wait_for_plant(&long);
    let start = std::time::Instant::now();
    while shared_memory_of(&long)
        .iter()
        .filter(|p| p.starts_with("/dev/shm"))
        .count()
        < 5
    {
        assert!(
            start.elapsed() < LONG,
            "the live run never made its segments"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let before: Vec<PathBuf> = shared_memory_of(&long)
        .into_iter()
        .filter(|p| p.starts_with("/dev/shm"))
        .collect();
    let short_run = hil_run(&lockstep_args(&short, dir_short.path(), &[]), &[], LONG);
    assert_success(&short_run, "the run with the shorter id");
    assert!(
        !processes_mentioning(&long).is_empty(),
        "the live run ended before the shorter id's run did: the test proves nothing"
    );
    let gone: Vec<&PathBuf> = before.iter().filter(|p| !p.exists()).collect();
    assert!(
        gone.is_empty(),
        "the shorter id's run removed the live run's files: {gone:?}"
    );
    let out = live.wait_output(LONG);
    assert_success(&out, "the live run with a restarted controller");
    let restarts = read_json(&dir_long.path().join("processes.json"))["started"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|s| s["process"] == "controller")
        .count();
    assert_eq!(restarts, 2, "the controller was not restarted");
    assert_nothing_left(&long);
    assert_nothing_left(&short);
}
