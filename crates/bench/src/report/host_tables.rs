//! The real-time rows of `bench.md` against the host's floor: cyclictest, the probe,
//! the steal time, the host's settings, and every miss by cause.

use super::BenchReport;
use super::tables::f;
use crate::host::HostFloor;
use runtime::timing::MissCauses;

impl BenchReport {
    /// Every real-time row with its host floor and its misses by cause.
    pub(super) fn rows(&self) -> Vec<Row<'_>> {
        let runs = self.realtime.iter().chain(&self.variants).map(|r| Row {
            name: format!("hil {}", r.name),
            key: r.name.clone(),
            latency: [r.p50_us, r.p99_us, r.p999_us, r.max_us],
            misses: r.misses,
            causes: &r.misses_by_cause,
            hops: r.hops_us,
            host: r.host,
        });
        let loops = self.transports.iter().map(|t| Row {
            name: format!("{} loop, no monitor", t.transport),
            key: format!("{}-loop-1000", t.transport),
            latency: [
                t.latency.p50_us,
                t.latency.p99_us,
                t.latency.p999_us,
                t.latency.max_us,
            ],
            misses: t.misses,
            causes: &t.misses_by_cause,
            hops: t.hops_us,
            host: t.host,
        });
        runs.chain(loops).collect()
    }

    /// The loop beside cyclictest and the probe, and every miss by cause.
    pub(super) fn host_markdown(&self) -> String {
        let mut md = format!(
            "\n## Real time against the host's floor\n\ncyclictest ({}) on the same cores at the \
             loop's period, half the run's length right before it and half right after; the \
             clock-gap probe (pinned SCHED_FIFO spin, resting a tenth of the time) beside it, scaled to the run's length. \
             Latencies in us; the loop's are state sent -> torque seen (two hops), \
             cyclictest's one timer wake-up.\n\n\
             The pause floor is what the host's pauses alone add to a round trip at p99, \
             from the probe: the range runs from pauses of both cores at once to \
             independent ones.\n\n\
             Deadlines passed: the deadlines cyclictest's late wake-ups passed (a stall \
             of 62 periods is one late wake-up to cyclictest, which skips the periods it \
             covered, and 62 misses to a loop that runs every period).\n\n\
             Steal: the time the host's own clock says it took from the two cores (the \
             guest kernel's steal time), during cyclictest's windows and during the run; \
             at the run's steal: the deadlines passed scaled by the two.\n\n\
             | run | loop p50 | p99 | p99.9 | max | misses | host expected | deadlines \
             passed | steal ms beside / run | at the run's steal | probe gaps | pause floor p99 \
             | cyclictest p50 | p99 | p99.9 | max |\n\
             |---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
            self.host.cyclictest
        );
        let or_dash = |x: Option<String>| x.unwrap_or_else(|| "-".into());
        for row in self.rows() {
            let w = self.window(&row.key);
            let ct = |pick: fn(&crate::host::CyclictestRun) -> f64| {
                or_dash(w.and_then(|w| w.cyclictest_us(pick)).map(f))
            };
            let [p50, p99, p999, max] = row.latency.map(f);
            md += &format!(
                "| {} | {p50} | {p99} | {p999} | {max} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
                row.name,
                row.misses,
                or_dash(row.host.misses.map(|e| e.to_string())),
                or_dash(row.host.deadlines_passed.map(|e| e.to_string())),
                or_dash(
                    row.host
                        .steal
                        .map(|s| format!("{:.0} / {:.0}", s.cyclictest_ms, s.run_ms))
                ),
                or_dash(row.host.deadlines_at_run_steal.map(|e| format!("{e:.0}"))),
                or_dash(row.host.probe_gaps.map(|p| format!("{p:.0}"))),
                or_dash(row.host.pause_floor.map(|p| p.p99_range())),
                ct(|c| c.p50_us),
                ct(|c| c.p99_us),
                ct(|c| c.p999_us),
                ct(|c| c.max_us),
            );
        }
        md += &self.periodic_markdown();
        md += &self.settings_markdown();
        md += "\n### Every miss by cause\n\nThe last column: how many of the run's streaks \
               of misses began within 6 % of a period around one phase of it, for the longest \
               period of 10 ms to 1 s they bunch at (at random about 6 % would; `-`: no period, \
               or fewer than 20 streaks).\n\n| run | misses | controller woke late | \
               controller computed late | torque seen late | controller silent | plant late \
               at the tick | with a host stall | miss streaks at one phase |\n\
               |---|---:|---:|---:|---:|---:|---:|---:|---:|\n";
        for row in self.rows() {
            let c = row.causes;
            let periodic = row.host.periodic_misses.map_or("-".into(), |p| {
                format!(
                    "{} of {} ({} ms period)",
                    p.in_window, p.stalls, p.period_ms
                )
            });
            md += &format!(
                "| {} | {} | {} | {} | {} | {} | {} | {} | {periodic} |\n",
                row.name,
                row.misses,
                c.controller_woke_late,
                c.controller_computed_late,
                c.torque_seen_late,
                c.controller_silent,
                c.plant_late_at_tick,
                c.with_host_stall
            );
        }
        md
    }
}

