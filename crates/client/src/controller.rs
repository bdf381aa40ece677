//! The controller's side of a run for C: open (the run's environment, hello), wait for
//! the next state, send its torque and telemetry, close (the last telemetry, goodbye).
//! The ports, the deadline-aware hybrid wait and the plant watch are the built-in
//! controller's own (`runtime::deploy`); this file only hands them to C one call at a
//! time instead of through the serving loop.

use crate::scenario::HilScenario;
use crate::status::{Failure, HilStatus, OrStatus, guard, non_null, optional_str};
use ipc_types::messages::{State, Telemetry, Torque};
use runtime::cli::ControllerArgs;
use runtime::clock::{now_ns, process_cpu_ns};
use runtime::deploy::{ControllerEnd, ControllerRun, ControllerSetup, PlantGone, PlantWatch};
use runtime::external_env;
use runtime::node::{ControllerReply, LawClaims};
use runtime::schedule::serve::{ServeEnd, Supervision};
use runtime::transport::ControllerPort;
use runtime::wait::WaitOutcome;
use std::ffi::{c_char, c_int};

/// A controller joined to a run (opaque): created by `hil_controller_open`, closed
/// and freed by `hil_controller_close`. One thread at a time.
pub struct HilController {
    args: ControllerArgs,
    end: ControllerEnd,
    watch: PlantWatch,
    instance_id: u64,
    /// In real time, the control period: the next state is due one after the last's stamp.
    period_ns: Option<u64>,
    expected_ns: Option<u64>,
    /// The last state received and when, until it is answered.
    pending: Option<(State, u64)>,
    answered: u64,
    /// When the plant was last looked at (the watch costs a look at the run's nodes).
    checked_ns: u64,
    /// Why serving ended, once it has.
    ended: Option<ServeEnd>,
    started: (u64, u64),
    /// What the stats call this controller (default: the executable's file name).
    name: Option<String>,
}

impl HilController {
    fn open(run_id: Option<&str>, scenario: Option<&str>) -> Result<HilController, Failure> {
        let args = external_env::controller_args(run_id, scenario, |name| std::env::var(name).ok())
            .or_status(HilStatus::HIL_ENVIRONMENT)?;
        let rate_hz = HilScenario::load(&args.run.scenario.to_string_lossy())?.rate_hz();
        runtime::cli::join_as_run_process();
        let instance_id = runtime::link::instance_id();
        let setup = ControllerSetup::from_args(&args, rate_hz, instance_id);
        let end = ControllerEnd::open(&setup).or_status(HilStatus::HIL_TRANSPORT)?;
        Ok(HilController {
            watch: PlantWatch::new(&args, rate_hz, instance_id),
            args,
            end,
            instance_id,
            period_ns: setup.serve.period_ns,
            expected_ns: None,
            pending: None,
            answered: 0,
            checked_ns: now_ns(),
            ended: None,
            started: (process_cpu_ns(), now_ns()),
            name: None,
        })
    }

    /// The next state, waiting at most until `give_up_ns`; between states the plant is
    /// watched as the built-in controller watches it.
    fn wait(&mut self, give_up_ns: u64) -> Result<State, Failure> {
        loop {
            self.end.prepare().or_status(HilStatus::HIL_TRANSPORT)?;
            let now = now_ns();
            let until = give_up_ns.min(now.saturating_add(PlantWatch::CHECK_EVERY_NS));
            let waited = self.end.wait_state(self.expected_ns, until);
            match waited.or_status(HilStatus::HIL_TRANSPORT)? {
                WaitOutcome::Ready((state, received_ns)) => {
                    self.pending = Some((state, received_ns));
                    self.expected_ns = self.period_ns.map(|p| state.stamp_ns + p);
                    return Ok(state);
                }
                WaitOutcome::TimedOut => {}
                WaitOutcome::Interrupted => {
                    self.ended = Some(ServeEnd::Interrupted);
                    return Err(Failure::fixed(
                        HilStatus::HIL_INTERRUPTED,
                        c"interrupted (SIGINT, SIGTERM or SIGHUP)",
                    ));
                }
                WaitOutcome::PeerClosed => {
                    self.ended = Some(ServeEnd::PeerClosed);
                    return Err(Failure::fixed(
                        HilStatus::HIL_PLANT_LOST,
                        c"the plant closed the stream",
                    ));
                }
            }
            let now = now_ns();
            // Every 20 ms however short the caller's timeouts: a look lists the run's nodes.
            if now >= self.checked_ns + PlantWatch::CHECK_EVERY_NS {
                self.checked_ns = now;
                if let Some(gone) = self
                    .watch
                    .check(&mut self.end)
                    .or_status(HilStatus::HIL_TRANSPORT)?
                {
                    return Err(self.gone(gone));
                }
            }
            if now >= give_up_ns {
                return Err(Failure::fixed(
                    HilStatus::HIL_TIMEOUT,
                    c"no state within the wait's timeout",
                ));
            }
        }
    }

