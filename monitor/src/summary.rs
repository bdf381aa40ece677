//! `summary.json`, the output contract of a run (DESIGN.md section 6).
//!
//! Field order of the structs is the key order of the file. Non-finite numbers (a
//! diverged run) are written as `null` and read back as NaN, so a summary of a failed
//! run still round-trips.

use crate::metrics::{Effort, Estimation, Metrics, Tracking};
use serde::de::{MapAccess, Visitor};
use serde::ser::SerializeMap;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::fmt;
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
    pub timing: Timing,
    pub recording: RecordingSummary,
    pub processes: ProcessMap,
    /// Fault-injection results; omitted from the file when None.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub faults: Option<serde_json::Value>,
}

/// `"timing"` group; every field is optional and omitted when None, so an
/// in-process run writes `"timing": {}`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub latency_us: Option<LatencyUs>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub deadline_misses: Option<u64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_consecutive_misses: Option<u64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stale_torques: Option<u64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub safe_stop: Option<bool>,
    /// Cycles whose torque the plant saturated at the actuator limit.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub saturated_cycles: Option<u64>,
    /// Torques rejected because they were not finite.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nonfinite_torques: Option<u64>,
}

impl Timing {
    /// The timing group from the plant's (or a rebuilt) cycle accounting.
    pub fn from_counters(c: &ipc_types::timing::TimingCounters) -> Timing {
        Timing {
            latency_us: c.latency_us,
            deadline_misses: Some(c.deadline_misses),
            max_consecutive_misses: Some(c.max_consecutive_misses),
            stale_torques: Some(c.stale_torques),
            safe_stop: Some(c.safe_stop),
            saturated_cycles: Some(c.saturated_cycles),
            nonfinite_torques: Some(c.nonfinite_torques),
        }
    }
}

/// Latency percentiles in microseconds (state published -> matching torque received),
/// the same type the plant writes.
pub use ipc_types::timing::LatencyUs;

/// `"recording"` group: cycles stored and cycles lost (gaps, drops).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RecordingSummary {
    pub samples: u64,
    pub lost: u64,
}

/// `"processes"`: process name -> pid, kept in insertion order (plant, controller,
/// monitor) rather than sorted, so the file reads like the contract.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ProcessMap(pub Vec<(String, u32)>);

impl ProcessMap {
    pub fn new() -> Self {
        Self::default()
    }
    /// Sets `name`'s pid, replacing an earlier entry of the same name in place.
    pub fn insert(&mut self, name: impl Into<String>, pid: u32) {
        let name = name.into();
        match self.0.iter_mut().find(|(n, _)| *n == name) {
            Some(entry) => entry.1 = pid,
            None => self.0.push((name, pid)),
        }
    }
    pub fn get(&self, name: &str) -> Option<u32> {
        self.0.iter().find(|(n, _)| n == name).map(|(_, p)| *p)
    }
}

impl<S: Into<String>> FromIterator<(S, u32)> for ProcessMap {
    fn from_iter<I: IntoIterator<Item = (S, u32)>>(iter: I) -> Self {
        let mut m = Self::new();
        for (n, p) in iter {
            m.insert(n, p);
        }
        m
    }
}

impl Serialize for ProcessMap {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut map = s.serialize_map(Some(self.0.len()))?;
        for (n, p) in &self.0 {
            map.serialize_entry(n, p)?;
        }
        map.end()
    }
}

impl<'de> Deserialize<'de> for ProcessMap {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = ProcessMap;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a map of process name to pid")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut a: A) -> Result<ProcessMap, A::Error> {
                let mut m = ProcessMap::new();
                while let Some((n, p)) = a.next_entry::<String, u32>()? {
                    m.insert(n, p);
                }
                Ok(m)
            }
        }
        d.deserialize_map(V)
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
            timing: Timing::default(),
            recording: RecordingSummary::default(),
            processes: ProcessMap::new(),
            faults: None,
        }
    }

    /// Copies the three metric groups into the summary.
    pub fn set_metrics(&mut self, m: Metrics) {
        self.tracking = m.tracking;
        self.estimation = m.estimation;
        self.effort = m.effort;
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
        std::fs::write(path, self.to_json_string()).map_err(|source| SummaryError::Io {
            path: path.to_path_buf(),
            source,
        })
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
    use serde::de::IgnoredAny;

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

    fn sample(timing: Timing) -> Summary {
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
            timing,
            recording: RecordingSummary {
                samples: 40_000,
                lost: 0,
            },
            processes: [("plant", 11), ("controller", 12), ("monitor", 13)]
                .into_iter()
                .collect(),
            faults: None,
        }
    }

    fn full_timing() -> Timing {
        Timing {
            latency_us: Some(LatencyUs {
                p50: 2.0,
                p99: 5.0,
                p999: 9.0,
                p9999: 20.0,
                max: 40.0,
            }),
            deadline_misses: Some(0),
            max_consecutive_misses: Some(0),
            stale_torques: Some(0),
            safe_stop: Some(false),
            saturated_cycles: None,
            nonfinite_torques: None,
        }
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
            keys.get("timing").names(),
            [
                "latency_us",
                "deadline_misses",
                "max_consecutive_misses",
                "stale_torques",
                "safe_stop"
            ]
        );
        assert_eq!(
            keys.get("timing").get("latency_us").names(),
            ["p50", "p99", "p999", "p9999", "max"]
        );
        assert_eq!(keys.get("recording").names(), ["samples", "lost"]);
        assert_eq!(
            keys.get("processes").names(),
            ["plant", "controller", "monitor"]
        );
        assert!(text.ends_with("}\n"));
    }

    #[test]
    fn empty_timing_and_processes_write_empty_objects() {
        let mut s = sample(Timing::default());
        s.processes = ProcessMap::new();
        let text = s.to_json_string();
        assert!(text.contains("\"timing\": {}"), "{text}");
        assert!(text.contains("\"processes\": {}"), "{text}");
        assert!(!text.contains("faults"));
    }

    #[test]
    fn faults_group_comes_after_processes() {
        let mut s = sample(Timing::default());
        s.faults = Some(serde_json::json!({"injected": 1}));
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
