//! The host's real-time settings, read before the runs: what a host needs for the loop
//! to reach its own floor (docs/REALTIME.md, "Making a host better"), and what this one
//! has. Read from `/proc` and `/sys`; nothing is changed.

use serde::Serialize;
use std::path::Path;

/// One setting: what this host has beside what a real-time host has.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Setting {
    pub setting: &'static str,
    /// What this host has (or why it could not be read).
    pub found: String,
    /// What a real-time host has.
    pub wanted: String,
    /// `None`: for information (no value is right for every loop, or not readable).
    pub ok: Option<bool>,
}

/// Every setting, read under `root` (`/` on a real host) for the loop's `cores`.
pub fn check(root: &Path, cores: &[usize]) -> Vec<Setting> {
    let read = |path: &str| {
        std::fs::read_to_string(root.join(path))
            .ok()
            .map(|s| s.trim().to_string())
    };
    let loop_cores = format!(
        "the loop's cores ({})",
        cores
            .iter()
            .map(|c| c.to_string())
            .collect::<Vec<_>>()
            .join(",")
    );
    let covers = |list: &str| {
        let listed = cpu_list(list);
        cores.iter().all(|c| listed.contains(c))
    };
    let list_setting = |setting, path: &str, missing: &str| {
        let (found, ok) = match read(path) {
            None => (missing.to_string(), Some(false)),
            Some(l) if cpu_list(&l).is_empty() => ("none".to_string(), Some(false)),
            Some(l) => (format!("cpus {l}"), Some(covers(&l))),
        };
        Setting {
            setting,
            found,
            wanted: loop_cores.clone(),
            ok,
        }
    };
    let cmdline = read("proc/cmdline").unwrap_or_default();
    let mut settings = vec![
        preemption(read("proc/sys/kernel/version"), read("sys/kernel/realtime")),
        virtual_machine(read("proc/cpuinfo")),
        list_setting(
            "isolated cores (isolcpus=)",
            "sys/devices/system/cpu/isolated",
            "not reported",
        ),
        list_setting(
            "tickless cores (nohz_full=)",
            "sys/devices/system/cpu/nohz_full",
            "not built in (no CONFIG_NO_HZ_FULL)",
        ),
    ];
    let nocbs = boot_parameter(&cmdline, "rcu_nocbs");
    settings.push(Setting {
        setting: "RCU callbacks off the cores (rcu_nocbs=)",
        found: nocbs.map_or("not set".into(), |l| format!("cpus {l}")),
        wanted: loop_cores.clone(),
        ok: Some(nocbs.is_some_and(covers)),
    });
    settings.push(interrupts(read("proc/irq/default_smp_affinity"), cores));
    settings.push(Setting {
        setting: "SMT (hyper-threads)",
        found: match read("sys/devices/system/cpu/smt/active").as_deref() {
            Some("0") => "off".into(),
            Some("1") => "on: a sibling thread shares each core".into(),
            _ => "not reported".into(),
        },
        wanted: "off (nosmt)".into(),
        ok: read("sys/devices/system/cpu/smt/active").map(|a| a == "0"),
    });
    let governors: Option<Vec<String>> = cores
        .iter()
        .map(|c| {
            read(&format!(
                "sys/devices/system/cpu/cpu{c}/cpufreq/scaling_governor"
            ))
        })
        .collect();
    settings.push(match governors {
        Some(g) => Setting {
            setting: "CPU frequency governor",
            found: g.iter().map(|s| s.as_str()).collect::<Vec<_>>().join(", "),
            wanted: "performance".into(),
            ok: Some(g.iter().all(|s| *s == "performance")),
        },
        None => Setting {
            setting: "CPU frequency governor",
            found: "not exposed (the frequency is the host's)".into(),
            wanted: "performance".into(),
            ok: None,
        },
    });
    settings.push(Setting {
        setting: "idle states",
        found: match (
            read("sys/devices/system/cpu/cpuidle/current_driver"),
            read("sys/devices/system/cpu/cpuidle/current_governor"),
        ) {
            (Some(d), Some(g)) => format!("driver {d}, governor {g}"),
            (Some(d), None) => format!("driver {d}"),
            _ => "no cpuidle".into(),
        },
        wanted: "shallow: the loop holds /dev/cpu_dma_latency at 0 (as root)".into(),
        ok: None,
    });
    settings.push(throttling(
        read("proc/sys/kernel/sched_rt_runtime_us"),
        read("proc/sys/kernel/sched_rt_period_us"),
    ));
    settings
}

