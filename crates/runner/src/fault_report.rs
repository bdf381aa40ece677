//! The report on injected faults, for the `faults` group of `summary.json`: what was
//! injected, who detected it and when, how the plant reacted, re-arms, and whether
//! tracking re-converged. Built after the run from the supervisor's log of injected
//! faults, the plant's own event log (`plant_timing.json`) and the events in the
//! recording segments, all typed.

use crate::faults::Action;
use crate::supervisor::InjectedFault;
use anyhow::Result;
use ipc_types::messages::{EventKind, EventRecord, Process};
use monitor::faults::{
    Faults, InjectedFaultReport, InjectionReport, Rearm, Response, TrackingAfterRecovery,
};
use runtime::reports::PlantTiming;
use std::path::Path;

/// Every event of the run: the plant's from `plant_timing.json`, the other processes'
/// from every recording segment in `dir`, in clock order.
pub fn read_events(dir: &Path) -> Vec<EventRecord> {
    let mut events = PlantTiming::read(dir).map_or_else(|_| Vec::new(), |p| p.events);
    for segment in 0.. {
        let path = dir.join(format!("recording-{segment}.bin"));
        let Ok(recording) = monitor::read_recording_status(&path) else {
            break;
        };
        // The plant's events are already in its own log, with the same stamps.
        events.extend(
            recording
                .events()
                .into_iter()
                .filter(|e| e.source != Process::Plant),
        );
    }
    events.sort_by_key(|e| e.stamp_ns);
    events
}

/// Which events answer a fault, and who may raise them.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Answer {
    pub kinds: &'static [EventKind],
    pub by: &'static [Process],
    /// The events that end a condition one of `kinds` began. While such a condition is
    /// still running when the fault comes (the plant already missing every deadline),
    /// it detects the fault at once: its own event raised before the fault and is not
    /// raised again.
    pub ended_by: &'static [EventKind],
}

impl Answer {
    /// An answer by one of `kinds` raised by one of `by`, none ending a condition.
    pub(crate) const fn event(kinds: &'static [EventKind], by: &'static [Process]) -> Self {
        Answer {
            kinds,
            by,
            ended_by: &[],
        }
    }
}

/// What detects a fault of this kind, and which plant events are the safe reaction.
fn expectations(action: Action, process: Process) -> (Option<Answer>, Option<Answer>) {
    const PLANT: &[Process] = &[Process::Plant];
    match (action, process) {
        (Action::Kill | Action::Stop { .. }, Process::Controller) => (
            Some(Answer {
                kinds: &[EventKind::DeadlineMissed],
                by: PLANT,
                ended_by: &[EventKind::DeadlineRecovered],
            }),
            Some(Answer::event(&[EventKind::BrakeEngaged], PLANT)),
        ),
        (Action::Kill | Action::Stop { .. }, Process::Plant) => (
            Some(Answer::event(
                &[EventKind::PlantLost],
                &[Process::Controller, Process::Monitor],
            )),
            None,
        ),
        // A restart is a recovery, not a fault: nothing to detect, the re-arm answers it.
        (Action::Restart, Process::Controller) => {
            (None, Some(Answer::event(&[EventKind::Rearmed], PLANT)))
        }
        // The monitor is not in the loop: nothing has to notice it, nothing has to react.
        _ => (None, None),
    }
}

/// The first event of `events` (in clock order) answering a fault injected at `from_ns`
/// in `fault_cycle`, at or after it, or the one that began a condition still running at
/// the fault (then answered after 0 cycles).
pub(crate) fn first_answer(
    events: &[EventRecord],
    from_ns: u64,
    fault_cycle: u64,
    answer: Answer,
) -> Option<Response> {
    let (before, after) = events.split_at(events.partition_point(|e| e.stamp_ns < from_ns));
    let relevant = |e: &&EventRecord| answer.by.contains(&e.source);
    let ongoing = before
        .iter()
        .filter(relevant)
        .rev()
        .find(|e| answer.kinds.contains(&e.kind) || answer.ended_by.contains(&e.kind))
        .filter(|e| !answer.ended_by.is_empty() && answer.kinds.contains(&e.kind));
    let response = |e: &EventRecord, after_cycles, after_us| Response {
        by: e.source,
        event: e.kind,
        cycle: e.cycle,
        after_cycles,
        after_us,
    };
    if let Some(e) = ongoing {
        return Some(response(e, 0, 0.0));
    }
    after
        .iter()
        .filter(relevant)
        .find(|e| answer.kinds.contains(&e.kind))
        .map(|e| {
            response(
                e,
                e.cycle as i64 - fault_cycle as i64,
                (e.stamp_ns - from_ns) as f64 / 1e3,
            )
        })
}

