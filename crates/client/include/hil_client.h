/*
 * The hil client library's C ABI: a controller joined to a run, a robot run as the
 * run's plant, and the scenario as plain data. Generated from crates/client/src by
 * cbindgen: do not edit.
 * docs/CONTRACT.md ("The C ABI") explains every call; examples/c/ uses them.
 *
 * Every function returns an int status: HIL_OK (0) or a negative hil_status_t;
 * hil_last_error() gives the calling thread's last message.
 */

#ifndef HIL_CLIENT_H
#define HIL_CLIENT_H

#include <stdint.h>
#include "hil_contract.h"

// `hil_robot_command_t.decision`: the torque that arrived acts.
#define HIL_DECISION_APPLY 0

// A tolerated miss: the last accepted torque keeps acting.
#define HIL_DECISION_HOLD 1

// Too many misses: engage the brake at `at_s` (the held torque acts until then).
#define HIL_DECISION_ENGAGE_BRAKE 2

// The brake stays engaged.
#define HIL_DECISION_STAY_BRAKED 3

// An announced controller proved itself: release the brake at `at_s` and apply `u`.
#define HIL_DECISION_REARM 4

// `hil_robot_truth_t.known`: `qdd` holds the joints' acceleration.
#define HIL_TRUTH_QDD 1

// `hil_robot_truth_t.known`: `disturbance` holds the external disturbance.
#define HIL_TRUTH_DISTURBANCE 2

// The status every `hil_*` function returns, as an `int`. The waits' outcomes other
// than a state come first; the errors are -10 and below.
typedef enum {
  // Done (a wait: `*out` holds the next state).
  HIL_OK = 0,
  // The plant announced the end of the run: close the controller (goodbye) and exit 0.
  HIL_END_OF_RUN = -1,
  // The plant's process died, ended without ending the run, or stayed silent past
  // the plant timeout (a `plant_lost` event was sent): close and exit.
  HIL_PLANT_LOST = -2,
  // No state within the wait's timeout, or none from any plant within the start-up
  // timeout (the message says which).
  HIL_TIMEOUT = -3,
  // SIGINT, SIGTERM or SIGHUP arrived: close and exit.
  HIL_INTERRUPTED = -4,
  // A null pointer, a bad string or a number out of range.
  HIL_INVALID_ARGUMENT = -10,
  // The environment `hil run` gives a controller lacks a variable, or one is invalid.
  HIL_ENVIRONMENT = -11,
  // The scenario does not load, or lacks what was asked of it.
  HIL_SCENARIO = -12,
  // The run's shared memory refused: a service, a port, a live controller already.
  HIL_TRANSPORT = -13,
  // A call out of order (a send with no state to answer, a second send).
  HIL_ORDER = -14,
  // A defect of the library (it panicked); the handle should not be used again.
  HIL_PANIC = -15,
  // A robot callback returned non-zero, or measured a state that is not finite: the
  // plant stopped the run there.
  HIL_ROBOT = -16,
} hil_status_t;

// A controller joined to a run (opaque): created by `hil_controller_open`, closed
// and freed by `hil_controller_close`. One thread at a time.
typedef struct hil_controller_t hil_controller_t;

// A loaded scenario (opaque): created by `hil_scenario_open`, freed by
// `hil_scenario_free`. One thread at a time (the URDF model keeps a per-`q` factor).
typedef struct hil_scenario_t hil_scenario_t;

