//! `summary.json`, the output contract of a run (docs/ARCHITECTURE.md, section 9).
//!
//! Field order of the structs is the key order of the file. Non-finite numbers (a
//! diverged run) are written as `null` and read back as NaN, so a summary of a failed
//! run still round-trips.

use crate::metrics::{ControllerClaims, Effort, Estimation, Metrics, Tracking};
use ipc_types::messages::Process;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Errors of writing or reading a summary file.
#[derive(Debug, thiserror::Error)]
pub enum SummaryError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: not a valid summary.json: {source}")]
    Json {
        path: PathBuf,
        #[source]
        source: serde_json::Error,
    },
}

/// The whole `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub scenario: String,
    pub controller: String,
    /// "lockstep" or "realtime" (or "inprocess" for a run without IPC).
    pub mode: String,
    pub rate_hz: f64,
    pub duration_s: f64,
    pub dof: u32,
    pub cycles: u64,
    pub tracking: Tracking,
    pub estimation: Estimation,
    pub effort: Effort,
    /// The controller's telemetry against the truth (absent from older summaries).
    #[serde(default)]
    pub controller_claims: ControllerClaims,
    #[serde(with = "empty_if_none")]
    pub timing: Option<Timing>,
    pub recording: RecordingSummary,
    pub processes: ProcessMap,
    /// The run ended braked (the brake engaged and was not re-armed, or the plant stopped
    /// the run): where and why. Omitted when it did not.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub safe_stop_at_end: Option<runtime::reports::SafeStop>,
    /// Faults seen or injected; omitted from the file when None.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub faults: Option<crate::faults::Faults>,
    /// A two-host run, on the plant's host: the network's share of the latency
    /// (bridge to bridge, without the controller host's time). Omitted otherwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub network: Option<runtime::two_host::NetworkShare>,
}

/// `"timing"` group: the plant's counters of the run, in every mode (in lockstep, with
/// no deadline, nothing misses, but torques still saturate or break the contract).
/// Empty (`"timing": {}`) only when the plant left no account.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    /// Percentiles of the on-time latencies; null when no torque was on time.
    pub latency_us: Option<LatencyUs>,
    pub deadline_misses: u64,
    pub max_consecutive_misses: u64,
    /// Why the misses happened (from each cycle's stamps).
    pub misses_by_cause: runtime::timing::MissCauses,
    /// Torques answering an earlier cycle, rejected.
    pub stale_torques: u64,
    /// Torques answering their cycle but sent after its deadline, rejected.
    pub late_torques: u64,
    /// Torques rejected because they were not finite.
    pub nonfinite_torques: u64,
    /// Torques rejected because they were for another number of joints.
    pub malformed_torques: u64,
    /// Cycles whose torque the plant saturated at the actuator limit.
    pub saturated_cycles: u64,
    /// The brake engaged at some point of the run.
    pub safe_stop: bool,
    /// The brake was still engaged when the run ended.
    pub braked_at_end: bool,
    /// Torques claiming to answer a cycle not sent yet, dropped (a contract violation).
    #[serde(default)]
    pub future_torques: u64,
    /// Torques rejected because their stamps were impossible (a contract violation).
    #[serde(default)]
    pub impossible_stamp_torques: u64,
    /// Cycles per second of wall-clock time, as the plant measured its loop; omitted
    /// when the timing was rebuilt without the plant's account.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cycles_per_s: Option<f64>,
}

impl Timing {
    /// The timing group from the plant's (or a rebuilt) cycle accounting.
    pub fn from_counters(c: &runtime::timing::TimingCounters) -> Timing {
        Timing {
            latency_us: c.latency_us,
            deadline_misses: c.deadline_misses,
            max_consecutive_misses: c.max_consecutive_misses,
            misses_by_cause: c.misses_by_cause,
            stale_torques: c.stale_torques,
            late_torques: c.late_torques,
            nonfinite_torques: c.nonfinite_torques,
            malformed_torques: c.malformed_torques,
            saturated_cycles: c.saturated_cycles,
            safe_stop: c.safe_stop,
            braked_at_end: c.braked_at_end,
            future_torques: c.future_torques,
            impossible_stamp_torques: c.impossible_stamp_torques,
            cycles_per_s: None,
        }
    }

