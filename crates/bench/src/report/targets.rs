//! The benchmark's targets as data: each is a measured value, the bound it must keep to
//! and where that bound comes from; [`judge`] renders every one the same way.

use super::{BenchReport, ProcessRun, Target};
use crate::host::CyclictestRun;

/// How a measured value must compare with its threshold.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Bound {
    AtMost,
    Below,
    AtLeast,
}

/// What a target's numbers count.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Unit {
    Us,
    Misses,
    CyclesPerS,
    /// A share of one core (0-1), written as a percentage.
    CoreShare,
    Cycles,
}

impl Unit {
    fn show(self, x: f64) -> String {
        match self {
            Unit::Us => format!("{} us", super::tables::f(x)),
            Unit::Misses => format!("{x:.0} misses"),
            Unit::CyclesPerS => format!("{x:.0} cycles/s"),
            Unit::CoreShare => format!("{:.1}% of a core", x * 100.0),
            Unit::Cycles => format!("{x:.0} cycles"),
        }
    }
}

/// One target: `value` against `threshold` (`None`: not measured, a tool was missing).
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Rule {
    pub name: String,
    pub value: f64,
    pub bound: Bound,
    pub threshold: Option<f64>,
    pub unit: Unit,
    /// Where the threshold comes from, and the numbers beside it.
    pub text: String,
}

fn rule(
    name: impl Into<String>,
    value: f64,
    bound: Bound,
    threshold: Option<f64>,
    unit: Unit,
    text: impl Into<String>,
) -> Rule {
    Rule {
        name: name.into(),
        value,
        bound,
        threshold,
        unit,
        text: text.into(),
    }
}

/// A rule's verdict and its numbers; `not_measured` says why a rule without a threshold
/// has none.
pub(super) fn judge(rule: &Rule, not_measured: &str) -> Target {
    let Some(threshold) = rule.threshold else {
        return Target {
            target: rule.name.clone(),
            reached: None,
            detail: format!("not measured: {not_measured}"),
        };
    };
    let reached = match rule.bound {
        Bound::AtMost => rule.value <= threshold,
        Bound::Below => rule.value < threshold,
        Bound::AtLeast => rule.value >= threshold,
    };
    let relation = match rule.bound {
        Bound::AtMost => "at most",
        Bound::Below => "below",
        Bound::AtLeast => "at least",
    };
    let mut detail = format!(
        "{} vs {relation} {}",
        rule.unit.show(rule.value),
        rule.unit.show(threshold)
    );
    if !rule.text.is_empty() {
        detail += ": ";
        detail += &rule.text;
    }
    Target {
        target: rule.name.clone(),
        reached: Some(reached),
        detail,
    }
}

impl BenchReport {
    /// The targets, each with its verdict.
    pub(super) fn judge(&self) -> Vec<Target> {
        let not_measured = &self.host.cyclictest;
        self.rules()
            .iter()
            .map(|r| judge(r, not_measured))
            .collect()
    }

    /// Every target this report has the runs for.
    pub(super) fn rules(&self) -> Vec<Rule> {
        let mut rules = Vec::new();
        if let Some(r) = self.at_rate(1000) {
            rules.extend(self.rules_at_1khz(r));
        }
        if let Some(r) = self.at_rate(10_000) {
            rules.extend(self.rules_at_10khz(r));
        }
        rules.extend(self.rules_of_margins());
        rules.extend(self.rules_of_languages());
        rules.extend(self.rules_of_lockstep());
        rules
    }