/// Builds the report. `cycle_of(stamp)` maps a clock stamp to a plant cycle; `tracking`
/// is `(recovered rms e1 of the last quarter, fault-free rms e1 of the same window)` per
/// joint, when there was a re-arm to recover from.
pub fn build(
    injected: &[InjectedFault],
    events: &[EventRecord],
    cycle_of: impl Fn(u64) -> u64,
    tracking: Option<(Vec<f64>, Vec<f64>)>,
) -> InjectionReport {
    let mut rows = Vec::new();
    let mut all_detected = true;
    let mut max_detection_us: f64 = 0.0;
    for (index, fault) in injected.iter().enumerate() {
        let cycle = cycle_of(fault.stamp_ns);
        let (detect, react) = expectations(fault.fault.action, fault.fault.process);
        let detected = detect.and_then(|a| first_answer(events, fault.stamp_ns, cycle, a));
        if detect.is_some() {
            match &detected {
                Some(d) => max_detection_us = max_detection_us.max(d.after_us),
                None => all_detected = false,
            }
        }
        rows.push(InjectedFaultReport {
            index,
            action: fault.fault.action_name().to_string(),
            process: fault.fault.process,
            at_s: fault.fault.at_s,
            pid: fault.pid,
            cycle,
            detection_required: detect.is_some(),
            detected,
            safe_reaction: react.and_then(|a| first_answer(events, fault.stamp_ns, cycle, a)),
            network: None,
        });
    }
    let reconverged = tracking.as_ref().map(|(after, reference)| {
        after
            .iter()
            .zip(reference)
            .all(|(a, r)| a.is_finite() && *a <= 3.0 * r + 1e-4)
    });
    InjectionReport {
        injected: rows,
        all_detected,
        max_detection_us,
        brake_engagements: events
            .iter()
            .filter(|e| e.kind == EventKind::BrakeEngaged)
            .count() as u64,
        rearms: events
            .iter()
            .filter(|e| e.kind == EventKind::Rearmed)
            .map(|e| Rearm {
                cycle: e.cycle,
                stamp_ns: e.stamp_ns,
            })
            .collect(),
        reconverged,
        tracking_after_recovery: tracking.map(|(after, reference)| TrackingAfterRecovery {
            rms_e1_last_quarter: after,
            fault_free_rms_e1_last_quarter: reference,
        }),
    }
}

/// RMS of e1 per joint over the records with `t >= from` in every recording segment.
pub fn recorded_rms_e1_from(dir: &Path, dof: usize, from: f64) -> Option<Vec<f64>> {
    let mut records = Vec::new();
    for segment in 0.. {
        let Ok(recording) =
            monitor::read_recording_status(dir.join(format!("recording-{segment}.bin")))
        else {
            break;
        };
        records.extend(recording.cycles());
    }
    let rms = rms_e1_from(&records, dof, from);
    records.iter().any(|r| r.t >= from).then_some(rms)
}

/// RMS of e1 per joint over `t >= from` of `records`.
pub fn rms_e1_from(records: &[monitor::CycleRecord], dof: usize, from: f64) -> Vec<f64> {
    let window: Vec<_> = records.iter().filter(|r| r.t >= from).collect();
    (0..dof)
        .map(|j| {
            (window.iter().map(|r| r.e1[j] * r.e1[j]).sum::<f64>() / window.len().max(1) as f64)
                .sqrt()
        })
        .collect()
}