fn preemption(version: Option<String>, realtime: Option<String>) -> Setting {
    let version = version.unwrap_or_default();
    let model = version
        .split_whitespace()
        .find(|w| w.starts_with("PREEMPT"))
        .unwrap_or("no preemption model in the kernel's version");
    let rt = realtime.as_deref() == Some("1") || version.contains("PREEMPT_RT");
    Setting {
        setting: "kernel preemption",
        found: model.to_string(),
        wanted: "PREEMPT_RT".into(),
        ok: Some(rt),
    }
}

fn virtual_machine(cpuinfo: Option<String>) -> Setting {
    let flagged = cpuinfo.map(|c| {
        c.lines()
            .filter(|l| l.starts_with("flags"))
            .any(|l| l.split_whitespace().any(|f| f == "hypervisor"))
    });
    Setting {
        setting: "virtual machine",
        found: match flagged {
            Some(true) => "yes: the host pauses vCPUs, which no guest setting prevents".into(),
            Some(false) => "no".into(),
            None => "not reported".into(),
        },
        wanted: "bare metal, or vCPUs pinned to dedicated host cores".into(),
        ok: flagged.map(|vm| !vm),
    }
}

fn interrupts(mask: Option<String>, cores: &[usize]) -> Setting {
    let bits = mask.as_deref().and_then(hex_mask);
    let on_loop = bits.map(|b| {
        cores
            .iter()
            .filter(|&&c| c < 128 && b & (1u128 << c) != 0)
            .count()
    });
    Setting {
        setting: "interrupts (default affinity)",
        found: match (&mask, on_loop) {
            (Some(m), Some(0)) => format!("mask {m}: none on the loop's cores"),
            (Some(m), Some(n)) => format!("mask {m}: {n} of the loop's cores take interrupts"),
            _ => "not reported".into(),
        },
        wanted: "away from the loop's cores (irqaffinity=)".into(),
        ok: on_loop.map(|n| n == 0),
    }
}

fn throttling(runtime_us: Option<String>, period_us: Option<String>) -> Setting {
    Setting {
        setting: "real-time throttling",
        found: match (runtime_us.as_deref(), period_us) {
            (Some("-1"), _) => "off".into(),
            (Some(r), Some(p)) => format!("{r} of every {p} us"),
            _ => "not reported".into(),
        },
        wanted: "off (-1) for `--wait spin`; the default hybrid wait does not need it".into(),
        ok: None,
    }
}

/// The value of `name=` on the kernel's command line.
fn boot_parameter<'a>(cmdline: &'a str, name: &str) -> Option<&'a str> {
    cmdline
        .split_whitespace()
        .find_map(|p| p.strip_prefix(name)?.strip_prefix('='))
}

/// The CPUs of a kernel CPU list (`0-1,3`); empty for "", "(null)" or anything else.
fn cpu_list(list: &str) -> Vec<usize> {
    let mut cpus = Vec::new();
    for part in list.trim().split(',').filter(|p| !p.is_empty()) {
        let range = match part.split_once('-') {
            Some((a, b)) => a.parse::<usize>().ok().zip(b.parse::<usize>().ok()),
            None => part.parse::<usize>().ok().map(|c| (c, c)),
        };
        match range {
            Some((a, b)) if a <= b && b < 4096 => cpus.extend(a..=b),
            _ => return Vec::new(),
        }
    }
    cpus
}

