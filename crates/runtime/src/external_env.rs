//! The environment of a controller that is not built in: what `hil run --controller-cmd`
//! gives the command it starts (the same parameters the built-in controller gets on its
//! command line), and the way back from it to those parameters (the C client's).

use crate::cli::ControllerArgs;
use clap::Parser;
use std::path::Path;

/// The run id (the services' namespace).
pub const RUN_ID_ENV: &str = "HIL_RUN_ID";
/// The run's scenario file, with `--rate`/`--duration` applied.
pub const SCENARIO_ENV: &str = "HIL_SCENARIO";
/// `lockstep` or `realtime`.
pub const MODE_ENV: &str = "HIL_MODE";
/// The run's output directory (a controller may leave `controller_stats_<pid>.json`).
pub const OUT_ENV: &str = "HIL_OUT";
/// `--wait` of the run: `hybrid`, `event` or `spin`.
pub const WAIT_ENV: &str = "HIL_WAIT";
/// `--inject-delay` of the run (`fixed:200000ns`, `uniform:50000ns..300000ns`), if any.
pub const INJECT_DELAY_ENV: &str = "HIL_INJECT_DELAY";
/// `1` when the run asks for `mlockall` (a process can only lock its own memory).
pub const MLOCKALL_ENV: &str = "HIL_MLOCKALL";
/// Seconds to wait for the first state before giving up.
pub const STARTUP_TIMEOUT_ENV: &str = "HIL_STARTUP_TIMEOUT";
/// The `hil` executable, whose `hil contract --json` a binding checks itself against.
pub const BIN_ENV: &str = "HIL_BIN";

/// The environment of an external controller of the run `args` describes.
pub fn environment(args: &ControllerArgs, hil: &Path) -> Vec<(String, String)> {
    let run = &args.run;
    let mut env = vec![
        (RUN_ID_ENV, run.run_id.clone()),
        (SCENARIO_ENV, run.scenario.to_string_lossy().into_owned()),
        (MODE_ENV, run.mode.as_str().to_string()),
        (WAIT_ENV, args.looping.wait.to_string()),
        (STARTUP_TIMEOUT_ENV, run.startup_timeout.to_string()),
        (BIN_ENV, hil.to_string_lossy().into_owned()),
    ];
    if let Some(out) = &run.out {
        env.push((OUT_ENV, out.to_string_lossy().into_owned()));
    }
    if let Some(delay) = &args.inject_delay {
        env.push((INJECT_DELAY_ENV, delay.to_string()));
    }
    if args.looping.mlockall {
        env.push((MLOCKALL_ENV, "1".to_string()));
    }
    env.into_iter().map(|(k, v)| (k.to_string(), v)).collect()
}

/// The controller's parameters from an environment [`environment`] built (`lookup` reads
/// a variable): `run_id` and `scenario` when given override theirs, what is unset takes
/// the built-in controller's default. An error is one line naming the variable.
pub fn controller_args(
    run_id: Option<&str>,
    scenario: Option<&str>,
    lookup: impl Fn(&str) -> Option<String>,
) -> Result<ControllerArgs, String> {
    let required = |given: Option<&str>, name: &str| {
        given
            .map(str::to_string)
            .or_else(|| lookup(name))
            .ok_or_else(|| format!("{name} is not set (is this controller started by `hil run`?)"))
    };
    let mut argv = vec![
        "controller".to_string(),
        "--run-id".to_string(),
        required(run_id, RUN_ID_ENV)?,
        "--scenario".to_string(),
        required(scenario, SCENARIO_ENV)?,
    ];
    for (name, flag) in [
        (MODE_ENV, "--mode"),
        (WAIT_ENV, "--wait"),
        (STARTUP_TIMEOUT_ENV, "--startup-timeout"),
        (OUT_ENV, "--out"),
        (INJECT_DELAY_ENV, "--inject-delay"),
    ] {
        if let Some(value) = lookup(name) {
            // `--flag=value`: a value starting with `-` is still this flag's.
            argv.push(format!("{flag}={value}"));
        }
    }
    if lookup(MLOCKALL_ENV).as_deref() == Some("1") {
        argv.push("--mlockall".to_string());
    }
    ControllerArgs::try_parse_from(&argv).map_err(|e| {
        let line = e.to_string();
        let line = line.lines().next().unwrap_or("invalid").trim();
        let line = line.strip_prefix("error: ").unwrap_or(line);
        format!("the controller's environment: {line}")
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cli::RunArgs;

    fn args(extra: &[&str]) -> ControllerArgs {
        let base = ["controller", "--run-id", "r-1", "--scenario", "s.toml"];
        ControllerArgs::parse_from(base.iter().chain(extra))
    }

    fn from(env: &[(String, String)]) -> Result<ControllerArgs, String> {
        controller_args(None, None, |name| {
            env.iter().find(|(k, _)| k == name).map(|(_, v)| v.clone())
        })
    }

    /// What `hil run` gives an external controller reads back as the same parameters.
    #[test]
    fn the_environment_reads_back_as_the_arguments_it_came_from() {
        for extra in [
            &[][..],
            &[
                "--mode",
                "lockstep",
                "--wait",
                "spin",
                "--startup-timeout",
                "2.5",
                "--out",
                "/tmp/x y",
                "--inject-delay",
                "uniform:50us..300us",
                "--mlockall",
            ],
        ] {
            let a = args(extra);
            assert_eq!(from(&environment(&a, Path::new("/bin/hil"))).unwrap(), a);
        }
    }

    #[test]
    fn a_missing_or_bad_variable_is_named() {
        let env = environment(&args(&[]), Path::new("hil"));
        let without: Vec<_> = env
            .iter()
            .filter(|(k, _)| k != RUN_ID_ENV)
            .cloned()
            .collect();
        assert!(
            from(&without)
                .unwrap_err()
                .starts_with("HIL_RUN_ID is not set")
        );
        let mut bad = env.clone();
        bad.retain(|(k, _)| k != MODE_ENV);
        bad.push((MODE_ENV.to_string(), "sometimes".to_string()));
        let err = from(&bad).unwrap_err();
        assert!(err.contains("sometimes") && err.contains("--mode"), "{err}");
        let explicit = controller_args(Some("mine"), Some("x.toml"), |_| None).unwrap();
        assert_eq!(
            explicit.run,
            RunArgs {
                run_id: "mine".to_string(),
                scenario: "x.toml".into(),
                ..args(&[]).run
            }
        );
    }
}
