//! The scenario as plain data for C: its numbers, its reference trajectory and its
//! nominal model, each evaluated by the code the built-in controller runs (the
//! `scenario` and `controller` crates), so a C controller restates no formula.
//!
//! Joint arrays: inputs are read for the scenario's `dof` joints, outputs written for
//! `dof` joints (a `double[HIL_MAX_DOF]` always fits). No call allocates but
//! `hil_scenario_open` and `hil_scenario_gain`'s errors.

use crate::status::{Failure, HilStatus, OrStatus, guard, non_null, optional_str};
use controller::{Joints, MAX_DOF, Nominal, Reference, registry};
use runtime::external_env::SCENARIO_ENV;
use scenario::Scenario;
use std::ffi::{c_char, c_int};

/// A loaded scenario (opaque): created by `hil_scenario_open`, freed by
/// `hil_scenario_free`. One thread at a time (the URDF model keeps a per-`q` factor).
pub struct HilScenario {
    scenario: Scenario,
    reference: Reference,
    nominal: Nominal,
}

impl HilScenario {
    pub(crate) fn load(path: &str) -> Result<HilScenario, Failure> {
        let scenario = Scenario::load(path)
            .map_err(|e| Failure::new(HilStatus::HIL_SCENARIO, e.to_string().replace('\n', " ")))?;
        // The gains of every `[controller.<section>]` are checked as the built-in
        // controllers check them, whichever one the caller restates.
        registry::check_sections(&scenario)
            .map_err(|e| Failure::new(HilStatus::HIL_SCENARIO, e.to_string()))?;
        Ok(HilScenario {
            reference: Reference::new(&scenario.controller.reference),
            nominal: Nominal::from_config(&scenario.controller.nominal),
            scenario,
        })
    }

    pub(crate) fn rate_hz(&self) -> f64 {
        self.scenario.run.rate_hz
    }

    fn dof(&self) -> usize {
        self.nominal.dof()
    }

    /// `count` joints read from `values` into a full array (zeros beyond).
    ///
    /// # Safety
    /// `values` is valid for `count` reads (checked non-null).
    unsafe fn joints(&self, values: *const f64, name: &str) -> Result<Joints, Failure> {
        non_null(values, name)?;
        let mut out = [0.0; MAX_DOF];
        let n = self.dof();
        // SAFETY: the caller's contract: `values` holds at least `dof` doubles.
        out[..n].copy_from_slice(unsafe { std::slice::from_raw_parts(values, n) });
        Ok(out)
    }

    /// Writes the first `dof` joints of `values` to `out`.
    ///
    /// # Safety
    /// `out` is valid for `dof` writes (checked non-null).
    unsafe fn write(&self, values: &Joints, out: *mut f64, name: &str) -> Result<(), Failure> {
        non_null(out, name)?;
        let n = self.dof();
        // SAFETY: the caller's contract: `out` has room for `dof` doubles.
        unsafe { std::slice::from_raw_parts_mut(out, n) }.copy_from_slice(&values[..n]);
        Ok(())
    }
}

/// Runs `body` on the scenario behind `handle`.
///
/// # Safety
/// `handle` is null or a live handle of `hil_scenario_open`.
unsafe fn with(
    handle: *const HilScenario,
    body: impl FnOnce(&HilScenario) -> Result<(), Failure>,
) -> c_int {
    guard(|| {
        non_null(handle, "scenario")?;
        // SAFETY: the caller's contract: a live handle, used by one thread at a time.
        body(unsafe { &*handle })
    })
}

/// Writes `value` to `out`.
///
/// # Safety
/// `out` is null or valid for one write.
unsafe fn put<T>(out: *mut T, name: &str, value: T) -> Result<(), Failure> {
    non_null(out, name)?;
    // SAFETY: non-null, and the caller's contract makes it writable.
    unsafe { out.write(value) };
    Ok(())
}

/// Loads the scenario file `path` (NULL: the `HIL_SCENARIO` of the run) and checks its
/// gains; `*out` is the handle, to be freed with `hil_scenario_free`. An error names
/// the file and the field (`hil_last_error`).
///
/// # Safety
/// `path` is null or a NUL-terminated string; `out` is valid for one write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hil_scenario_open(
    path: *const c_char,
    out: *mut *mut HilScenario,
) -> c_int {
    guard(|| {
        non_null(out, "out")?;
        // SAFETY: the caller's contract for `path`.
        let path = match unsafe { optional_str(path, "path")? } {
            Some(path) => path.to_string(),
            None => std::env::var(SCENARIO_ENV)
                .map_err(|_| format!("{SCENARIO_ENV} is not set and no scenario path given"))
                .or_status(HilStatus::HIL_ENVIRONMENT)?,
        };
        let handle = Box::into_raw(Box::new(HilScenario::load(&path)?));
        // SAFETY: `out` is non-null and writable (the caller's contract).
        unsafe { out.write(handle) };
        Ok(())
    })
}

