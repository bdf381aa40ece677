//! The `faults` group of `summary.json`: what was injected, who detected it and when,
//! how the plant reacted, re-arms, and whether tracking re-converged afterwards.
//! Built after the run from the supervisor's log of injected faults, the plant's own
//! event log (`plant_timing.json`) and the events in the recording segments.

use crate::faults::Action;
use crate::supervisor::InjectedFault;
use anyhow::Result;
use ipc_types::messages::Process;
use serde::Serialize;
use serde_json::{Value, json};
use std::path::Path;

/// One event of any process, as the report reads it.
#[derive(Debug, Clone)]
pub struct SeenEvent {
    pub kind: String,
    /// Which process raised it.
    pub source: String,
    pub cycle: u64,
    pub stamp_ns: u64,
}

/// Reads the plant's events from `plant_timing.json` and the other processes' events
/// from every recording segment in `dir`.
pub fn read_events(dir: &Path) -> Vec<SeenEvent> {
    let mut events = Vec::new();
    if let Ok(text) = std::fs::read_to_string(dir.join("plant_timing.json"))
        && let Ok(value) = serde_json::from_str::<Value>(&text)
    {
        for e in value["events"].as_array().into_iter().flatten() {
            events.push(SeenEvent {
                kind: e["kind"].as_str().unwrap_or("").to_string(),
                source: e["source"].as_str().unwrap_or("").to_string(),
                cycle: e["cycle"].as_u64().unwrap_or(0),
                stamp_ns: e["stamp_ns"].as_u64().unwrap_or(0),
            });
        }
    }
    for segment in 0.. {
        let path = dir.join(format!("recording-{segment}.bin"));
        let Ok(recording) = monitor::read_recording_status(&path) else {
            break;
        };
        for e in recording.events() {
            let source = e.detail.split_whitespace().next().unwrap_or("").to_string();
            // The plant's events are already in its own log, with the same stamps.
            if source != Process::Plant.as_str() {
                events.push(SeenEvent {
                    kind: e.kind.clone(),
                    source,
                    cycle: e.cycle,
                    stamp_ns: e.stamp_ns,
                });
            }
        }
    }
    events.sort_by_key(|e| e.stamp_ns);
    events
}

#[derive(Debug, Clone, Serialize)]
pub struct Response {
    pub by: String,
    pub event: String,
    pub cycle: u64,
    pub after_cycles: i64,
    pub after_us: f64,
}

/// The first event of one of `kinds` (from `sources`, if given) at or after the fault.
fn first_after(
    events: &[SeenEvent],
    fault: &InjectedFault,
    fault_cycle: u64,
    kinds: &[&str],
    sources: &[&str],
) -> Option<Response> {
    events
        .iter()
        .find(|e| {
            e.stamp_ns >= fault.stamp_ns
                && kinds.contains(&e.kind.as_str())
                && (sources.is_empty() || sources.contains(&e.source.as_str()))
        })
        .map(|e| Response {
            by: e.source.clone(),
            event: e.kind.clone(),
            cycle: e.cycle,
            after_cycles: e.cycle as i64 - fault_cycle as i64,
            after_us: (e.stamp_ns - fault.stamp_ns) as f64 / 1e3,
        })
}

/// Event kinds that count, and the processes allowed to raise them.
type Detector = (&'static [&'static str], &'static [&'static str]);

/// What detects a fault of this kind, and which plant events are the safe reaction.
fn expectations(
    action: Action,
    process: Process,
) -> (Option<Detector>, Option<&'static [&'static str]>) {
    match (action, process) {
        (Action::Kill | Action::Stop { .. }, Process::Controller) => (
            Some((&["deadline_missed"], &["plant"])),
            Some(&["brake_engaged"]),
        ),
        (Action::Kill | Action::Stop { .. }, Process::Plant) => {
            (Some((&["plant_lost"], &["controller", "monitor"])), None)
        }
        // A restart is a recovery, not a fault: nothing to detect, the re-arm answers it.
        (Action::Restart, Process::Controller) => (None, Some(&["rearmed"])),
        // The monitor is not in the loop: nothing has to notice it, nothing has to react.
        _ => (None, None),
    }
}