    /// The timing group from the plant's own account of its run.
    pub fn from_plant(p: &runtime::reports::PlantTiming) -> Timing {
        Timing {
            cycles_per_s: p.cycles_per_s,
            ..Timing::from_counters(&p.counters)
        }
    }
}

/// `None` is written as `{}` and `{}` read back as `None`.
mod empty_if_none {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    #[derive(Serialize, Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Empty {}

    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Either<T> {
        Empty(Empty),
        Value(T),
    }

    pub fn serialize<T: Serialize, S: Serializer>(v: &Option<T>, s: S) -> Result<S::Ok, S::Error> {
        match v {
            Some(v) => v.serialize(s),
            None => Empty {}.serialize(s),
        }
    }

    pub fn deserialize<'de, T: Deserialize<'de>, D: Deserializer<'de>>(
        d: D,
    ) -> Result<Option<T>, D::Error> {
        Ok(match Either::<T>::deserialize(d)? {
            Either::Empty(_) => None,
            Either::Value(v) => Some(v),
        })
    }
}

/// Latency percentiles in microseconds (state published -> matching torque received),
/// the same type the plant writes.
pub use runtime::timing::LatencyUs;

/// `"recording"` group: cycles stored and samples lost.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RecordingSummary {
    /// Cycles recorded (in every segment).
    pub samples: u64,
    /// Cycles the run should have recorded: the plant's count at the end (for a lost
    /// plant, the cycles it got to; without either, the scenario's rate x duration).
    #[serde(default)]
    pub expected: u64,
    /// Samples lost: the cycles of the run that were not recorded, and the controller's
    /// telemetry samples lost in transport.
    pub lost: u64,
    /// Cycles of the run that no segment holds (a killed monitor, a gap in the streams,
    /// a writer that stopped): the shortfall of `samples` against `expected`.
    #[serde(default)]
    pub unrecorded: u64,
    /// Which ones, as `[first, last]` ranges (the recordings' view; at most
    /// [`RecordingSummary::MAX_RANGES`], the count is exact).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub unrecorded_ranges: Vec<[u64; 2]>,
    /// Why the recording stopped before the end of the run (its writer's error, e.g.
    /// a full disk), as the live monitor saw it. Omitted when it did not.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub writer_error: Option<String>,
}

impl RecordingSummary {
    /// Every cycle of the run is recorded and nothing was lost.
    pub fn is_complete(&self) -> bool {
        self.unrecorded == 0 && self.lost == 0 && self.writer_error.is_none()
    }
}

impl RecordingSummary {
    pub const MAX_RANGES: usize = 100;
}

/// `"processes"`: the pid of each process of the run (its last incarnation), in the
/// contract's order; a process the run did not have is left out.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ProcessMap {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plant: Option<u32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub controller: Option<u32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub monitor: Option<u32>,
}

impl ProcessMap {
    pub fn new() -> Self {
        Self::default()
    }

    /// Sets `process`'s pid (the supervisor is not a process of the run's contract).
    pub fn insert(&mut self, process: Process, pid: u32) {
        match process {
            Process::Plant => self.plant = Some(pid),
            Process::Controller => self.controller = Some(pid),
            Process::Monitor => self.monitor = Some(pid),
            Process::Supervisor | Process::Viewer | Process::Bridge => {}
        }
    }
}

impl Summary {
    /// The summary of `scenario` run by `controller` in `mode` with these metrics;
    /// timing, recording and processes start empty.
    pub fn new(
        scenario: &scenario::Scenario,
        controller: &str,
        mode: &str,
        metrics: Metrics,
    ) -> Summary {
        Summary {
            scenario: scenario.name.clone(),
            controller: controller.to_string(),
            mode: mode.to_string(),
            rate_hz: scenario.run.rate_hz,
            duration_s: scenario.run.duration_s,
            dof: scenario.dof() as u32,
            cycles: scenario.cycles(),
            tracking: metrics.tracking,
            estimation: metrics.estimation,
            effort: metrics.effort,
            controller_claims: metrics.controller_claims,
            timing: None,
            recording: RecordingSummary::default(),
            processes: ProcessMap::new(),
            safe_stop_at_end: None,
            faults: None,
            network: None,
        }
    }