/// Frees a handle of `hil_scenario_open`; NULL is ignored.
///
/// # Safety
/// `handle` is null or a live handle, not used after this call.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hil_scenario_free(handle: *mut HilScenario) -> c_int {
    guard(|| {
        if !handle.is_null() {
            // SAFETY: the caller's contract: a handle of `hil_scenario_open`, freed once.
            drop(unsafe { Box::from_raw(handle) });
        }
        Ok(())
    })
}

/// The controller's joint count (its nominal model's), the `dof` of every state.
///
/// # Safety
/// `handle` is a live handle; `out` is valid for one write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hil_scenario_dof(handle: *const HilScenario, out: *mut u32) -> c_int {
    // SAFETY: the caller's contract, passed on.
    unsafe { with(handle, |s| put(out, "out", s.dof() as u32)) }
}

/// The control rate `run.rate_hz` (Hz).
///
/// # Safety
/// `handle` is a live handle; `out` is valid for one write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hil_scenario_rate_hz(handle: *const HilScenario, out: *mut f64) -> c_int {
    // SAFETY: the caller's contract, passed on.
    unsafe { with(handle, |s| put(out, "out", s.rate_hz())) }
}

/// The control period h (s), computed as every process of the run computes it: the
/// step of the built-in observers.
///
/// # Safety
/// `handle` is a live handle; `out` is valid for one write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hil_scenario_period_s(handle: *const HilScenario, out: *mut f64) -> c_int {
    // SAFETY: the caller's contract, passed on.
    unsafe { with(handle, |s| put(out, "out", s.scenario.period_s())) }
}

/// The run's simulated duration `run.duration_s` (s).
///
/// # Safety
/// `handle` is a live handle; `out` is valid for one write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hil_scenario_duration_s(
    handle: *const HilScenario,
    out: *mut f64,
) -> c_int {
    // SAFETY: the caller's contract, passed on.
    unsafe { with(handle, |s| put(out, "out", s.scenario.run.duration_s)) }
}

/// The number of cycles of the run, `round(rate_hz * duration_s)`.
///
/// # Safety
/// `handle` is a live handle; `out` is valid for one write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hil_scenario_cycles(handle: *const HilScenario, out: *mut u64) -> c_int {
    // SAFETY: the caller's contract, passed on.
    unsafe { with(handle, |s| put(out, "out", s.scenario.cycles())) }
}

/// The gains `[controller.law]` of the paper's Eq. (8): `a1` and `k`.
///
/// # Safety
/// `handle` is a live handle; `a1` and `k` are valid for one write each.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hil_scenario_law_gains(
    handle: *const HilScenario,
    a1: *mut f64,
    k: *mut f64,
) -> c_int {
    // SAFETY: the caller's contract, passed on.
    unsafe {
        with(handle, |s| {
            let law = &s.scenario.controller.law;
            put(a1, "a1", law.a1)?;
            put(k, "k", law.k)
        })
    }
}

/// A number of an observer's gain table: `[controller.<section>] <key>` (`"smdob"`,
/// `"l1"`). An error names the field.
///
/// # Safety
/// `handle` is a live handle; `section` and `key` NUL-terminated strings; `out` valid
/// for one write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hil_scenario_gain(
    handle: *const HilScenario,
    section: *const c_char,
    key: *const c_char,
    out: *mut f64,
) -> c_int {
    // SAFETY: the caller's contract, passed on.
    unsafe {
        with(handle, |s| {
            let section = optional_str(section, "section")?.unwrap_or_default();
            let key = optional_str(key, "key")?.unwrap_or_default();
            let field = format!("controller.{section}.{key}");
            let table = s.scenario.controller.section(section).ok_or_else(|| {
                Failure::new(
                    HilStatus::HIL_SCENARIO,
                    format!("the scenario has no [controller.{section}] section"),
                )
            })?;
            let value = match table.get(key) {
                Some(toml::Value::Float(x)) => *x,
                Some(toml::Value::Integer(i)) => *i as f64,
                Some(_) => {
                    return Err(Failure::new(
                        HilStatus::HIL_SCENARIO,
                        format!("`{field}` is not a number"),
                    ));
                }
                None => {
                    return Err(Failure::new(
                        HilStatus::HIL_SCENARIO,
                        format!("`{field}` is not in the scenario"),
                    ));
                }
            };
            put(out, "out", value)
        })
    }
}