    fn rules_at_1khz(&self, r: &ProcessRun) -> Vec<Rule> {
        use Bound::*;
        use Unit::*;
        let d = self.duration_s;
        let misses = r.misses as f64;
        let host = &r.host;
        let mut rules = Vec::new();
        if let Some(passed) = host.deadlines_passed {
            rules.push(rule(
                format!(
                    "1 kHz misses over {d} s within the deadlines cyclictest's late wake-ups passed"
                ),
                misses,
                AtMost,
                Some(passed as f64),
                Misses,
                "deadlines passed by cyclictest's wake-ups later than 1 ms (it skips the \
                 periods a stall covers; the loop runs each)",
            ));
        }
        if let (Some(scaled), Some(steal)) = (host.deadlines_at_run_steal, host.steal) {
            rules.push(rule(
                format!(
                    "1 kHz misses over {d} s within cyclictest's deadlines passed, at the host's steal during the run"
                ),
                misses,
                AtMost,
                Some(scaled),
                Misses,
                format!(
                    "{} deadlines passed beside it while the host stole {:.0} ms of the two \
                     cores, {:.0} ms during the run",
                    host.deadlines_passed.unwrap_or(0),
                    steal.cyclictest_ms,
                    steal.run_ms
                ),
            ));
        }
        rules.push(rule(
            format!("1 kHz misses over {d} s with the monitor within the host's expected"),
            misses,
            AtMost,
            host.misses.map(|m| m as f64),
            Misses,
            format!(
                "cyclictest's wake-ups later than 1 ms beside it (probe: {:.0} gaps)",
                host.probe_gaps.unwrap_or(0.0)
            ),
        ));
        let causes = &r.misses_by_cause;
        rules.push(rule(
            "every 1 kHz miss classified",
            causes.classified() as f64,
            AtLeast,
            Some(misses),
            Misses,
            causes.describe(),
        ));
        let window = self.window(&r.name);
        let cyclictest =
            |pick: fn(&CyclictestRun) -> f64| window.and_then(|w| w.cyclictest_us(pick));
        rules.push(rule(
            "1 kHz p99.9 within cyclictest's p99.9 (same cores, same run)",
            r.p999_us,
            AtMost,
            cyclictest(|c| c.p999_us),
            Us,
            "cyclictest's p99.9 beside it",
        ));
        rules.push(rule(
            "1 kHz p99 within half of cyclictest's p99",
            r.p99_us,
            AtMost,
            cyclictest(|c| c.p99_us).map(|p99| 0.5 * p99),
            Us,
            "half of cyclictest's p99 beside it",
        ));
        if let Some(floor) = host.pause_floor {
            // Beyond the probe's grid, any p99 is within what the pauses impose.
            let allowed = floor
                .p99_independent_us
                .map_or(f64::INFINITY, |x| r.p50_us + x);
            rules.push(rule(
                "1 kHz p99 within p50 + what the host's pauses alone impose at p99",
                r.p99_us,
                AtMost,
                Some(allowed),
                Us,
                format!(
                    "p50 {} us + the probe's pause floor beside it, {} us",
                    super::tables::f(r.p50_us),
                    floor.p99_range()
                ),
            ));
        }
        let raw = &self.iceoryx2_raw;
        rules.push(rule(
            "1 kHz p50 within 2x of raw iceoryx2 busy-poll",
            r.p50_us,
            AtMost,
            Some(2.0 * raw.p50_us),
            Us,
            format!(
                "2 x raw iceoryx2's p50, {} us",
                super::tables::f(raw.p50_us)
            ),
        ));
        rules.push(rule(
            "1 kHz p99 below the Unix socket's p50",
            r.p99_us,
            Below,
            Some(self.uds_raw.p50_us),
            Us,
            "",
        ));
        rules.push(rule(
            "1 kHz p99.9 below the Unix socket's p99",
            r.p999_us,
            Below,
            Some(self.uds_raw.p99_us),
            Us,
            "",
        ));
        rules.push(cpu_rule(
            "plant and controller each below 15% of a core at 1 kHz (hybrid)",
            r,
            0.15,
        ));
        rules
    }

    fn rules_at_10khz(&self, r: &ProcessRun) -> Vec<Rule> {
        let d = self.duration_s;
        vec![
            rule(
                format!("10 kHz misses over {d} s within 1.5x the host's expected"),
                r.misses as f64,
                Bound::AtMost,
                r.host.misses.map(|m| 1.5 * m as f64),
                Unit::Misses,
                format!(
                    "1.5 x {} cyclictest wake-ups later than 100 us",
                    r.host.misses.unwrap_or(0)
                ),
            ),
            cpu_rule(
                "plant and controller each below 70% of a core at 10 kHz",
                r,
                0.7,
            ),
        ]
    }

