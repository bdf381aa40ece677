//! The scenario calls of the C ABI, called as C calls them: the numbers and functions
//! are the project's own (the same bits as the controller crate's), errors are codes
//! with a message naming the field, and the per-cycle calls allocate nothing.

use controller::{Nominal, Reference};
use dynamics::alloc_count::{CountingAlloc, allocations};
use hil_client::HilStatus;
use hil_client::scenario::*;
use hil_client::status::hil_last_error;
use std::ffi::{CStr, CString, c_int};
use std::path::Path;

// Per thread: the other tests of this binary allocate in parallel.
#[global_allocator]
static COUNTING: CountingAlloc = CountingAlloc;

fn scenario_path(name: &str) -> CString {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../../scenarios/{name}.toml"));
    CString::new(path.to_string_lossy().into_owned()).unwrap()
}

fn last_error() -> String {
    // SAFETY: never null, NUL-terminated.
    unsafe { CStr::from_ptr(hil_last_error()) }
        .to_string_lossy()
        .into_owned()
}

fn open(name: &str) -> *mut HilScenario {
    let mut handle = std::ptr::null_mut();
    // SAFETY: a valid path and out pointer.
    let status = unsafe { hil_scenario_open(scenario_path(name).as_ptr(), &mut handle) };
    assert_eq!(status, 0, "{}", last_error());
    handle
}

#[test]
fn the_scenario_calls_give_the_controller_crates_bits_without_allocating() {
    for name in ["one_link", "two_link", "panda"] {
        let s = scenario::Scenario::load(
            Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../../scenarios/{name}.toml")),
        )
        .unwrap();
        let (reference, nominal) = (
            Reference::new(&s.controller.reference),
            Nominal::from_config(&s.controller.nominal),
        );
        let h = open(name);
        let (mut dof, mut period, mut a1, mut k) = (0u32, 0.0, 0.0, 0.0);
        // SAFETY: a live handle and valid out pointers, here and below.
        unsafe {
            assert_eq!(hil_scenario_dof(h, &mut dof), 0);
            assert_eq!(hil_scenario_period_s(h, &mut period), 0);
            assert_eq!(hil_scenario_law_gains(h, &mut a1, &mut k), 0);
        }
        assert_eq!(dof as usize, nominal.dof(), "{name}");
        assert_eq!(period, s.period_s());
        assert_eq!((a1, k), (s.controller.law.a1, s.controller.law.k));
        let (q, dq) = (
            [0.3, -0.7, 0.2, -1.9, 0.4, 1.5, 0.6],
            [0.5, 0.1, -0.3, 0.9, -0.2, 0.05, 1.0],
        );
        let mut out = [[0.0f64; 7]; 6];
        let before = allocations();
        for i in 0..200 {
            let t = i as f64 * period;
            let [qd, dqd, ddqd, f0, b0u, inv] = &mut out;
            // SAFETY: a live handle, arrays of HIL_MAX_DOF doubles.
            let statuses: [c_int; 4] = unsafe {
                [
                    hil_scenario_reference(
                        h,
                        t,
                        qd.as_mut_ptr(),
                        dqd.as_mut_ptr(),
                        ddqd.as_mut_ptr(),
                    ),
                    hil_scenario_nominal_f0(h, q.as_ptr(), dq.as_ptr(), f0.as_mut_ptr()),
                    hil_scenario_nominal_b0_mul(h, q.as_ptr(), dq.as_ptr(), b0u.as_mut_ptr()),
                    hil_scenario_nominal_b0_inv_mul(h, q.as_ptr(), dq.as_ptr(), inv.as_mut_ptr()),
                ]
            };
            assert_eq!(statuses, [0; 4]);
        }
        assert_eq!(allocations() - before, 0, "{name}: allocated");
        let t = 199.0 * period;
        let (qd, dqd, ddqd) = reference.at(t);
        let n = dof as usize;
        assert_eq!(out[0][..n], qd[..n]);
        assert_eq!(out[1][..n], dqd[..n]);
        assert_eq!(out[2][..n], ddqd[..n]);
        assert_eq!(out[3][..n], nominal.f0(&q, &dq)[..n]);
        assert_eq!(out[4][..n], nominal.b0_mul(&q, &dq)[..n]);
        assert_eq!(out[5][..n], nominal.b0_inv_mul(&q, &dq)[..n]);
        // SAFETY: the handle of `open`, freed once.
        assert_eq!(unsafe { hil_scenario_free(h) }, 0);
    }
}

#[test]
fn a_missing_gain_a_missing_file_and_a_null_are_codes_naming_the_cause() {
    let h = open("one_link");
    let mut x = 0.0;
    let gain = |section: &str, key: &str, x: &mut f64| {
        let (section, key) = (CString::new(section).unwrap(), CString::new(key).unwrap());
        // SAFETY: a live handle, NUL-terminated strings, a valid out pointer.
        unsafe { hil_scenario_gain(h, section.as_ptr(), key.as_ptr(), x) }
    };
    assert_eq!(gain("smdob", "l3", &mut x), 0);
    assert_eq!(x, 8.0);
    assert_eq!(
        gain("smdob", "l9", &mut x),
        HilStatus::HIL_SCENARIO as c_int
    );
    assert_eq!(last_error(), "`controller.smdob.l9` is not in the scenario");
    assert_eq!(gain("lqr", "q", &mut x), HilStatus::HIL_SCENARIO as c_int);
    assert_eq!(last_error(), "the scenario has no [controller.lqr] section");
    // SAFETY: a null out pointer is refused before any write.
    let status = unsafe { hil_scenario_dof(h, std::ptr::null_mut()) };
    assert_eq!(status, HilStatus::HIL_INVALID_ARGUMENT as c_int);
    assert_eq!(last_error(), "`out` is NULL");
    // SAFETY: the handle of `open`, freed once.
    unsafe { hil_scenario_free(h) };
    let mut handle = std::ptr::null_mut();
    let missing = CString::new("/nonexistent/scenario.toml").unwrap();
    // SAFETY: a valid path and out pointer.
    let status = unsafe { hil_scenario_open(missing.as_ptr(), &mut handle) };
    assert_eq!(status, HilStatus::HIL_SCENARIO as c_int);
    assert!(
        last_error().contains("/nonexistent/scenario.toml"),
        "{}",
        last_error()
    );
    assert!(handle.is_null());
}

#[test]
fn a_controller_outside_a_run_is_told_which_variable_is_missing() {
    use hil_client::controller::*;
    if std::env::var_os("HIL_RUN_ID").is_some() {
        return eprintln!("skipped: HIL_RUN_ID is set in this test's environment");
    }
    let mut handle = std::ptr::null_mut();
    // SAFETY: null strings (from the environment) and a valid out pointer.
    let status = unsafe { hil_controller_open(std::ptr::null(), std::ptr::null(), &mut handle) };
    assert_eq!(status, HilStatus::HIL_ENVIRONMENT as c_int);
    assert!(
        last_error().starts_with("HIL_RUN_ID is not set"),
        "{}",
        last_error()
    );
    assert!(handle.is_null());
    let mut state = ipc_types::messages::State::default();
    // SAFETY: a null handle is refused before any use.
    let status = unsafe { hil_controller_wait_state(std::ptr::null_mut(), &mut state) };
    assert_eq!(status, HilStatus::HIL_INVALID_ARGUMENT as c_int);
    assert_eq!(last_error(), "`controller` is NULL");
    // SAFETY: closing NULL is a no-op.
    assert_eq!(unsafe { hil_controller_close(std::ptr::null_mut()) }, 0);
}
