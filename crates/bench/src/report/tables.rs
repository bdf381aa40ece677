//! The Markdown of `bench.md`: the round trips, the loop's rows, the hops, the lockstep
//! rates and the targets' verdicts.

use super::BenchReport;

impl BenchReport {
    /// The tables and verdicts as Markdown.
    pub fn markdown(&self) -> String {
        let m = &self.machine;
        let mut md = format!(
            "# hil bench\n\nMachine: {} ({} cores, kernel {}). Real-time runs of {} s; \
             ping-pongs of {} round trips; two-link SMDOB.\n\n",
            m.cpu, m.cores, m.kernel, self.duration_s, self.round_trips
        );
        md += "## Round trip, two processes pinned to cores 0 and 1 (us)\n\n\
               | method | p50 | p99 | p99.9 | p99.99 | max |\n|---|---:|---:|---:|---:|---:|\n";
        for (name, x) in [
            ("shared cache line (floor)", &self.floor),
            ("iceoryx2 raw, busy-poll", &self.iceoryx2_raw),
            ("iceoryx2 raw, event wake-up", &self.iceoryx2_event),
            ("Unix socket, blocking reads", &self.uds_raw),
        ] {
            md += &format!(
                "| {name} | {} | {} | {} | {} | {} |\n",
                f(x.p50_us),
                f(x.p99_us),
                f(x.p999_us),
                f(x.p9999_us),
                f(x.max_us)
            );
        }
        md += "\n## The control loop (plant -> controller -> plant), round trip: state sent -> \
               torque seen by the plant (us); send-to-send p50: state sent -> torque sent\n\n\
               | run | wait | p50 | p99 | p99.9 | p99.99 | max | send-to-send p50 | misses | \
               cycles | plant overruns | CPU plant | CPU controller |\n\
               |---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n";
        for r in self.realtime.iter().chain(&self.variants) {
            md += &format!(
                "| hil {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {:.1}% | {:.1}% |\n",
                r.name,
                r.wait,
                f(r.p50_us),
                f(r.p99_us),
                f(r.p999_us),
                f(r.p9999_us),
                f(r.max_us),
                f(r.send_to_send_p50_us),
                r.misses,
                r.cycles,
                r.overruns,
                r.cpu_plant * 100.0,
                r.cpu_controller * 100.0
            );
        }
        for t in &self.transports {
            let l = &t.latency;
            md += &format!(
                "| {} loop, 1 kHz, no monitor | - | {} | {} | {} | {} | {} | - | {} | {} | {} | {:.1}% | {:.1}% |\n",
                t.transport,
                f(l.p50_us),
                f(l.p99_us),
                f(l.p999_us),
                f(l.p9999_us),
                f(l.max_us),
                t.misses,
                t.cycles,
                t.overruns,
                t.plant_cpu_share * 100.0,
                t.controller_cpu_share * 100.0
            );
        }
        md += "\n## The round trip by hop, p50 / p99 (us): state sent -> received by the \
               controller, -> torque sent, -> seen by the plant\n\n\
               | run | state hop | answer | torque hop |\n|---|---:|---:|---:|\n";
        for r in self.rows() {
            if let Some(h) = &r.hops {
                let pair = |l: &runtime::timing::LatencyUs| format!("{} / {}", f(l.p50), f(l.p99));
                md += &format!(
                    "| {} | {} | {} | {} |\n",
                    r.name,
                    pair(&h.state_hop),
                    pair(&h.answer),
                    pair(&h.torque_hop)
                );
            }
        }
        md += &self.host_markdown();
        let l = &self.lockstep;
        let runs = |r: &[f64]| {
            r.iter()
                .map(|v| format!("{v:.0}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        md += &format!(
            "\n## Lockstep (cycles/s)\n\n| three processes | without the monitor | two threads \
             (iceoryx2 local) | Unix socket | in-process |\n|---:|---:|---:|---:|---:|\n\
             | {:.0} | {:.0} | {:.0} | {:.0} | {:.0} |\n\nThree processes: the median of \
             {} runs ({}); without the monitor: the median of {} ({}).\n",
            l.three_processes_cycles_per_s,
            l.no_monitor_cycles_per_s,
            l.threads_cycles_per_s,
            l.uds_cycles_per_s,
            l.in_process_cycles_per_s,
            l.three_processes_runs.len(),
            runs(&l.three_processes_runs),
            l.no_monitor_runs.len(),
            runs(&l.no_monitor_runs)
        );
        md += "\n## Targets\n\n| target | reached | numbers |\n|---|---|---|\n";
        for t in &self.targets {
            md += &format!(
                "| {} | {} | {} |\n",
                t.target,
                match t.reached {
                    Some(true) => "yes",
                    Some(false) => "**no**",
                    None => "not measured",
                },
                t.detail
            );
        }
        md += "\nPlant overruns are ticks the plant itself reached more than a period late \
               (the VM was descheduled): a deadline miss that no transport can avoid.\n";
        md
    }
}

/// A latency as the tables write it: two decimals below 100, none above.
pub(super) fn f(x: f64) -> String {
    if x.abs() >= 100.0 {
        format!("{x:.0}")
    } else {
        format!("{x:.2}")
    }
}
