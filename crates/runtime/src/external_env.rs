//! The environment of a controller or a plant that is not built in: what `hil run
//! --controller-cmd` and `--plant-cmd` give the command they start (the same parameters
//! the built-in process gets on its command line), and the way back from it to those
//! parameters (the C client's). A variable is `HIL_` and its option's name
//! (`--tick-spin-us` is `HIL_TICK_SPIN_US`); a flag that is set is `1`.

use crate::cli::{ControllerArgs, PlantArgs};
use clap::{CommandFactory, Parser};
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

/// The variable of an option: `HIL_` and its long name, upper case, `-` as `_`.
fn variable(long: &str) -> String {
    format!("HIL_{}", long.to_ascii_uppercase().replace('-', "_"))
}

/// Options of the built-in plant an external one is not given: `--controller` is the
/// controller it calls in place (`--transport local`), which an external plant cannot.
const NOT_FOR_AN_EXTERNAL_PLANT: [&str; 3] = ["controller", "help", "version"];

/// Every variable an external plant reads (what its environment must not inherit from
/// the runner's).
pub fn plant_variables() -> Vec<String> {
    PlantArgs::command()
        .get_arguments()
        .filter_map(|a| a.get_long())
        .filter(|long| !NOT_FOR_AN_EXTERNAL_PLANT.contains(long))
        .map(variable)
        .chain([BIN_ENV.to_string()])
        .collect()
}

/// The environment of an external plant of the run `args` describes (its `controller`
/// is not passed on).
pub fn plant_environment(args: &PlantArgs, hil: &Path) -> Vec<(String, String)> {
    let mut env: Vec<(String, String)> = crate::cli::to_fields(args)
        .into_iter()
        .filter(|(name, _)| !NOT_FOR_AN_EXTERNAL_PLANT.contains(&name.as_str()))
        .map(|(name, value)| (variable(&name), value.unwrap_or_else(|| "1".to_string())))
        .collect();
    env.push((BIN_ENV.to_string(), hil.to_string_lossy().into_owned()));
    env
}

/// The plant's parameters from an environment [`plant_environment`] built (`lookup`
/// reads a variable): `run_id` and `scenario` when given override theirs, what is unset
/// takes the built-in plant's default. An error is one line naming the variable.
pub fn plant_args(
    run_id: Option<&str>,
    scenario: Option<&str>,
    lookup: impl Fn(&str) -> Option<String>,
) -> Result<PlantArgs, String> {
    let command = PlantArgs::command();
    let mut argv = vec!["plant".to_string()];
    for arg in command.get_arguments() {
        let Some(long) = arg.get_long() else {
            continue;
        };
        if NOT_FOR_AN_EXTERNAL_PLANT.contains(&long) {
            continue;
        }
        let name = variable(long);
        let given = match long {
            "run-id" => run_id.map(str::to_string),
            "scenario" => scenario.map(str::to_string),
            _ => None,
        };
        let Some(value) = given.or_else(|| lookup(&name)) else {
            if arg.is_required_set() {
                return Err(format!(
                    "{name} is not set (is this plant started by `hil run`?)"
                ));
            }
            continue;
        };
        if arg.get_action().takes_values() {
            // `--flag=value`: a value starting with `-` is still this flag's.
            argv.push(format!("--{long}={value}"));
        } else if value == "1" {
            argv.push(format!("--{long}"));
        }
    }
    PlantArgs::try_parse_from(&argv).map_err(|e| {
        let line = e.to_string();
        let line = line.lines().next().unwrap_or("invalid").trim();
        let line = line.strip_prefix("error: ").unwrap_or(line);
        format!("the plant's environment: {line}")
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

    /// A variable of `env`, as the process environment would give it.
    fn lookup(env: &[(String, String)], name: &str) -> Option<String> {
        env.iter().find(|(k, _)| k == name).map(|(_, v)| v.clone())
    }

    fn from(env: &[(String, String)]) -> Result<ControllerArgs, String> {
        controller_args(None, None, |name| lookup(env, name))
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

    fn plant(extra: &[&str]) -> PlantArgs {
        let base = ["plant", "--run-id", "r-1", "--scenario", "s.toml"];
        PlantArgs::parse_from(base.iter().chain(extra))
    }

    fn plant_from(env: &[(String, String)]) -> Result<PlantArgs, String> {
        plant_args(None, None, |name| lookup(env, name))
    }

    /// What `hil run` gives an external plant reads back as the same parameters.
    #[test]
    fn a_plants_environment_reads_back_as_the_arguments_it_came_from() {
        for extra in [
            &[][..],
            &[
                "--mode",
                "lockstep",
                "--wait",
                "spin",
                "--margin",
                "fixed",
                "--cpu",
                "0",
                "--fifo",
                "80",
                "--mlockall",
                "--cpu-dma-latency",
                "0",
                "--expect-monitor",
                "--lockstep-timeout",
                "2.5",
                "--tick-spin-us",
                "7",
                "--torque-spin-us",
                "9",
                "--latency",
                "300us",
                "--out",
                "/tmp/x y",
                "--startup-timeout",
                "3",
            ],
        ] {
            let a = plant(extra);
            let env = plant_environment(&a, Path::new("/bin/hil"));
            assert_eq!(plant_from(&env).unwrap(), a);
            let known = plant_variables();
            assert!(env.iter().all(|(k, _)| known.contains(k)), "{env:?}");
        }
        assert!(plant_variables().contains(&"HIL_TICK_SPIN_US".to_string()));
        // The controller called in place is the built-in plant's alone.
        let local = plant(&["--transport", "local", "--controller", "pd"]);
        let env = plant_environment(&local, Path::new("hil"));
        assert!(env.iter().all(|(k, _)| k != "HIL_CONTROLLER"));
        assert_eq!(plant_from(&env).unwrap().controller, None);
    }

    #[test]
    fn a_plants_missing_or_bad_variable_is_named() {
        let env = plant_environment(&plant(&[]), Path::new("hil"));
        let without: Vec<_> = env
            .iter()
            .filter(|(k, _)| k != SCENARIO_ENV)
            .cloned()
            .collect();
        let err = plant_from(&without).unwrap_err();
        assert!(err.starts_with("HIL_SCENARIO is not set"), "{err}");
        let mut bad = env.clone();
        bad.push(("HIL_FIFO".to_string(), "120".to_string()));
        let err = plant_from(&bad).unwrap_err();
        assert!(err.contains("120") && err.contains("--fifo"), "{err}");
        let explicit = plant_args(Some("mine"), Some("x.toml"), |_| None).unwrap();
        assert_eq!(
            (explicit.run.run_id.as_str(), explicit.run.scenario.to_str()),
            ("mine", Some("x.toml"))
        );
    }
}