    fn gone(&mut self, gone: PlantGone) -> Failure {
        let status = match gone {
            PlantGone::RunEnded => HilStatus::HIL_END_OF_RUN,
            PlantGone::Lost(_) | PlantGone::Silent(_) => HilStatus::HIL_PLANT_LOST,
            PlantGone::NeverCame(_) => HilStatus::HIL_TIMEOUT,
        };
        let reason = gone.reason();
        self.ended = Some(ServeEnd::Stopped(reason.clone()));
        Failure::new(status, reason)
    }

    /// Answers the pending state: the caller's torque and telemetry with the fields only
    /// the library knows (which state, when, who) filled in.
    fn send(&mut self, torque: &Torque, telemetry: Option<&Telemetry>) -> Result<(), Failure> {
        let Some((state, received_ns)) = self.pending.take() else {
            return Err(Failure::fixed(
                HilStatus::HIL_ORDER,
                c"no state to answer: wait for one first (each state is answered once)",
            ));
        };
        let dof = if torque.dof == 0 {
            state.dof
        } else {
            torque.dof
        };
        let claimed = telemetry.copied().unwrap_or_default();
        let claims = LawClaims {
            u: torque.u,
            qd: claimed.qd,
            e1: claimed.e1,
            dhat: claimed.dhat,
            xhat: claimed.xhat,
            nominal_acc: claimed.nominal_acc,
        };
        let mut reply = ControllerReply::answering(
            &state,
            received_ns,
            self.instance_id,
            self.answered,
            dof,
            &claims,
        );
        self.watch.before_send();
        self.end
            .send_answer(&mut reply)
            .or_status(HilStatus::HIL_TRANSPORT)?;
        self.watch.answered(&mut self.end, &state);
        self.answered += 1;
        Ok(())
    }

    /// The last telemetry and goodbye, then the stats file of a run with an output
    /// directory.
    fn close(mut self) -> Result<(), Failure> {
        let finished = self.end.finish(self.answered);
        let (cpu0, wall0) = self.started;
        let run = ControllerRun {
            end: self
                .ended
                .take()
                .unwrap_or_else(|| ServeEnd::Stopped("closed".to_string())),
            answered: self.answered,
            wake_ups: self.end.iox.wake_ups(),
            wake_early_ns: self.end.iox.wake_early_ns(),
            cpu_ns: process_cpu_ns() - cpu0,
            wall_ns: now_ns() - wall0,
        };
        if let Some(dir) = &self.args.run.out {
            let name = self.name.take().unwrap_or_else(program_name);
            run.stats(&self.args, &name)
                .write(dir)
                .or_status(HilStatus::HIL_TRANSPORT)?;
        }
        finished.or_status(HilStatus::HIL_TRANSPORT)
    }
}

/// What the stats call this controller: its executable's file name.
fn program_name() -> String {
    std::env::current_exe()
        .ok()
        .and_then(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
        .unwrap_or_else(|| "external".to_string())
}

/// Joins the run as its controller: `run_id` and `scenario` (NULL: `HIL_RUN_ID` and
/// `HIL_SCENARIO`), the rest of the environment `hil run --controller-cmd` gives
/// (`HIL_MODE`, `HIL_WAIT`, `HIL_STARTUP_TIMEOUT`, `HIL_OUT`, `HIL_INJECT_DELAY`,
/// `HIL_MLOCKALL`; unset, the built-in controller's defaults). Installs handlers for
/// SIGINT, SIGTERM and SIGHUP (a wait then returns `HIL_INTERRUPTED`), dies with the
/// run's supervisor, opens the ports and says hello. Refused when the run already has a
/// live controller.
///
/// # Safety
/// `run_id` and `scenario` are null or NUL-terminated strings; `out` is valid for one
/// write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hil_controller_open(
    run_id: *const c_char,
    scenario: *const c_char,
    out: *mut *mut HilController,
) -> c_int {
    guard(|| {
        non_null(out, "out")?;
        // SAFETY: the caller's contract for both strings.
        let (run_id, scenario) = unsafe {
            (
                optional_str(run_id, "run_id")?,
                optional_str(scenario, "scenario")?,
            )
        };
        let handle = Box::into_raw(Box::new(HilController::open(run_id, scenario)?));
        // SAFETY: `out` is non-null and writable (the caller's contract).
        unsafe { out.write(handle) };
        Ok(())
    })
}

