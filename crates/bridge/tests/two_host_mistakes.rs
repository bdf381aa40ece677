//! A two-host run's user mistakes end in one line naming the cause and a non-zero exit:
//! a command line that cannot work, an address this host does not have, a peer that
//! never comes, a peer built from another contract version.

mod common;

use common::{Hosts, PLANT_ADDR, PORT, TempDir, text};
use std::time::Duration;

fn two_link() -> String {
    common::scenario("two_link").to_string_lossy().into_owned()
}

/// The last line of a side's output, which must be its only error line.
fn error_line(out: &std::process::Output, what: &str) -> String {
    let all = text(&out.stdout);
    assert!(!out.status.success(), "{what} must fail:\n{all}");
    assert!(!all.contains("panicked"), "{what}: {all}");
    let errors: Vec<&str> = all.lines().filter(|l| l.contains("error:")).collect();
    assert_eq!(errors.len(), 1, "{what}: one error line: {all}");
    errors[0].to_string()
}

/// Mistakes of a two-host command line are one line naming the cause.
#[test]
fn two_host_mistakes_are_one_line_each() {
    for (args, needle) in [
        (vec!["--role", "plant"], "needs --listen"),
        (
            vec!["--role", "plant", "--listen", "tcp/1.2.3.4"],
            "no :PORT",
        ),
        (
            vec![
                "--role",
                "plant",
                "--listen",
                "udp/127.0.0.1:7447",
                "--mode",
                "lockstep",
            ],
            "lossless",
        ),
        (vec!["--listen", "tcp/127.0.0.1:7447"], "add --role"),
        (vec!["--fault", "partition@0.5:0.5"], "two-host run"),
        (
            vec![
                "--role",
                "controller",
                "--connect",
                "tcp/127.0.0.1:7447",
                "--fault",
                "partition@0.5:0.5",
            ],
            "plant's host",
        ),
    ] {
        let mut full = vec!["run", "--quiet", "--duration", "2"];
        full.extend(args.iter());
        let out = hil_tests::hil(&full, Duration::from_secs(30));
        let err = text(&out.stderr);
        assert!(!out.status.success(), "{args:?} must fail");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
        assert!(!err.contains("panicked"));
    }
}

/// An address this host does not have, no peer within the timeout, and a peer that
/// speaks another contract version: each side says so in one line and exits non-zero.
#[test]
fn a_bad_address_a_missing_peer_and_another_contract_fail_in_one_line() {
    let sc = two_link();
    let out = TempDir::new("mistake");
    let quick = ["--scenario", &sc, "--duration", "2", "--peer-timeout", "2"];

    let mut hosts = Hosts::new("badaddr");
    // Each run its own directory: a run never reuses another's.
    let args = hosts.side_args(
        &out.path().join("badaddr"),
        true,
        "tcp/192.0.2.1:7447",
        &quick,
    );
    let i = hosts.spawn_hil(true, &args);
    let line = error_line(
        &hosts.wait(i, Duration::from_secs(60), true),
        "bad --listen",
    );
    assert!(line.contains("192.0.2.1"), "{line}");
    drop(hosts);

    let mut hosts = Hosts::new("nopeer");
    let endpoint = format!("tcp/{PLANT_ADDR}:{PORT}");
    let args = hosts.side_args(&out.path().join("nopeer"), true, &endpoint, &quick);
    let i = hosts.spawn_hil(true, &args);
    let line = error_line(&hosts.wait(i, Duration::from_secs(60), true), "no peer");
    assert!(
        line.contains("answered") && line.contains(&endpoint),
        "{line}"
    );
    drop(hosts);

    let mut hosts = Hosts::new("contract");
    hosts.controller_env.push((
        "HIL_BRIDGE_CLAIM_CONTRACT".into(),
        (ipc_types::CONTRACT_VERSION - 1).to_string(),
    ));
    let plant = hosts.side_args(&out.path().join("contract"), true, &endpoint, &quick);
    let controller_out = TempDir::new("mistake-c");
    let controller = hosts.side_args(controller_out.path(), false, &endpoint, &quick);
    let ip = hosts.spawn_hil(true, &plant);
    let ic = hosts.spawn_hil(false, &controller);
    let p = hosts.wait(ip, Duration::from_secs(60), true);
    let c = hosts.wait(ic, Duration::from_secs(60), false);
    for (out, what) in [(p, "plant host"), (c, "controller host")] {
        let line = error_line(&out, what);
        assert!(line.contains("contract version"), "{what}: {line}");
    }
}