// What the robot does over cycle `k`'s period, once the library has judged the
// cycle's torque exactly as the built-in plant judges it. A real arm applies `u` (or
// locks its brake) on receipt; a simulator splits the period at `at_s`, `u_before`
// (or the lock) acting until then. Torques are saturated at the scenario's limits;
// entries beyond `dof` are 0.
typedef struct {
  // The cycle.
  uint64_t k;
  // Its time (s).
  double t;
  uint32_t dof;
  // `HIL_DECISION_*`.
  uint32_t decision;
  // The instant the decision acts at, seconds into the period (0: from its start).
  double at_s;
  // 1: the joints are locked (braked) until `at_s`; `u_before` is then 0.
  uint32_t locked_before;
  // 1: the joints are locked from `at_s` on; `u` is then 0.
  uint32_t locked;
  // 1: the accepted torque was clipped at the actuator limit.
  uint32_t saturated;
  uint32_t _reserved;
  // The torque acting until `at_s`.
  double u_before[HIL_MAX_DOF];
  // The torque acting from `at_s` to the end of the period.
  double u[HIL_MAX_DOF];
} hil_robot_command_t;

// What the robot may know of a cycle besides its encoders, for the monitor's ground
// truth: set `known` to the `HIL_TRUTH_*` bits of the arrays it filled (zeroed before
// the call; what is not known is recorded as zeros).
typedef struct {
  uint32_t known;
  uint32_t _reserved;
  // The joints' acceleration at the cycle's state.
  double qdd[HIL_MAX_DOF];
  // The external disturbance at the cycle's time.
  double disturbance[HIL_MAX_DOF];
} hil_robot_truth_t;

// A robot's driver: its two callbacks and the pointer they are given. Both run in the
// loop's thread, on the cycle's path: neither may block for long, and neither may
// throw or unwind.
typedef struct {
  void *user;
  // The measured state at tick `k` (time `t`): `dof` entries of `q` and `dq` (arrays
  // of `HIL_MAX_DOF`, zeroed). 0 on success; anything else ends the run.
  int (*read_state)(void *user, uint64_t k, double t, uint32_t dof, double *q, double *dq);
  // Acts on cycle `command->k`'s decision; may fill `truth`. 0 on success; anything
  // else ends the run.
  int (*write_torque)(void *user, const hil_robot_command_t *command, hil_robot_truth_t *truth);
} hil_robot_t;