/// A hexadecimal CPU mask (`3`, `ff,ffffffff`) of up to 128 CPUs.
fn hex_mask(mask: &str) -> Option<u128> {
    let digits: String = mask.trim().chars().filter(|&c| c != ',').collect();
    let digits = digits.trim_start_matches('0');
    if digits.is_empty() {
        return Some(0);
    }
    if digits.len() > 32 {
        return None;
    }
    u128::from_str_radix(digits, 16).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::fake_root as host;

    fn verdicts(settings: &[Setting]) -> Vec<(&'static str, Option<bool>)> {
        settings.iter().map(|s| (s.setting, s.ok)).collect()
    }

    #[test]
    fn a_real_time_host_passes_every_check() {
        let root = host(&[
            ("proc/sys/kernel/version", "#1 SMP PREEMPT_RT Thu Jan 1\n"),
            ("proc/cpuinfo", "processor\t: 0\nflags\t\t: fpu vme sse2\n"),
            ("sys/devices/system/cpu/isolated", "0-1\n"),
            ("sys/devices/system/cpu/nohz_full", "0-1\n"),
            (
                "proc/cmdline",
                "quiet isolcpus=0,1 rcu_nocbs=0-1 irqaffinity=2\n",
            ),
            ("proc/irq/default_smp_affinity", "c\n"),
            ("sys/devices/system/cpu/smt/active", "0\n"),
            (
                "sys/devices/system/cpu/cpu0/cpufreq/scaling_governor",
                "performance\n",
            ),
            (
                "sys/devices/system/cpu/cpu1/cpufreq/scaling_governor",
                "performance\n",
            ),
            ("proc/sys/kernel/sched_rt_runtime_us", "-1\n"),
        ]);
        let settings = check(&root, &[0, 1]);
        std::fs::remove_dir_all(&root).unwrap();
        let checked: Vec<_> = settings.iter().filter(|s| s.ok.is_some()).collect();
        assert_eq!(checked.len(), 8, "{settings:#?}");
        assert!(checked.iter().all(|s| s.ok == Some(true)), "{settings:#?}");
        let throttling = settings
            .iter()
            .find(|s| s.setting == "real-time throttling");
        assert_eq!(throttling.unwrap().found, "off");
    }

    #[test]
    fn a_virtual_machine_with_a_stock_kernel_fails_what_it_lacks() {
        let root = host(&[
            (
                "proc/sys/kernel/version",
                "#1 SMP PREEMPT_DYNAMIC Thu Jan 1\n",
            ),
            ("proc/cpuinfo", "flags\t\t: fpu hypervisor sse2\n"),
            ("sys/devices/system/cpu/isolated", "\n"),
            ("sys/devices/system/cpu/nohz_full", "(null)\n"),
            ("proc/cmdline", "quiet rcu_nocbs=1\n"),
            ("proc/irq/default_smp_affinity", "3\n"),
            ("sys/devices/system/cpu/smt/active", "1\n"),
            ("proc/sys/kernel/sched_rt_runtime_us", "950000\n"),
            ("proc/sys/kernel/sched_rt_period_us", "1000000\n"),
        ]);
        let settings = check(&root, &[0, 1]);
        std::fs::remove_dir_all(&root).unwrap();
        assert_eq!(
            verdicts(&settings),
            [
                ("kernel preemption", Some(false)),
                ("virtual machine", Some(false)),
                ("isolated cores (isolcpus=)", Some(false)),
                ("tickless cores (nohz_full=)", Some(false)),
                ("RCU callbacks off the cores (rcu_nocbs=)", Some(false)),
                ("interrupts (default affinity)", Some(false)),
                ("SMT (hyper-threads)", Some(false)),
                ("CPU frequency governor", None),
                ("idle states", None),
                ("real-time throttling", None),
            ]
        );
        assert_eq!(settings[0].found, "PREEMPT_DYNAMIC");
        assert_eq!(
            settings[4].found, "cpus 1",
            "one of the two cores is not enough"
        );
        assert!(
            settings[5].found.contains("2 of the loop's cores"),
            "{:?}",
            settings[5]
        );
        assert_eq!(settings[9].found, "950000 of every 1000000 us");
    }

    #[test]
    fn nothing_readable_is_said_not_checked() {
        let root = host(&[]);
        let settings = check(&root, &[0, 1]);
        assert_eq!(settings.len(), 10);
        assert!(settings.iter().all(|s| !s.found.is_empty()));
        let nohz = &settings[3];
        assert_eq!(nohz.found, "not built in (no CONFIG_NO_HZ_FULL)");
    }

    #[test]
    fn cpu_lists_and_masks_parse_as_the_kernel_writes_them() {
        assert_eq!(cpu_list("0-2,5\n"), [0, 1, 2, 5]);
        assert_eq!(cpu_list("3"), [3]);
        assert!(cpu_list("").is_empty() && cpu_list("(null)").is_empty());
        assert!(cpu_list("2-1").is_empty() && cpu_list("0-99999").is_empty());
        assert_eq!(hex_mask("ff,ffffffff"), Some(0xff_ffff_ffff));
        assert_eq!(hex_mask("0000000c"), Some(0xc));
        assert_eq!(hex_mask("zz"), None);
        assert_eq!(
            boot_parameter("a rcu_nocbs=0-1 b", "rcu_nocbs"),
            Some("0-1")
        );
        assert_eq!(boot_parameter("rcu_nocbs_x=1", "rcu_nocbs"), None);
    }

    #[test]
    fn this_host_answers_every_check() {
        let settings = check(Path::new("/"), &crate::host::CORES);
        assert_eq!(settings.len(), 10);
        assert!(
            settings.iter().all(|s| !s.found.is_empty()),
            "{settings:#?}"
        );
    }
}