/// Adds the report to the `faults` group of `summary.json` in `dir`, keeping what the
/// monitor wrote there.
pub fn merge_into_summary(dir: &Path, report: InjectionReport) -> Result<()> {
    let path = dir.join("summary.json");
    let mut summary = monitor::Summary::read_json(&path)?;
    let mut faults: Faults = summary.faults.take().unwrap_or_default();
    faults.injection = Some(report);
    summary.faults = Some(faults);
    summary.write_json(&path)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::faults::Fault;

    fn injected(spec: &str, stamp_ns: u64) -> InjectedFault {
        InjectedFault {
            fault: spec.parse::<Fault>().unwrap(),
            pid: 1,
            stamp_ns,
            run_time_s: 0.0,
            resumed_ns: None,
        }
    }
    fn event(kind: EventKind, source: Process, cycle: u64, stamp_ns: u64) -> EventRecord {
        EventRecord {
            cycle,
            t: 0.0,
            stamp_ns,
            kind,
            source,
            value: 0,
        }
    }

    #[test]
    fn a_controller_kill_is_detected_by_the_next_miss_and_answered_by_the_brake() {
        let faults = [injected("kill:controller@2", 2_000_000_000)];
        let events = [
            event(
                EventKind::DeadlineMissed,
                Process::Plant,
                1500,
                1_500_000_000,
            ),
            event(
                EventKind::DeadlineRecovered,
                Process::Plant,
                1502,
                1_502_000_000,
            ),
            event(
                EventKind::DeadlineMissed,
                Process::Plant,
                2001,
                2_001_000_000,
            ),
            event(EventKind::BrakeEngaged, Process::Plant, 2011, 2_011_000_000),
        ];
        let report = build(&faults, &events, |ns| ns / 1_000_000, None);
        let row = &report.injected[0];
        let detected = row.detected.as_ref().unwrap();
        assert_eq!(detected.cycle, 2001, "the earlier miss must not count");
        assert_eq!(detected.after_cycles, 1);
        let reaction = row.safe_reaction.as_ref().unwrap();
        assert_eq!(reaction.event, EventKind::BrakeEngaged);
        assert_eq!(reaction.after_cycles, 11);
        assert!(report.all_detected);
        assert_eq!(report.max_detection_us, 1000.0);
    }

    #[test]
    fn a_controller_killed_while_the_plant_already_misses_is_detected_at_once() {
        // A host stall began the miss streak a cycle before the kill; the streak never
        // ends, so the plant raises no new miss: the running streak is the detection.
        let faults = [injected("kill:controller@2", 2_000_000_000)];
        let events = [
            event(
                EventKind::DeadlineMissed,
                Process::Plant,
                1999,
                1_999_000_000,
            ),
            event(EventKind::BrakeEngaged, Process::Plant, 2099, 2_099_000_000),
        ];
        let report = build(&faults, &events, |ns| ns / 1_000_000, None);
        let detected = report.injected[0].detected.as_ref().unwrap();
        assert_eq!((detected.cycle, detected.after_cycles), (1999, 0));
        assert_eq!(detected.after_us, 0.0);
        assert!(report.all_detected);
        let reaction = report.injected[0].safe_reaction.as_ref().unwrap();
        assert_eq!(reaction.after_cycles, 99);
        // A streak that recovered before the kill detects nothing.
        let mut recovered = events.to_vec();
        recovered.insert(
            1,
            event(
                EventKind::DeadlineRecovered,
                Process::Plant,
                1999,
                1_999_500_000,
            ),
        );
        assert!(!build(&faults, &recovered, |ns| ns / 1_000_000, None).all_detected);
    }

    #[test]
    fn an_undetected_fault_is_reported_as_such() {
        let faults = [injected("kill:plant@1", 1_000)];
        let events = [event(EventKind::PlantLost, Process::Controller, 5, 500)];
        let report = build(&faults, &events, |_| 0, None);
        assert!(!report.all_detected);
        assert!(report.injected[0].detected.is_none());
    }

    #[test]
    fn monitor_faults_need_no_detection_and_reconvergence_is_judged_against_the_reference() {
        let faults = [injected("kill:monitor@1", 10)];
        let report = build(
            &faults,
            &[],
            |_| 0,
            Some((vec![2e-3, 1e-3], vec![1e-3, 1e-3])),
        );
        assert!(report.all_detected);
        assert_eq!(report.reconverged, Some(true));
        let report = build(
            &faults,
            &[],
            |_| 0,
            Some((vec![2e-2, 1e-3], vec![1e-3, 1e-3])),
        );
        assert_eq!(report.reconverged, Some(false));
    }
}