#ifdef __cplusplus
extern "C" {
#endif // __cplusplus

// The contract of this library as JSON (what `hil contract --json` prints for the same
// build): a NUL-terminated string owned by the library, valid for the life of the
// process. Never null.
const char *hil_contract_json(void);

// Joins the run as its controller: `run_id` and `scenario` (NULL: `HIL_RUN_ID` and
// `HIL_SCENARIO`), the rest of the environment `hil run --controller-cmd` gives
// (`HIL_MODE`, `HIL_WAIT`, `HIL_STARTUP_TIMEOUT`, `HIL_OUT`, `HIL_INJECT_DELAY`,
// `HIL_MLOCKALL`; unset, the built-in controller's defaults). Installs handlers for
// SIGINT, SIGTERM and SIGHUP (a wait then returns `HIL_INTERRUPTED`), dies with the
// run's supervisor, opens the ports and says hello. Refused when the run already has a
// live controller.
//
// # Safety
// `run_id` and `scenario` are null or NUL-terminated strings; `out` is valid for one
// write.
int hil_controller_open(const char *run_id, const char *scenario, hil_controller_t **out);

// Waits for the next state and copies it to `*out`: `HIL_OK`, or `HIL_END_OF_RUN`,
// `HIL_PLANT_LOST`, `HIL_TIMEOUT` (no plant within the start-up timeout),
// `HIL_INTERRUPTED`. See `hil_controller_wait_state_for`.
//
// # Safety
// `handle` is a live handle; `out` is valid for one write.
int hil_controller_wait_state(hil_controller_t *handle, hil_state_t *out);

// `hil_controller_wait_state`, giving up with `HIL_TIMEOUT` after `timeout_ns`
// (`UINT64_MAX`: never). The wait is the built-in controller's: in real time with
// `HIL_WAIT=hybrid` it sleeps until shortly before the state is due (one period after
// the last one's stamp) and spins through its arrival; the plant's wake-up for the
// last torque is paid here. A state's `flags & HIL_PLANT_FLAGS_BRAKED` and a gap in
// `seq` are the caller's to act on (restart or re-synchronise an observer).
//
// # Safety
// `handle` is a live handle; `out` is valid for one write.
int hil_controller_wait_state_for(hil_controller_t *handle, uint64_t timeout_ns, hil_state_t *out);

// Answers the state the last wait returned: sends `torque` (its `u`, and `dof`, 0 for
// the state's), wakes the plant, then sends `telemetry` (NULL: zeros but `u`). The
// library sets what only it knows in the copies it sends: `answers`/`seq`, `t`,
// `received_ns`, `stamp_ns` (now), `controller_id`, `count`, the `HOST_STALL` flag and
// the telemetry's `u` and `dof` (the torque's). `HIL_ORDER` when no state is pending.
//
// # Safety
// `handle` is a live handle; `torque` is valid for one read, `telemetry` null or too.
int hil_controller_send(hil_controller_t *handle,
                        const hil_torque_t *torque,
                        const hil_telemetry_t *telemetry);

// Names the controller in its stats file (`controller_stats_<pid>.json`): a script's
// name where the executable is an interpreter's (default: the executable's file name).
//
// # Safety
// `handle` is a live handle; `name` is a NUL-terminated string valid for the call.
int hil_controller_set_name(hil_controller_t *handle, const char *name);

// Leaves the run: the last telemetry, goodbye with the number of states answered,
// `controller_stats_<pid>.json` under `HIL_OUT` when set; frees the handle (also when
// the status is not `HIL_OK`). NULL is ignored.
//
// # Safety
// `handle` is null or a live handle, not used after this call.
int hil_controller_close(hil_controller_t *handle);

// Runs the robot as the plant of the run `hil run --plant-cmd` started this process
// for, and returns at the end of the run. `run_id` and `scenario` (NULL: `HIL_RUN_ID`
// and `HIL_SCENARIO`), the rest from the environment (`HIL_MODE`, `HIL_CPU`,
// `HIL_FIFO`, `HIL_OUT`, ...: docs/CONTRACT.md; unset, the built-in plant's
// defaults). Like the built-in plant it pins itself and takes SCHED_FIFO as asked,
// handles SIGINT, SIGTERM and SIGHUP, dies with the run's supervisor, waits for the
// controller (and monitor), ticks every cycle, judges every torque, holds and brakes,
// publishes the truth and the events, and writes `plant_timing.json` under `HIL_OUT`.
//
// `HIL_OK` at the end of the run; `HIL_ROBOT` when a callback returned non-zero or
// measured a state that is not finite (no callback is made after that: the robot's
// own safety takes over); `HIL_INTERRUPTED`; `HIL_ENVIRONMENT`, `HIL_SCENARIO`,
// `HIL_TRANSPORT` (no controller in time, a live plant already) before or during the
// run. `hil_last_error()` says what happened.
//
// # Safety
// `run_id` and `scenario` are null or NUL-terminated strings; `robot` points to a
// valid `hil_robot_t` whose callbacks may be called with its `user` until the call
// returns.
int hil_plant_run(const char *run_id, const char *scenario, const hil_robot_t *robot);

// Loads the scenario file `path` (NULL: the `HIL_SCENARIO` of the run) and checks its
// gains; `*out` is the handle, to be freed with `hil_scenario_free`. An error names
// the file and the field (`hil_last_error`).
//
// # Safety
// `path` is null or a NUL-terminated string; `out` is valid for one write.
int hil_scenario_open(const char *path, hil_scenario_t **out);

// Frees a handle of `hil_scenario_open`; NULL is ignored.
//
// # Safety
// `handle` is null or a live handle, not used after this call.
int hil_scenario_free(hil_scenario_t *handle);

// The controller's joint count (its nominal model's), the `dof` of every state.
//
// # Safety
// `handle` is a live handle; `out` is valid for one write.
int hil_scenario_dof(const hil_scenario_t *handle, uint32_t *out);

// The control rate `run.rate_hz` (Hz).
//
// # Safety
// `handle` is a live handle; `out` is valid for one write.
int hil_scenario_rate_hz(const hil_scenario_t *handle, double *out);

// The control period h (s), computed as every process of the run computes it: the
// step of the built-in observers.
//
// # Safety
// `handle` is a live handle; `out` is valid for one write.
int hil_scenario_period_s(const hil_scenario_t *handle, double *out);

// The run's simulated duration `run.duration_s` (s).
//
// # Safety
// `handle` is a live handle; `out` is valid for one write.
int hil_scenario_duration_s(const hil_scenario_t *handle, double *out);

// The number of cycles of the run, `round(rate_hz * duration_s)`.
//
// # Safety
// `handle` is a live handle; `out` is valid for one write.
int hil_scenario_cycles(const hil_scenario_t *handle, uint64_t *out);

// The gains `[controller.law]` of the paper's Eq. (8): `a1` and `k`.
//
// # Safety
// `handle` is a live handle; `a1` and `k` are valid for one write each.
int hil_scenario_law_gains(const hil_scenario_t *handle, double *a1, double *k);

// A number of an observer's gain table: `[controller.<section>] <key>` (`"smdob"`,
// `"l1"`). An error names the field.
//
// # Safety
// `handle` is a live handle; `section` and `key` NUL-terminated strings; `out` valid
// for one write.
int hil_scenario_gain(const hil_scenario_t *handle,
                      const char *section,
                      const char *key,
                      double *out);

// The plant's initial state, `plant.initial_q` and `plant.initial_dq` (a robot's
// simulator starts there).
//
// # Safety
// `handle` is a live handle; `q` and `dq` each have room for `dof` doubles.
int hil_scenario_initial_state(const hil_scenario_t *handle, double *q, double *dq);

// The actuator limit per joint (N m), `plant.torque_limit`: beyond it the plant
// saturates a torque.
//
// # Safety
// `handle` is a live handle; `out` has room for `dof` doubles.
int hil_scenario_torque_limit(const hil_scenario_t *handle, double *out);

// The reference `q_d(t)` and its first two derivatives, as the built-in controller
// evaluates them.
//
// # Safety
// `handle` is a live handle; `qd`, `dqd`, `ddqd` each have room for `dof` doubles.
int hil_scenario_reference(const hil_scenario_t *handle,
                           double t,
                           double *qd,
                           double *dqd,
                           double *ddqd);

// The nominal model's drift `f0(q, dq)` of `qdd = f0(q, dq) + B0(q) u`.
//
// # Safety
// `handle` is a live handle; `q`, `dq` hold and `out` has room for `dof` doubles.
int hil_scenario_nominal_f0(const hil_scenario_t *handle,
                            const double *q,
                            const double *dq,
                            double *out);

// The nominal input matrix applied to a torque: `B0(q) u`.
//
// # Safety
// `handle` is a live handle; `q`, `u` hold and `out` has room for `dof` doubles.
int hil_scenario_nominal_b0_mul(const hil_scenario_t *handle,
                                const double *q,
                                const double *u,
                                double *out);

// Its inverse applied to an acceleration: `B0(q)^-1 v` (the torque that gives `v`).
//
// # Safety
// `handle` is a live handle; `q`, `v` hold and `out` has room for `dof` doubles.
int hil_scenario_nominal_b0_inv_mul(const hil_scenario_t *handle,
                                    const double *q,
                                    const double *v,
                                    double *out);

// The message of the last call on this thread that did not return `HIL_OK` (`""` if
// none): valid until the next such call on this thread. Never null; the library owns it.
const char *hil_last_error(void);

#ifdef __cplusplus
}  // extern "C"
#endif  // __cplusplus

#endif  /* HIL_CLIENT_H */