/// Builds the `faults` group. `cycle_of(stamp)` maps a clock stamp to a plant cycle;
/// `tracking` is `(recovered rms e1 of the last quarter, fault-free rms e1 of the same
/// window)` per joint, when there was a re-arm to recover from.
pub fn build(
    injected: &[InjectedFault],
    events: &[SeenEvent],
    cycle_of: impl Fn(u64) -> u64,
    tracking: Option<(Vec<f64>, Vec<f64>)>,
) -> Value {
    let mut rows = Vec::new();
    let mut all_detected = true;
    let mut max_detection_us: f64 = 0.0;
    for (index, fault) in injected.iter().enumerate() {
        let cycle = cycle_of(fault.stamp_ns);
        let (detect, react) = expectations(fault.fault.action, fault.fault.process);
        let detection =
            detect.and_then(|(kinds, sources)| first_after(events, fault, cycle, kinds, sources));
        let reaction = react.and_then(|kinds| first_after(events, fault, cycle, kinds, &["plant"]));
        if detect.is_some() {
            match &detection {
                Some(d) => max_detection_us = max_detection_us.max(d.after_us),
                None => all_detected = false,
            }
        }
        rows.push(json!({
            "index": index,
            "action": fault.fault.action_name(),
            "process": fault.fault.process.as_str(),
            "at_s": fault.fault.at_s,
            "pid": fault.pid,
            "cycle": cycle,
            "detection_required": detect.is_some(),
            "detected": detection,
            "safe_reaction": reaction,
        }));
    }
    let rearms: Vec<Value> = events
        .iter()
        .filter(|e| e.kind == "rearmed")
        .map(|e| json!({"cycle": e.cycle, "stamp_ns": e.stamp_ns}))
        .collect();
    let reconverged = tracking.as_ref().map(|(after, reference)| {
        after
            .iter()
            .zip(reference)
            .all(|(a, r)| a.is_finite() && *a <= 3.0 * r + 1e-4)
    });
    json!({
        "injected": rows,
        "all_detected": all_detected,
        "max_detection_us": max_detection_us,
        "brake_engagements": events.iter().filter(|e| e.kind == "brake_engaged").count(),
        "rearms": rearms,
        "reconverged": reconverged,
        "tracking_after_recovery": tracking.map(|(after, reference)| json!({
            "rms_e1_last_quarter": after,
            "fault_free_rms_e1_last_quarter": reference,
        })),
    })
}

/// RMS of e1 per joint over the records with `t >= from` in every recording segment.
pub fn recorded_rms_e1_from(dir: &Path, dof: usize, from: f64) -> Option<Vec<f64>> {
    let mut sums = vec![0.0; dof];
    let mut n = 0usize;
    for segment in 0.. {
        let Ok(recording) =
            monitor::read_recording_status(dir.join(format!("recording-{segment}.bin")))
        else {
            break;
        };
        for r in recording.cycles().iter().filter(|r| r.t >= from) {
            for (j, s) in sums.iter_mut().enumerate() {
                *s += r.e1[j] * r.e1[j];
            }
            n += 1;
        }
    }
    (n > 0).then(|| sums.iter().map(|s| (s / n as f64).sqrt()).collect())
}

/// RMS of e1 per joint over `t >= from` of in-process records.
pub fn rms_e1_from(records: &[monitor::CycleRecord], dof: usize, from: f64) -> Vec<f64> {
    let window: Vec<_> = records.iter().filter(|r| r.t >= from).collect();
    (0..dof)
        .map(|j| {
            (window.iter().map(|r| r.e1[j] * r.e1[j]).sum::<f64>() / window.len().max(1) as f64)
                .sqrt()
        })
        .collect()
}

/// Adds the `faults` group to `summary.json` in `dir`.
pub fn merge_into_summary(dir: &Path, faults: Value) -> Result<()> {
    let path = dir.join("summary.json");
    let mut summary = monitor::Summary::read_json(&path)?;
    let mut group = faults;
    if let (Some(Value::Object(existing)), Value::Object(new)) = (summary.faults.take(), &mut group)
    {
        for (k, v) in existing {
            new.entry(k).or_insert(v);
        }
    }
    summary.faults = Some(group);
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
    fn event(kind: &str, source: &str, cycle: u64, stamp_ns: u64) -> SeenEvent {
        SeenEvent {
            kind: kind.into(),
            source: source.into(),
            cycle,
            stamp_ns,
        }
    }

    #[test]
    fn a_controller_kill_is_detected_by_the_next_miss_and_answered_by_the_brake() {
        let faults = [injected("kill:controller@2", 2_000_000_000)];
        let events = [
            event("deadline_missed", "plant", 1500, 1_500_000_000),
            event("deadline_missed", "plant", 2001, 2_001_000_000),
            event("brake_engaged", "plant", 2011, 2_011_000_000),
        ];
        let report = build(&faults, &events, |ns| ns / 1_000_000, None);
        let row = &report["injected"][0];
        assert_eq!(
            row["detected"]["cycle"], 2001,
            "the earlier miss must not count"
        );
        assert_eq!(row["detected"]["after_cycles"], 1);
        assert_eq!(row["safe_reaction"]["event"], "brake_engaged");
        assert_eq!(row["safe_reaction"]["after_cycles"], 11);
        assert_eq!(report["all_detected"], true);
        assert_eq!(report["max_detection_us"], 1000.0);
    }

    #[test]
    fn an_undetected_fault_is_reported_as_such() {
        let faults = [injected("kill:plant@1", 1_000)];
        let report = build(
            &faults,
            &[event("plant_lost", "controller", 5, 500)],
            |_| 0,
            None,
        );
        assert_eq!(report["all_detected"], false);
        assert!(report["injected"][0]["detected"].is_null());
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
        assert_eq!(report["all_detected"], true);
        assert_eq!(report["reconverged"], true);
        let report = build(
            &faults,
            &[],
            |_| 0,
            Some((vec![2e-2, 1e-3], vec![1e-3, 1e-3])),
        );
        assert_eq!(report["reconverged"], false);
    }
}
