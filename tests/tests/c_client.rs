//! Controllers in C and C++ on the client library (crates/client, examples/c,
//! examples/cpp), built here with the system compilers against the checked-in headers
//! and the built library, in the loop as `hil run --controller-cmd`. Skipped, saying
//! why, without `cc` (under `CI=1` that fails); the C++ one without `c++`.

use hil_tests::c_build::{build, found};
use hil_tests::*;
use std::path::Path;
use std::time::Duration;

const LONG: Duration = Duration::from_secs(240);

/// `hil run --quiet --run-id ID --out DIR args...` to success.
fn hil_run(test: &str, out: &Path, args: &[&str]) -> String {
    let id = run_id(test);
    let dir = out.to_string_lossy();
    let mut all = vec!["run", "--quiet", "--run-id", &id, "--out", &dir];
    all.extend_from_slice(args);
    let output = hil(&all, LONG);
    assert_success(&output, &format!("hil {}", all.join(" ")));
    assert_nothing_left(&id);
    assert_processes_gone(out);
    id
}

/// (cycle, u, dhat) of every recorded cycle, the bits of each number.
fn recorded(out: &Path) -> Vec<(u64, Vec<u64>, Vec<u64>)> {
    let bits = |x: &[f64; 7]| x.iter().map(|v| v.to_bits()).collect();
    monitor::read_recording_status(out.join("recording-0.bin"))
        .expect("recording")
        .cycles()
        .iter()
        .map(|r| (r.cycle, bits(&r.u), bits(&r.dhat)))
        .collect()
}

/// The C `smdob` (and the C++ one, with `c++`) in lockstep gives the built-in `smdob`'s
/// run bit for bit on both paper scenarios: every cycle's torque and estimate, and the
/// summary's numbers; the C `pd` the built-in `pd`'s on the one-link arm.
#[test]
fn c_and_cpp_controllers_reproduce_the_builtin_ones_in_lockstep() {
    if !found("cc") {
        return cannot_run("no `cc` to build examples/c with");
    }
    let _rt = realtime_lock();
    let bin = TempDir::new("c-bin");
    let mut foreign = vec![
        ("smdob", build("cc", "examples/c/smdob.c", bin.path())),
        ("pd", build("cc", "examples/c/pd.c", bin.path())),
    ];
    if found("c++") {
        let exe = build("c++", "examples/cpp/smdob.cpp", bin.path());
        foreign.push(("smdob", exe));
    } else {
        eprintln!("skipped the C++ example: no `c++`");
    }
    for name in ["one_link", "two_link"] {
        let scenario = scenario(name);
        let scenario = scenario.to_string_lossy();
        let common = ["--scenario", &scenario, "--mode", "lockstep"];
        for builtin in ["smdob", "pd"] {
            if builtin == "pd" && name == "two_link" {
                continue;
            }
            let reference = TempDir::new("c-ref");
            hil_run(
                "c-ref",
                reference.path(),
                &[&common[..], &["--controller", builtin]].concat(),
            );
            let expected = recorded(reference.path());
            let cycles = read_json(&reference.path().join("summary.json"))["cycles"].clone();
            assert!(expected.len() > 1000, "{name}: {} cycles", expected.len());
            for (_, exe) in foreign.iter().filter(|(law, _)| *law == builtin) {
                let what = format!("{name} {}", exe.display());
                let dir = TempDir::new("c-run");
                let command = exe.to_string_lossy();
                hil_run(
                    "c-run",
                    dir.path(),
                    &[&common[..], &["--controller-cmd", &command]].concat(),
                );
                let got = recorded(dir.path());
                assert_eq!(got.len(), expected.len(), "{what}: cycles recorded");
                if let Some(k) = (0..got.len()).find(|&k| got[k] != expected[k]) {
                    panic!(
                        "{what}: cycle {k} differs: {:?} vs {:?}",
                        got[k], expected[k]
                    );
                }
                let (a, b) = (
                    read_json(&reference.path().join("summary.json")),
                    read_json(&dir.path().join("summary.json")),
                );
                assert_eq!(bit_for_bit_numbers(&a), bit_for_bit_numbers(&b), "{what}");
                assert_eq!(b["recording"]["lost"], 0, "{what}");
                let stats = controller_stats(dir.path());
                assert_eq!(stats["answered"], cycles, "{what}: states answered");
                assert_eq!(stats["end"], "run ended", "{what}");
                println!("{what}: {} cycles bit for bit", got.len());
            }
        }
    }
}

/// The C `smdob` in real time at 1 kHz for 2 s: the run ends normally, every cycle is
/// recorded, and the controller answered states up to the run's cycle count.
#[test]
fn the_c_smdob_runs_in_real_time_to_the_end() {
    if !found("cc") {
        return cannot_run("no `cc` to build examples/c with");
    }
    let _rt = realtime_lock();
    let bin = TempDir::new("c-rt-bin");
    let exe = build("cc", "examples/c/smdob.c", bin.path());
    let dir = TempDir::new("c-rt");
    let command = exe.to_string_lossy();
    hil_run(
        "c-rt",
        dir.path(),
        &[
            &TOLERATE_HOST_PAUSES[..],
            &[
                "--mode",
                "realtime",
                "--duration",
                "2",
                "--controller-cmd",
                &command,
            ],
        ]
        .concat(),
    );
    let s = read_json(&dir.path().join("summary.json"));
    assert_eq!(s["cycles"], 2000);
    assert_eq!(s["recording"]["samples"], 2000);
    let stats = controller_stats(dir.path());
    let answered = stats["answered"].as_u64().unwrap();
    assert!(
        answered > 1000 && answered <= 2000,
        "answered {answered} of 2000 states"
    );
    assert_eq!(stats["end"], "run ended");
    println!("real time: {answered} of 2000 states answered");
}
