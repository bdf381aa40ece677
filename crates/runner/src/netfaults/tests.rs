//! Parsing the network faults, reading nftables' counters, the report's rows.

use super::shaper::dropped;
use super::*;
use ipc_types::messages::{EventKind, EventRecord, Process};
use monitor::faults::InjectionReport;

#[test]
fn parses_the_three_network_faults() {
    assert_eq!(
        "partition@2:200ms".parse(),
        Ok(NetFault {
            action: NetAction::Partition,
            at_s: 2.0,
            duration_s: 0.2
        })
    );
    assert_eq!(
        "netdelay@1:3:300us".parse(),
        Ok(NetFault {
            action: NetAction::Delay { delay_ns: 300_000 },
            at_s: 1.0,
            duration_s: 3.0
        })
    );
    assert_eq!(
        "netloss@0.5s:2:1%".parse(),
        Ok(NetFault {
            action: NetAction::Loss { percent: 1.0 },
            at_s: 0.5,
            duration_s: 2.0
        })
    );
    assert!(NetFault::is_network("partition@1:1") && !NetFault::is_network("kill:plant@1"));
}

#[test]
fn malformed_network_faults_say_why() {
    for (spec, needle) in [
        ("partition@2", "expected"),
        ("partition@2:1:3", "expected"),
        ("netdelay@1:2", "expected"),
        ("netdelay@1:2:0us", "above 0"),
        ("netloss@1:2:150%", "percentage"),
        ("partition@soon:1", "not a time"),
        ("partition@1:0", "positive"),
    ] {
        let err = spec.parse::<NetFault>().unwrap_err();
        assert!(err.contains(needle), "{spec}: {err}");
    }
    let f: NetFault = "partition@9:2".parse().unwrap();
    assert!(f.check_within(10.0).unwrap_err().contains("beyond"));
}

#[test]
fn dropped_packets_are_read_per_chain() {
    let listing = "table inet hil_r_0 {\n\tchain in {\n\t\ttype filter hook input priority -10; policy accept;\n\t\ttcp sport 7447 counter packets 3 bytes 10 drop\n\t\ttcp dport 7447 counter packets 4 bytes 10 drop\n\t}\n\tchain out {\n\t\ttcp sport 7447 counter packets 5 bytes 1 drop\n\t}\n}\n";
    assert_eq!(dropped(listing), (7, 5));
}

#[test]
fn a_partition_is_detected_braked_restored_and_rearmed() {
    let ev = |kind, source, cycle: u64, ms: u64| EventRecord {
        cycle,
        t: 0.0,
        stamp_ns: ms * 1_000_000,
        kind,
        source,
        value: 0,
    };
    let events = [
        ev(EventKind::DeadlineMissed, Process::Plant, 2001, 2001),
        ev(EventKind::BrakeEngaged, Process::Plant, 2011, 2011),
        ev(EventKind::PeerBridgeLost, Process::Bridge, 2050, 2050),
        ev(EventKind::PeerBridgeRestored, Process::Bridge, 2201, 2201),
        ev(EventKind::Rearmed, Process::Plant, 2302, 2302),
    ];
    let injected = [InjectedNetFault {
        fault: "partition@2:200ms".parse().unwrap(),
        mechanism: "nftables",
        stamp_ns: 2_000_000_000,
        ended_ns: Some(2_200_000_000),
        dropped_in: Some(1),
        dropped_out: Some(2),
    }];
    let mut report = InjectionReport {
        injected: Vec::new(),
        all_detected: true,
        max_detection_us: 0.0,
        brake_engagements: 1,
        rearms: Vec::new(),
        reconverged: None,
        tracking_after_recovery: None,
    };
    extend_report(&mut report, &injected, &events, |ns| ns / 1_000_000);
    let row = &report.injected[0];
    assert_eq!(
        row.detected.as_ref().unwrap().event,
        EventKind::DeadlineMissed
    );
    assert_eq!(row.safe_reaction.as_ref().unwrap().after_cycles, 11);
    let net = row.network.as_ref().unwrap();
    assert_eq!(net.link_lost.as_ref().unwrap().after_us, 50_000.0);
    assert_eq!(net.link_restored.as_ref().unwrap().cycle, 2201);
    assert_eq!(net.rearmed.as_ref().unwrap().cycle, 2302);
    assert!(report.all_detected);
}
