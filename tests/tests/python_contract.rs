//! A Python controller that does not speak this build's contract never reaches the
//! loop: a wrong layout or another contract version is refused at connect, in one line
//! naming what differs, and the plant never runs a cycle. Skipped, saying why, without
//! the repository's `.venv/`; under `CI=1` they fail instead.

use hil_tests::*;
use std::path::Path;
use std::time::Duration;

const LONG: Duration = Duration::from_secs(120);

/// A copy of `python/hil_client` in `dir`, with `from` replaced by `to` in `file`.
fn patched_client(dir: &Path, file: &str, from: &str, to: &str) {
    let package = dir.join("hil_client");
    std::fs::create_dir_all(&package).unwrap();
    for entry in std::fs::read_dir(workspace_dir().join("python/hil_client")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "py") {
            std::fs::copy(&path, package.join(path.file_name().unwrap())).unwrap();
        }
    }
    let path = package.join(file);
    let original = std::fs::read_to_string(&path).unwrap();
    let patched = original.replace(from, to);
    assert_ne!(patched, original, "{file} changed shape: update this test");
    std::fs::write(&path, patched).unwrap();
}

/// `hil run` of the Python `pd` for 2 s with `env` added; asserts it failed with `needles`
/// in its last line, before the plant ran, leaving nothing behind.
fn refused_at_connect(python: &Path, name: &str, env: &[(&str, &str)], needles: &[&str]) {
    let dir = TempDir::new(name);
    let id = run_id(name);
    let command = format!("{} examples/python/pd.py", python.display());
    let args = run_args(&id, dir.path(), "2", &["--controller-cmd", &command]);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let output = spawn_with_env("hil", &args, env).wait_output(LONG);
    let stderr = text(&output.stderr);
    assert_eq!(output.status.code(), Some(1), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    let last = stderr.lines().last().unwrap_or("");
    for needle in needles {
        assert!(
            last.contains(needle),
            "`{needle}` not in the last line: {last}"
        );
    }
    assert!(
        !dir.path().join("plant_timing.json").exists(),
        "the plant ran"
    );
    assert_nothing_left(&id);
}

/// The client builds its ctypes classes from `hil contract --json` and checks each
/// against the offsets the contract gives: a contract whose offsets C packing does not
/// give its fields (here two fields swapped, same size, so iceoryx2 alone would accept
/// it and the plant would read a garbled torque) is refused at connect, naming the field.
#[test]
fn a_contract_layout_python_cannot_build_is_refused_at_connect_naming_the_field() {
    let Some(python) = python() else { return };
    let _rt = realtime_lock();
    let dir = TempDir::new("py-badlayout-lib");
    let mut forged = serde_json::to_value(ipc_types::layout::contract()).unwrap();
    let torque = forged["types"]
        .as_array_mut()
        .unwrap()
        .iter_mut()
        .find(|t| t["name"] == "Torque")
        .unwrap();
    let fields = torque["fields"].as_array_mut().unwrap();
    assert_eq!(
        (&fields[0]["name"], &fields[1]["name"]),
        (&"answers".into(), &"stamp_ns".into())
    );
    fields[0]["offset"] = 8.into();
    fields[1]["offset"] = 0.into();
    let forged_path = dir.path().join("contract.json");
    std::fs::write(&forged_path, forged.to_string()).unwrap();
    let forged_path = forged_path.to_string_lossy().into_owned();
    refused_at_connect(
        &python,
        "py-badlayout",
        &[("HIL_CONTRACT", &forged_path)],
        &[
            "controller",
            "Torque.answers",
            "offset 0 in the mirror, 8 in the contract",
        ],
    );
}

/// A client written for another contract version is refused by its own check; one
/// that bypasses it (here: given a forged contract) is refused by the supervisor when it
/// announces another version, or by its own check of the client library's contract.
/// Each way one line and exit status 1.
#[test]
fn a_python_controller_of_another_contract_version_is_refused_in_one_line() {
    let Some(python) = python() else { return };
    let _rt = realtime_lock();
    let version = ipc_types::CONTRACT_VERSION;
    let copy = TempDir::new("py-version-lib");
    patched_client(
        copy.path(),
        "messages.py",
        &format!("\nCONTRACT_VERSION = {version}\n"),
        &format!("\nCONTRACT_VERSION = {}\n", version + 1),
    );
    let pythonpath = copy.path().to_string_lossy().into_owned();
    refused_at_connect(
        &python,
        "py-version",
        &[("PYTHONPATH", &pythonpath)],
        &[&format!(
            "mirrors contract version {}, the hil build speaks {version}",
            version + 1
        )],
    );

    let mut forged = serde_json::to_value(ipc_types::layout::contract()).unwrap();
    forged["contract_version"] = (version + 1).into();
    let forged_path = copy.path().join("contract.json");
    std::fs::write(&forged_path, forged.to_string()).unwrap();
    let forged_path = forged_path.to_string_lossy().into_owned();
    // On iceoryx2-python the client says hello with its contract's version, which the
    // supervisor refuses; on the client library, whose hello is its own build's, the
    // client refuses a library of another contract before it joins.
    refused_at_connect(
        &python,
        "py-version-forged",
        &[
            ("PYTHONPATH", &pythonpath),
            ("HIL_CONTRACT", &forged_path),
            ("HIL_CLIENT_BACKEND", "iceoryx2"),
        ],
        &[&format!(
            "speaks contract version {}; this hil speaks {version}",
            version + 1
        )],
    );
    refused_at_connect(
        &python,
        "py-version-forged-native",
        &[
            ("PYTHONPATH", &pythonpath),
            ("HIL_CONTRACT", &forged_path),
            ("HIL_CLIENT_BACKEND", "native"),
        ],
        &[
            &format!("this hil_client's contract is version {}", version + 1),
            &format!("speaks {version}: use the library of the same hil build"),
        ],
    );
}
