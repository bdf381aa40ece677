//! What a controller in another language relies on, without one: `hil contract --json`
//! is the contract of the types themselves, and every mistake in asking for an external
//! controller is one line and a non-zero exit before anything starts.

use hil_tests::*;
use std::time::Duration;

const SHORT: Duration = Duration::from_secs(60);

#[test]
fn hil_contract_json_is_the_contract_of_the_types() {
    let out = hil(&["contract", "--json"], SHORT);
    assert_success(&out, "hil contract --json");
    let printed: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    let built = serde_json::to_value(ipc_types::layout::contract()).unwrap();
    assert_eq!(printed, built);
    assert_eq!(printed["contract_version"], ipc_types::CONTRACT_VERSION);
    let torque = printed["types"]
        .as_array()
        .unwrap()
        .iter()
        .find(|t| t["name"] == "Torque")
        .unwrap();
    assert_eq!(torque["type_name"], "hil::Torque");
    assert_eq!(
        torque["size"],
        std::mem::size_of::<ipc_types::messages::Torque>()
    );
    // The table form names the same fields.
    let table = hil(&["contract"], SHORT);
    assert_success(&table, "hil contract");
    let table = text(&table.stdout);
    assert!(table.contains("40  u                    [f64; 7]"));
    // And the enums and flags, the contract violations among them.
    for line in [
        "    17  impossible_stamps",
        "    16  future_torque",
        "  0x200  STAMPS_REJECTED",
    ] {
        assert!(table.contains(line), "`{line}` not in:\n{table}");
    }
}

fn refused(args: &[&str], needle: &str) {
    let dir = TempDir::new("foreign-bad");
    let id = run_id("foreign-bad");
    let out_dir = dir.path().to_string_lossy().into_owned();
    let mut all = vec!["run", "--quiet", "--run-id", &id, "--out", &out_dir];
    all.extend_from_slice(args);
    let out = hil(&all, SHORT);
    let stderr = text(&out.stderr);
    assert!(!out.status.success(), "{all:?} succeeded");
    let lines: Vec<&str> = stderr.lines().collect();
    assert_eq!(lines.len(), 1, "one line, got: {stderr}");
    assert!(lines[0].contains(needle), "`{needle}` not in: {stderr}");
    assert!(!stderr.contains("panicked"));
    assert!(
        std::fs::read_dir(dir.path()).unwrap().next().is_none(),
        "something was started or written"
    );
    assert_nothing_left(&id);
}

#[test]
fn mistakes_in_asking_for_an_external_controller_are_one_line_before_anything_starts() {
    refused(
        &["--controller-cmd", "no-such-program-here --flag"],
        "`no-such-program-here` is not found on PATH",
    );
    refused(
        &["--controller-cmd", "python3 'unterminated"],
        "unterminated",
    );
    refused(
        &["--controller-cmd", "   "],
        "the controller command is empty",
    );
    refused(
        &["--controller-cmd", "sh", "--mode", "offline"],
        "an external controller needs --mode lockstep or realtime",
    );
    refused(
        &["--controller", "external", "--fault", "kill:controller@1"],
        "a controller started by hand is not the supervisor's to signal or restart",
    );
    refused(
        &["--controller", "external", "--controller-cmd", "sh"],
        "--controller external waits for a controller started by hand and --controller-cmd \
         starts one",
    );
    refused(
        &["--controller", "external", "--startup-timeout=-1"],
        "--startup-timeout -1: must be a positive number of seconds",
    );
}

/// A controller command that exits at once fails the run with its last message, and
/// nothing is left behind.
#[test]
fn a_controller_command_that_fails_fails_the_run_with_its_message() {
    let _rt = realtime_lock();
    let dir = TempDir::new("foreign-fail");
    let id = run_id("foreign-fail");
    let out_dir = dir.path().to_string_lossy().into_owned();
    let out = hil(
        &[
            "run",
            "--quiet",
            "--run-id",
            &id,
            "--out",
            &out_dir,
            "--duration",
            "1",
            "--controller-cmd",
            "sh -c 'echo \"mine: error: no gains for this robot\" >&2; exit 4'",
        ],
        SHORT,
    );
    let stderr = text(&out.stderr);
    assert!(!out.status.success());
    let last = stderr.lines().last().unwrap_or("");
    assert!(
        last.contains("controller") && last.contains("no gains for this robot"),
        "{stderr}"
    );
    assert!(
        !dir.path().join("plant_timing.json").exists(),
        "the plant ran"
    );
    assert_nothing_left(&id);
}

/// `hil contract | head`: a reader that closes the pipe early ends `hil contract` quietly
/// (it panicked on the broken pipe).
#[test]
fn hil_contract_into_a_closed_pipe_exits_quietly() {
    for json in [false, true] {
        let (reader, writer) = std::io::pipe().expect("pipe");
        drop(reader);
        let mut args = vec!["contract"];
        if json {
            args.push("--json");
        }
        let out = std::process::Command::new(bin_dir().join("hil"))
            .args(&args)
            .stdout(writer)
            .stderr(std::process::Stdio::piped())
            .output()
            .expect("hil contract");
        let stderr = text(&out.stderr);
        assert!(out.status.success(), "{args:?}: {stderr}");
        assert!(stderr.is_empty(), "{args:?}: {stderr}");
    }
}

/// docs/CONTRACT.md's payload paragraphs give every field of the controller's payloads
/// with its offset, and every size, as this build has them.
#[test]
fn docs_contract_md_has_the_offsets_of_this_build() {
    let doc = std::fs::read_to_string(workspace_dir().join("docs/CONTRACT.md")).unwrap();
    let c = ipc_types::layout::contract();
    assert!(doc.contains(&format!("(now **{}**)", c.contract_version)));
    for name in ["State", "Torque", "Telemetry", "Event", "Announce"] {
        let t = c.types.iter().find(|t| t.name == name).unwrap();
        let start = doc
            .find(&format!("**{name}** ({} bytes)", t.size))
            .unwrap_or_else(|| panic!("no paragraph `**{name}** ({} bytes)`", t.size));
        let paragraph = &doc[start..];
        let paragraph = &paragraph[..paragraph.find("\n\n").unwrap_or(paragraph.len())];
        for f in &t.fields {
            let at = paragraph
                .find(&format!("`{}`", f.name))
                .unwrap_or_else(|| panic!("{name}.{} is not in its paragraph", f.name));
            let rest = &paragraph[at..];
            let offset: String = rest[rest.find('@').expect("@offset") + 1..]
                .chars()
                .take_while(char::is_ascii_digit)
                .collect();
            assert_eq!(offset, f.offset.to_string(), "{name}.{}", f.name);
        }
    }
}
