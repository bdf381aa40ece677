//! What a controller in another language relies on, without one: `hil contract --json`
//! is the contract of the types themselves, and every mistake in asking for an external
//! controller is one line and a non-zero exit before anything starts.

use clap::Parser;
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

/// The rows of the markdown table of `doc` under the header line `header`, as cells.
fn table_rows(doc: &str, header: &str) -> Vec<Vec<String>> {
    let start = doc
        .find(header)
        .unwrap_or_else(|| panic!("no table headed `{header}`"));
    doc[start..]
        .lines()
        .skip(2)
        .take_while(|line| line.starts_with('|'))
        .map(|line| {
            let cells: Vec<String> = line.split('|').map(|c| c.trim().to_string()).collect();
            cells[1..cells.len() - 1].to_vec()
        })
        .collect()
}

/// docs/CONTRACT.md's settings table has every setting of `hil contract --json`'s
/// `services` with this build's value and no setting the build lacks; its topic table
/// every topic with its payload, type name and history; it names both wake services and
/// every variable a foreign controller is started with.
#[test]
fn docs_contract_md_lists_every_service_setting_and_variable_of_this_build() {
    use std::collections::BTreeMap;
    let doc = std::fs::read_to_string(workspace_dir().join("docs/CONTRACT.md")).unwrap();
    let contract = serde_json::to_value(ipc_types::layout::contract()).unwrap();
    let services = &contract["services"];

    let mut expected = BTreeMap::new();
    for (key, value) in services.as_object().unwrap() {
        if value.is_u64() {
            expected.insert(format!("`{key}`"), value.to_string());
        }
    }
    for buffer in services["subscriber_buffers"].as_array().unwrap() {
        let name = buffer["name"].as_str().unwrap();
        expected.insert(
            format!("`subscriber_buffers.{name}`"),
            buffer["value"].to_string(),
        );
    }
    for d in services["delivery"].as_array().unwrap() {
        expected.insert(
            format!("`delivery.{}`", d["mode"].as_str().unwrap()),
            format!(
                "`safe_overflow = {}`, `{}`, batch {}",
                d["safe_overflow"],
                d["backpressure"].as_str().unwrap(),
                d["monitor_batch"]
            ),
        );
    }
    let documented: BTreeMap<String, String> = table_rows(&doc, "| setting | value | what it is |")
        .into_iter()
        .map(|cells| (cells[0].clone(), cells[1].clone()))
        .collect();
    assert_eq!(documented, expected, "the settings table against the build");

    let topics = table_rows(
        &doc,
        "| topic | payload (`type_name`) | from -> to | history |",
    );
    let served = services["topics"].as_array().unwrap();
    assert_eq!(topics.len(), served.len(), "one row per topic");
    for topic in served {
        let (name, payload) = (
            topic["topic"].as_str().unwrap(),
            topic["payload"].as_str().unwrap(),
        );
        let type_name = contract["types"]
            .as_array()
            .unwrap()
            .iter()
            .find(|t| t["name"] == payload)
            .and_then(|t| t["type_name"].as_str())
            .unwrap_or_else(|| panic!("{payload} has no type name"));
        let row = topics
            .iter()
            .find(|cells| cells[0] == format!("`{name}`"))
            .unwrap_or_else(|| panic!("no row for topic `{name}`"));
        assert!(
            row[1].starts_with(&format!("`{payload}` (`{type_name}`)")),
            "topic {name}: {row:?}"
        );
        assert_eq!(
            row[3],
            topic["history_size"].to_string(),
            "topic {name}'s history"
        );
    }
    for wake in services["wake"].as_array().unwrap() {
        let service = format!("`hil/<run-id>/{}`", wake["name"].as_str().unwrap());
        assert!(doc.contains(&service), "{service} is not in the doc");
    }

    // Every variable of a run that sets them all.
    let args = runtime::cli::ControllerArgs::try_parse_from([
        "controller",
        "--run-id",
        "r",
        "--scenario",
        "s.toml",
        "--out",
        "/tmp/out",
        "--inject-delay",
        "fixed:200us",
        "--mlockall",
    ])
    .unwrap();
    let env = runtime::external_env::environment(&args, std::path::Path::new("hil"));
    assert!(env.len() >= 9, "{env:?}");
    for (name, _) in env {
        assert!(
            doc.contains(&format!("`{name}")),
            "{name} is not in the doc"
        );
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

/// A controller that never comes up is reported with what was seen of it: nothing at
/// all, or its services under another run's prefix and names (the wrong run id).
#[test]
fn a_controller_that_never_comes_up_is_reported_with_what_was_seen_of_it() {
    let scenario = scenario("one_link");
    let scenario = scenario.to_string_lossy();
    let dir = TempDir::new("never-up");
    let start = |id: &str, command: &str| {
        let out = dir.path().to_string_lossy().into_owned();
        let args = [
            "run",
            "--quiet",
            "--overwrite",
            "--run-id",
            id,
            "--out",
            &out,
            "--scenario",
            &scenario,
            "--mode",
            "lockstep",
            "--startup-timeout",
            "3",
            "--controller-cmd",
            command,
        ];
        let out = hil(&args, SHORT);
        assert!(
            !out.status.success(),
            "a run without a controller succeeded"
        );
        assert_nothing_left(id);
        text(&out.stderr)
    };

    let id = run_id("never-up-silent");
    let stderr = start(&id, "sleep 30");
    assert!(
        stderr.contains("did not come up within 3 s: no hello arrived, no node joined the run"),
        "{stderr}"
    );

    // The built-in controller joined to another run id: its services are named for that
    // run and live under that run's prefix.
    let id = run_id("never-up-wrong-id");
    let wrong = run_id("never-up-other");
    let controller = bin_dir().join("controller");
    let command = format!(
        "{} --run-id {wrong} --scenario {scenario} --mode lockstep --startup-timeout 20",
        controller.display()
    );
    let stderr = start(&id, &command);
    runtime::namespace::remove_run_files(&wrong).expect("remove the other run's files");
    assert_nothing_left(&wrong);
    let expected = [
        format!("under the prefix `hil_{wrong}_`"),
        format!("`hil/{wrong}/"),
        format!("must use the prefix `hil_{id}_` and the service names `hil/{id}/...`"),
    ];
    for needle in expected {
        assert!(stderr.contains(&needle), "no `{needle}` in: {stderr}");
    }
}