impl BenchReport {
    /// Whether the probes found the host's stalls bunched at one phase of a period.
    fn periodic_markdown(&self) -> String {
        let probes: Vec<_> = self
            .host
            .windows
            .values()
            .flat_map(|w| [&w.probe_before, &w.probe_after])
            .collect();
        let found: Vec<_> = probes.iter().filter_map(|p| p.periodic_stalls).collect();
        if found.is_empty() {
            return format!(
                "\nThe probes' stalls kept to no period in any of their {} windows.\n",
                probes.len()
            );
        }
        let mut periods: Vec<String> = found.iter().map(|p| p.period_ms.to_string()).collect();
        periods.sort();
        periods.dedup();
        let (lo, hi) = found
            .iter()
            .map(|p| p.share() * 100.0)
            .fold((f64::INFINITY, 0.0f64), |(l, h), s| (l.min(s), h.max(s)));
        format!(
            "\nThe probes' stalls kept to one phase of a period in {} of their {} windows \
             (period {} ms; {lo:.0}-{hi:.0} % of the stalls within 6 % of the period around \
             one phase, where 6 % would be chance): the host stalls every vCPU at once, on \
             its own clock.\n",
            found.len(),
            probes.len(),
            periods.join(", "),
        )
    }

    /// What this host has of a real-time host's settings.
    fn settings_markdown(&self) -> String {
        let settings = &self.host.settings;
        let off = settings.iter().filter(|s| s.ok == Some(false)).count();
        let checked = settings.iter().filter(|s| s.ok.is_some()).count();
        let mut md = format!(
            "\n### The host's real-time settings\n\n{off} of the {checked} checked settings \
             are not those of a real-time host (docs/REALTIME.md, \"Making a host better\"); \
             the rows above are judged against the floor measured beside them.\n\n\
             | setting | this host | a real-time host | as wanted |\n|---|---|---|---|\n"
        );
        for s in settings {
            let ok = match s.ok {
                Some(true) => "yes",
                Some(false) => "**no**",
                None => "-",
            };
            md += &format!("| {} | {} | {} | {ok} |\n", s.setting, s.found, s.wanted);
        }
        md
    }
}

/// A real-time row of the tables.
pub(super) struct Row<'a> {
    pub(super) name: String,
    /// Its host window's key.
    pub(super) key: String,
    /// p50, p99, p99.9, max (us).
    pub(super) latency: [f64; 4],
    pub(super) misses: u64,
    pub(super) causes: &'a MissCauses,
    pub(super) hops: Option<runtime::timing::HopsUs>,
    pub(super) host: HostFloor,
}