/// The plant's initial state, `plant.initial_q` and `plant.initial_dq` (a robot's
/// simulator starts there).
///
/// # Safety
/// `handle` is a live handle; `q` and `dq` each have room for `dof` doubles.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hil_scenario_initial_state(
    handle: *const HilScenario,
    q: *mut f64,
    dq: *mut f64,
) -> c_int {
    // SAFETY: the caller's contract, passed on.
    unsafe {
        with(handle, |s| {
            let (mut q0, mut dq0) = ([0.0; MAX_DOF], [0.0; MAX_DOF]);
            let plant = &s.scenario.plant;
            for (o, v) in q0.iter_mut().zip(&plant.initial_q) {
                *o = *v;
            }
            for (o, v) in dq0.iter_mut().zip(&plant.initial_dq) {
                *o = *v;
            }
            s.write(&q0, q, "q")?;
            s.write(&dq0, dq, "dq")
        })
    }
}

/// The actuator limit per joint (N m), `plant.torque_limit`: beyond it the plant
/// saturates a torque.
///
/// # Safety
/// `handle` is a live handle; `out` has room for `dof` doubles.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hil_scenario_torque_limit(
    handle: *const HilScenario,
    out: *mut f64,
) -> c_int {
    // SAFETY: the caller's contract, passed on.
    unsafe {
        with(handle, |s| {
            let mut limit = [0.0; MAX_DOF];
            for (l, v) in limit.iter_mut().zip(&s.scenario.plant.torque_limit) {
                *l = *v;
            }
            s.write(&limit, out, "out")
        })
    }
}

/// The reference `q_d(t)` and its first two derivatives, as the built-in controller
/// evaluates them.
///
/// # Safety
/// `handle` is a live handle; `qd`, `dqd`, `ddqd` each have room for `dof` doubles.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hil_scenario_reference(
    handle: *const HilScenario,
    t: f64,
    qd: *mut f64,
    dqd: *mut f64,
    ddqd: *mut f64,
) -> c_int {
    // SAFETY: the caller's contract, passed on.
    unsafe {
        with(handle, |s| {
            let (y, dy, ddy) = s.reference.at(t);
            s.write(&y, qd, "qd")?;
            s.write(&dy, dqd, "dqd")?;
            s.write(&ddy, ddqd, "ddqd")
        })
    }
}

/// The nominal model's drift `f0(q, dq)` of `qdd = f0(q, dq) + B0(q) u`.
///
/// # Safety
/// `handle` is a live handle; `q`, `dq` hold and `out` has room for `dof` doubles.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hil_scenario_nominal_f0(
    handle: *const HilScenario,
    q: *const f64,
    dq: *const f64,
    out: *mut f64,
) -> c_int {
    // SAFETY: the caller's contract, passed on.
    unsafe {
        with(handle, |s| {
            let f0 = s.nominal.f0(&s.joints(q, "q")?, &s.joints(dq, "dq")?);
            s.write(&f0, out, "out")
        })
    }
}

/// The nominal input matrix applied to a torque: `B0(q) u`.
///
/// # Safety
/// `handle` is a live handle; `q`, `u` hold and `out` has room for `dof` doubles.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hil_scenario_nominal_b0_mul(
    handle: *const HilScenario,
    q: *const f64,
    u: *const f64,
    out: *mut f64,
) -> c_int {
    // SAFETY: the caller's contract, passed on.
    unsafe {
        with(handle, |s| {
            let b0u = s.nominal.b0_mul(&s.joints(q, "q")?, &s.joints(u, "u")?);
            s.write(&b0u, out, "out")
        })
    }
}

/// Its inverse applied to an acceleration: `B0(q)^-1 v` (the torque that gives `v`).
///
/// # Safety
/// `handle` is a live handle; `q`, `v` hold and `out` has room for `dof` doubles.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn hil_scenario_nominal_b0_inv_mul(
    handle: *const HilScenario,
    q: *const f64,
    v: *const f64,
    out: *mut f64,
) -> c_int {
    // SAFETY: the caller's contract, passed on.
    unsafe {
        with(handle, |s| {
            let u = s.nominal.b0_inv_mul(&s.joints(q, "q")?, &s.joints(v, "v")?);
            s.write(&u, out, "out")
        })
    }
}