/// Runs `body` on the controller behind `handle`.
///
/// # Safety
/// `handle` is null or a live handle of `hil_controller_open`.
unsafe fn with(
    handle: *mut HilController,
    body: impl FnOnce(&mut HilController) -> Result<(), Failure>,
) -> c_int {
    guard(|| {
        non_null(handle, "controller")?;
        // SAFETY: the caller's contract: a live handle, used by one thread at a time.
        body(unsafe { &mut *handle })
    })
}

/// Waits for the next state and copies it to `*out`: `HIL_OK`, or `HIL_END_OF_RUN`,
/// `HIL_PLANT_LOST`, `HIL_TIMEOUT` (no plant within the start-up timeout),
/// `HIL_INTERRUPTED`. See `hil_controller_wait_state_for`.
///
/// # Safety
/// `handle` is a live handle; `out` is valid for one write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hil_controller_wait_state(
    handle: *mut HilController,
    out: *mut State,
) -> c_int {
    // SAFETY: the caller's contract, passed on.
    unsafe { hil_controller_wait_state_for(handle, u64::MAX, out) }
}

/// `hil_controller_wait_state`, giving up with `HIL_TIMEOUT` after `timeout_ns`
/// (`UINT64_MAX`: never). The wait is the built-in controller's: in real time with
/// `HIL_WAIT=hybrid` it sleeps until shortly before the state is due (one period after
/// the last one's stamp) and spins through its arrival; the plant's wake-up for the
/// last torque is paid here. A state's `flags & HIL_PLANT_FLAGS_BRAKED` and a gap in
/// `seq` are the caller's to act on (restart or re-synchronise an observer).
///
/// # Safety
/// `handle` is a live handle; `out` is valid for one write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hil_controller_wait_state_for(
    handle: *mut HilController,
    timeout_ns: u64,
    out: *mut State,
) -> c_int {
    // SAFETY: the caller's contract, passed on.
    unsafe {
        with(handle, |c| {
            non_null(out, "out")?;
            let state = c.wait(now_ns().saturating_add(timeout_ns))?;
            out.write(state);
            Ok(())
        })
    }
}

/// Answers the state the last wait returned: sends `torque` (its `u`, and `dof`, 0 for
/// the state's), wakes the plant, then sends `telemetry` (NULL: zeros but `u`). The
/// library sets what only it knows in the copies it sends: `answers`/`seq`, `t`,
/// `received_ns`, `stamp_ns` (now), `controller_id`, `count`, the `HOST_STALL` flag and
/// the telemetry's `u` and `dof` (the torque's). `HIL_ORDER` when no state is pending.
///
/// # Safety
/// `handle` is a live handle; `torque` is valid for one read, `telemetry` null or too.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hil_controller_send(
    handle: *mut HilController,
    torque: *const Torque,
    telemetry: *const Telemetry,
) -> c_int {
    // SAFETY: the caller's contract, passed on.
    unsafe {
        with(handle, |c| {
            non_null(torque, "torque")?;
            c.send(&*torque, telemetry.as_ref())
        })
    }
}

/// Names the controller in its stats file (`controller_stats_<pid>.json`): a script's
/// name where the executable is an interpreter's (default: the executable's file name).
///
/// # Safety
/// `handle` is a live handle; `name` is a NUL-terminated string valid for the call.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hil_controller_set_name(
    handle: *mut HilController,
    name: *const c_char,
) -> c_int {
    // SAFETY: the caller's contract, passed on.
    unsafe {
        with(handle, |c| {
            let name = optional_str(name, "name")?.ok_or_else(|| {
                Failure::fixed(HilStatus::HIL_INVALID_ARGUMENT, c"`name` is NULL")
            })?;
            c.name = Some(name.to_string());
            Ok(())
        })
    }
}

/// Leaves the run: the last telemetry, goodbye with the number of states answered,
/// `controller_stats_<pid>.json` under `HIL_OUT` when set; frees the handle (also when
/// the status is not `HIL_OK`). NULL is ignored.
///
/// # Safety
/// `handle` is null or a live handle, not used after this call.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hil_controller_close(handle: *mut HilController) -> c_int {
    guard(|| {
        if handle.is_null() {
            return Ok(());
        }
        // SAFETY: the caller's contract: a handle of `hil_controller_open`, closed once.
        unsafe { Box::from_raw(handle) }.close()
    })
}