    /// Copies the metric groups into the summary.
    pub fn set_metrics(&mut self, m: Metrics) {
        self.tracking = m.tracking;
        self.estimation = m.estimation;
        self.effort = m.effort;
        self.controller_claims = m.controller_claims;
    }

    /// The summary as pretty JSON with a trailing newline.
    pub fn to_json_string(&self) -> String {
        // Serializing these plain types into a String cannot fail.
        let mut s = serde_json::to_string_pretty(self).expect("summary serializes");
        s.push('\n');
        s
    }

    /// Writes `summary.json` (pretty, trailing newline).
    pub fn write_json(&self, path: impl AsRef<Path>) -> Result<(), SummaryError> {
        let path = path.as_ref();
        runtime::out_file::write_replacing(path, self.to_json_string().as_bytes()).map_err(
            |source| SummaryError::Io {
                path: path.to_path_buf(),
                source,
            },
        )
    }

    /// Reads a `summary.json` written by [`Summary::write_json`].
    pub fn read_json(path: impl AsRef<Path>) -> Result<Self, SummaryError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| SummaryError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        serde_json::from_str(&text).map_err(|source| SummaryError::Json {
            path: path.to_path_buf(),
            source,
        })
    }
}

/// Serde adapter for per-joint arrays: NaN/inf are written as `null` (JSON has no
/// non-finite numbers) and `null` reads back as NaN.
pub(crate) mod nullable_vec {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &[f64], s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(v.iter().map(|x| x.is_finite().then_some(*x)))
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
        let v: Vec<Option<f64>> = Vec::deserialize(d)?;
        Ok(v.into_iter().map(|x| x.unwrap_or(f64::NAN)).collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserializer;
    use serde::de::{IgnoredAny, MapAccess, Visitor};
    use std::fmt;

    /// The key tree of a JSON text in file order (serde_json's own Value sorts keys
    /// unless its preserve_order feature is on, which would leak into other crates).
    #[derive(Debug, PartialEq)]
    struct Keys(Vec<(String, Keys)>);

    impl<'de> Deserialize<'de> for Keys {
        fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
            struct V;
            impl<'de> Visitor<'de> for V {
                type Value = Keys;
                fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                    f.write_str("any JSON value")
                }
                fn visit_map<A: MapAccess<'de>>(self, mut a: A) -> Result<Keys, A::Error> {
                    let mut out = Vec::new();
                    while let Some(k) = a.next_key::<String>()? {
                        out.push((k, a.next_value::<Keys>()?));
                    }
                    Ok(Keys(out))
                }
                fn visit_seq<A: serde::de::SeqAccess<'de>>(
                    self,
                    mut a: A,
                ) -> Result<Keys, A::Error> {
                    while a.next_element::<IgnoredAny>()?.is_some() {}
                    Ok(Keys(vec![]))
                }
                fn visit_f64<E>(self, _: f64) -> Result<Keys, E> {
                    Ok(Keys(vec![]))
                }
                fn visit_u64<E>(self, _: u64) -> Result<Keys, E> {
                    Ok(Keys(vec![]))
                }
                fn visit_i64<E>(self, _: i64) -> Result<Keys, E> {
                    Ok(Keys(vec![]))
                }
                fn visit_bool<E>(self, _: bool) -> Result<Keys, E> {
                    Ok(Keys(vec![]))
                }
                fn visit_str<E>(self, _: &str) -> Result<Keys, E> {
                    Ok(Keys(vec![]))
                }
                fn visit_unit<E>(self) -> Result<Keys, E> {
                    Ok(Keys(vec![]))
                }
            }
            d.deserialize_any(V)
        }
    }

    impl Keys {
        fn names(&self) -> Vec<&str> {
            self.0.iter().map(|(k, _)| k.as_str()).collect()
        }
        fn get(&self, name: &str) -> &Keys {
            &self.0.iter().find(|(k, _)| k == name).expect(name).1
        }
    }

    fn sample(timing: Option<Timing>) -> Summary {
        Summary {
            scenario: "two_link".into(),
            controller: "smdob".into(),
            mode: "lockstep".into(),
            rate_hz: 1000.0,
            duration_s: 40.0,
            dof: 2,
            cycles: 40_000,
            tracking: Tracking {
                rms_e1: vec![1e-3, 2e-3],
                rms_e1_second_half: vec![1e-4, 2e-4],
                max_abs_e1_second_half: vec![3e-4, f64::NAN],
            },
            estimation: Estimation {
                rms_dtilde_second_half: vec![0.01, 0.02],
            },
            effort: Effort {
                rms_u: vec![5.0, 6.0],
                tv_u: vec![10.0, 20.0],
            },
            controller_claims: ControllerClaims {
                cycles: 40_000,
                rms_e1_second_half: vec![1e-4, 2e-4],
                rms_dtilde_second_half: vec![0.01, 0.02],
                max_abs_e1_error: vec![0.0, 0.0],
                max_abs_nominal_acc_error: vec![0.0, 0.0],
            },
            timing,
            recording: RecordingSummary {
                samples: 40_000,
                ..Default::default()
            },
            processes: ProcessMap {
                plant: Some(11),
                controller: Some(12),
                monitor: Some(13),
            },
            safe_stop_at_end: None,
            faults: None,
            network: None,
        }
    }

    fn full_timing() -> Option<Timing> {
        Some(Timing {
            latency_us: Some(LatencyUs {
                p50: 2.0,
                p99: 5.0,
                p999: 9.0,
                p9999: 20.0,
                max: 40.0,
            }),
            cycles_per_s: Some(250_000.0),
            ..Default::default()
        })
    }

    /// The plant's account of a lockstep run of 3 cycles in 2 ms, two of them saturated,
    /// one torque with impossible stamps and one answering a future cycle.
    fn lockstep_plant() -> runtime::reports::PlantTiming {
        let mut t = runtime::timing::CycleTiming::new();
        for _ in 0..3 {
            t.on_time(1_000);
        }
        t.saturated();
        t.saturated();
        t.impossible_stamps();
        t.future(1);
        runtime::reports::PlantTiming {
            mode: runtime::cli::Mode::Lockstep,
            cycles: 3,
            overruns: 0,
            late_ticks: 0,
            cpu_share: 0.5,
            wall_s: 0.002,
            cycles_per_s: Some(1500.0),
            counters: t.counters(),
            latency_curve_us: Vec::new(),
            round_trip_curve_us: Vec::new(),
            realtime: Default::default(),
            stopped: None,
            events: Vec::new(),
            wake_ups: Default::default(),
        }
    }

    #[test]
    fn a_lockstep_summary_carries_the_plants_counters_and_its_rate() {
        let mut s = sample(None);
        crate::report::apply_plant(&mut s, Some(lockstep_plant()));
        let t = s
            .timing
            .as_ref()
            .expect("a lockstep run has its timing group");
        assert_eq!(t.saturated_cycles, 2);
        assert_eq!((t.impossible_stamp_torques, t.future_torques), (1, 1));
        assert_eq!(t.cycles_per_s, Some(1500.0));
        let back: Summary = serde_json::from_str(&s.to_json_string()).unwrap();
        assert_eq!(back.timing, s.timing);
    }

    #[test]
    fn a_timing_group_without_the_new_fields_still_reads() {
        let mut text = sample(full_timing()).to_json_string();
        for key in ["future_torques", "impossible_stamp_torques", "cycles_per_s"] {
            let at = text.find(&format!("\"{key}\"")).expect(key);
            let end = at + text[at..].find('\n').unwrap();
            text.replace_range(at..=end, "");
        }
        // The last field left ends the object: drop its comma.
        let text = text.replace("\"braked_at_end\": false,", "\"braked_at_end\": false");
        let back: Summary = serde_json::from_str(&text).unwrap();
        let t = back.timing.unwrap();
        assert_eq!((t.future_torques, t.cycles_per_s), (0, None));
    }

    #[test]
    fn summary_has_contract_keys_in_order() {
        let text = sample(full_timing()).to_json_string();
        let keys: Keys = serde_json::from_str(&text).unwrap();
        assert_eq!(
            keys.names(),
            [
                "scenario",
                "controller",
                "mode",
                "rate_hz",
                "duration_s",
                "dof",
                "cycles",
                "tracking",
                "estimation",
                "effort",
                "controller_claims",
                "timing",
                "recording",
                "processes"
            ]
        );
        assert_eq!(
            keys.get("tracking").names(),
            ["rms_e1", "rms_e1_second_half", "max_abs_e1_second_half"]
        );
        assert_eq!(keys.get("estimation").names(), ["rms_dtilde_second_half"]);
        assert_eq!(keys.get("effort").names(), ["rms_u", "tv_u"]);
        assert_eq!(
            keys.get("controller_claims").names(),
            [
                "cycles",
                "rms_e1_second_half",
                "rms_dtilde_second_half",
                "max_abs_e1_error",
                "max_abs_nominal_acc_error"
            ]
        );
        assert_eq!(
            keys.get("timing").names(),
            [
                "latency_us",
                "deadline_misses",
                "max_consecutive_misses",
                "misses_by_cause",
                "stale_torques",
                "late_torques",
                "nonfinite_torques",
                "malformed_torques",
                "saturated_cycles",
                "safe_stop",
                "braked_at_end",
                "future_torques",
                "impossible_stamp_torques",
                "cycles_per_s"
            ]
        );
        assert_eq!(
            keys.get("timing").get("latency_us").names(),
            ["p50", "p99", "p999", "p9999", "max"]
        );
        assert_eq!(
            keys.get("recording").names(),
            ["samples", "expected", "lost", "unrecorded"]
        );
        assert_eq!(
            keys.get("processes").names(),
            ["plant", "controller", "monitor"]
        );
        assert!(text.ends_with("}\n"));
    }

    #[test]
    fn empty_timing_and_processes_write_empty_objects() {
        let mut s = sample(None);
        s.processes = ProcessMap::new();
        let text = s.to_json_string();
        assert!(text.contains("\"timing\": {}"), "{text}");
        let back: Summary = serde_json::from_str(&text).unwrap();
        assert_eq!(back.timing, None);
        assert!(text.contains("\"processes\": {}"), "{text}");
        assert!(!text.contains("faults"));
    }

    #[test]
    fn faults_group_comes_after_processes() {
        let mut s = sample(None);
        s.faults = Some(crate::faults::Faults {
            cycles_without_telemetry: Some(1),
            ..Default::default()
        });
        let keys: Keys = serde_json::from_str(&s.to_json_string()).unwrap();
        assert_eq!(keys.names().last(), Some(&"faults"));
        assert_eq!(keys.names()[keys.names().len() - 2], "processes");
    }

    #[test]
    fn summary_round_trips_through_file_with_nan_as_null() {
        let dir = std::env::temp_dir().join(format!("monitor-summary-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("summary.json");
        let s = sample(full_timing());
        s.write_json(&path).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.contains("null"), "NaN is written as null");
        let back = Summary::read_json(&path).unwrap();
        assert!(back.tracking.max_abs_e1_second_half[1].is_nan());
        // NaN != NaN, so compare the rest with the NaN replaced.
        let mut a = s.clone();
        let mut b = back;
        a.tracking.max_abs_e1_second_half[1] = 0.0;
        b.tracking.max_abs_e1_second_half[1] = 0.0;
        assert_eq!(a, b);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn reading_a_broken_summary_is_an_error_value() {
        let dir = std::env::temp_dir().join(format!("monitor-badsum-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("summary.json");
        std::fs::write(&path, "{\"scenario\": 3}").unwrap();
        assert!(matches!(
            Summary::read_json(&path),
            Err(SummaryError::Json { .. })
        ));
        assert!(matches!(
            Summary::read_json(dir.join("nope.json")),
            Err(SummaryError::Io { .. })
        ));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
