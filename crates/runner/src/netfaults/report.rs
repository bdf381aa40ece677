//! The network faults' rows of a run's fault report.

use super::{InjectedNetFault, NetAction};
use crate::fault_report::{Answer, first_answer};
use ipc_types::messages::{EventKind, EventRecord, Process};
use monitor::faults::{InjectedFaultReport, InjectionReport, NetworkFaultDetail};

/// Adds the network faults to the run's fault report: who detected each and when (the
/// plant's missed deadline, the bridge's silence), the plant's reaction (the brake),
/// the link's return and the re-arm that followed.
pub fn extend_report(
    report: &mut InjectionReport,
    injected: &[InjectedNetFault],
    events: &[EventRecord],
    cycle_of: impl Fn(u64) -> u64,
) {
    const PLANT: &[Process] = &[Process::Plant];
    const BRIDGE: &[Process] = &[Process::Bridge];
    for fault in injected {
        let cycle = cycle_of(fault.stamp_ns);
        let f = &fault.fault;
        // A delay below the deadline costs latency, not cycles: nothing must notice it.
        let must_detect = !matches!(f.action, NetAction::Delay { .. });
        let detected = must_detect
            .then(|| {
                first_answer(
                    events,
                    fault.stamp_ns,
                    cycle,
                    Answer {
                        kinds: &[EventKind::DeadlineMissed, EventKind::PeerBridgeLost],
                        by: &[Process::Plant, Process::Bridge],
                        ended_by: &[EventKind::DeadlineRecovered, EventKind::PeerBridgeRestored],
                    },
                )
            })
            .flatten();
        if must_detect {
            match &detected {
                Some(d) => report.max_detection_us = report.max_detection_us.max(d.after_us),
                None => report.all_detected = false,
            }
        }
        let link_lost = first_answer(
            events,
            fault.stamp_ns,
            cycle,
            Answer::event(&[EventKind::PeerBridgeLost], BRIDGE),
        );
        let restored_from = fault.ended_ns.unwrap_or(fault.stamp_ns);
        let link_restored = link_lost.as_ref().and_then(|_| {
            first_answer(
                events,
                fault.stamp_ns,
                cycle,
                Answer::event(&[EventKind::PeerBridgeRestored], BRIDGE),
            )
        });
        let safe_reaction = matches!(f.action, NetAction::Partition)
            .then(|| {
                first_answer(
                    events,
                    fault.stamp_ns,
                    cycle,
                    Answer::event(&[EventKind::BrakeEngaged], PLANT),
                )
            })
            .flatten();
        let rearmed = safe_reaction.as_ref().and_then(|_| {
            first_answer(
                events,
                restored_from,
                cycle,
                Answer::event(&[EventKind::Rearmed], PLANT),
            )
        });
        report.injected.push(InjectedFaultReport {
            index: report.injected.len(),
            action: f.action_name().to_string(),
            process: Process::Bridge,
            at_s: f.at_s,
            pid: 0,
            cycle,
            detection_required: must_detect,
            detected,
            safe_reaction,
            network: Some(NetworkFaultDetail {
                mechanism: fault.mechanism.to_string(),
                duration_s: f.duration_s,
                link_lost,
                link_restored,
                rearmed,
                dropped_in: fault.dropped_in,
                dropped_out: fault.dropped_out,
            }),
        });
    }
}