    /// Each rate's adaptive margins against its fixed-margin variant.
    fn rules_of_margins(&self) -> Vec<Rule> {
        let mut rules = Vec::new();
        for adaptive in &self.realtime {
            let fixed_name = format!("{}-fixed-margin", adaptive.name);
            let Some(fixed) = self.variants.iter().find(|v| v.name == fixed_name) else {
                continue;
            };
            let cpu = |r: &ProcessRun| r.cpu_plant + r.cpu_controller;
            let slack = adaptive.host.misses.unwrap_or(0);
            rules.push(rule(
                format!(
                    "{}: adaptive margins cost less CPU than fixed",
                    adaptive.name
                ),
                cpu(adaptive),
                Bound::Below,
                Some(cpu(fixed)),
                Unit::CoreShare,
                "plant + controller, adaptive vs fixed",
            ));
            rules.push(rule(
                format!(
                    "{}: adaptive margins miss no more than fixed + the host's expected",
                    adaptive.name
                ),
                adaptive.misses as f64,
                Bound::AtMost,
                Some((fixed.misses + slack) as f64),
                Unit::Misses,
                format!("fixed {} + the host's expected {slack}", fixed.misses),
            ));
        }
        rules
    }

    /// A Python controller on the client library against the built-in one, same bench.
    fn rules_of_languages(&self) -> Vec<Rule> {
        let row = |name: &str| self.variants.iter().find(|v| v.name == name);
        let (Some(builtin), Some(constant)) = (
            self.at_rate(1000),
            row(crate::languages::PYTHON_CONSTANT_ROW),
        ) else {
            return Vec::new();
        };
        let smdob = row(crate::languages::PYTHON_SMDOB_ROW).map_or("not run".to_string(), |r| {
            format!("{} us", super::tables::f(r.p50_us))
        });
        vec![rule(
            "1 kHz p50 of a Python constant-torque controller within 3x the built-in's",
            constant.p50_us,
            Bound::AtMost,
            Some(3.0 * builtin.p50_us),
            Unit::Us,
            format!(
                "built-in {} us; the Python smdob example {smdob}",
                super::tables::f(builtin.p50_us)
            ),
        )]
    }

    fn rules_of_lockstep(&self) -> Vec<Rule> {
        use Bound::*;
        use Unit::*;
        let l = &self.lockstep;
        let raw = &self.iceoryx2_raw;
        let raw_rate = 1e6 / raw.p50_us.max(1e-9);
        vec![
            rule(
                "lockstep, three processes, at least 0.5x the raw busy-poll round-trip rate",
                l.three_processes_cycles_per_s,
                AtLeast,
                Some(0.5 * raw_rate),
                CyclesPerS,
                format!(
                    "median of {}; 0.5 x 1 / {} us; without the monitor {:.0}",
                    l.three_processes_runs.len(),
                    super::tables::f(raw.p50_us),
                    l.no_monitor_cycles_per_s
                ),
            ),
            rule(
                "lockstep at least 100 000 cycles/s with three processes",
                l.three_processes_cycles_per_s,
                AtLeast,
                Some(100_000.0),
                CyclesPerS,
                format!(
                    "{:.0}% of in-process {:.0}",
                    100.0 * l.three_processes_cycles_per_s / l.in_process_cycles_per_s,
                    l.in_process_cycles_per_s
                ),
            ),
            rule(
                "lockstep: the monitor recorded every cycle",
                l.recorded as f64,
                AtLeast,
                Some(l.cycles as f64),
                Cycles,
                "",
            ),
            rule(
                "lockstep: the monitor lost no sample",
                l.lost as f64,
                AtMost,
                Some(0.0),
                Cycles,
                "",
            ),
        ]
    }
}

/// Plant and controller each below `limit` of a core: the busier of the two against it.
fn cpu_rule(name: &str, r: &ProcessRun, limit: f64) -> Rule {
    rule(
        name,
        r.cpu_plant.max(r.cpu_controller),
        Bound::Below,
        Some(limit),
        Unit::CoreShare,
        format!(
            "plant {:.1}%, controller {:.1}%",
            r.cpu_plant * 100.0,
            r.cpu_controller * 100.0
        ),
    )
}
