// A thin C++ wrapper of the hil client library's C ABI (hil_client.h): one class per
// handle, which frees it in its destructor, and run_plant for a robot's driver. Errors throw hil::Error (the status and
// hil_last_error()); the ends of a run are not errors: Controller::wait returns false
// and Controller::ended() says which (HIL_END_OF_RUN, HIL_PLANT_LOST,
// HIL_INTERRUPTED, HIL_TIMEOUT). Neither class is copyable; each is used by one thread at a time.
#pragma once

#include <stdexcept>
#include <string>

#include "hil_client.h"

namespace hil {

class Error : public std::runtime_error {
public:
    Error(int status, const std::string &what) : std::runtime_error(what), status_(status) {}
    int status() const { return status_; }

private:
    int status_;
};

inline void check(int status, const char *what) {
    if (status != HIL_OK) throw Error(status, std::string(what) + ": " + hil_last_error());
}

// The scenario as plain data; joint arrays hold at least dof() doubles.
class Scenario {
public:
    // `path` nullptr: the run's HIL_SCENARIO.
    explicit Scenario(const char *path = nullptr) { check(hil_scenario_open(path, &h_), "scenario"); }
    ~Scenario() { hil_scenario_free(h_); }
    Scenario(const Scenario &) = delete;
    Scenario &operator=(const Scenario &) = delete;

    uint32_t dof() const { return get<uint32_t>(hil_scenario_dof, "dof"); }
    double period_s() const { return get<double>(hil_scenario_period_s, "period"); }
    double rate_hz() const { return get<double>(hil_scenario_rate_hz, "rate"); }
    void law_gains(double &a1, double &k) const { check(hil_scenario_law_gains(h_, &a1, &k), "law gains"); }
    double gain(const char *section, const char *key) const {
        double value;
        check(hil_scenario_gain(h_, section, key, &value), "gain");
        return value;
    }
    void initial_state(double *q, double *dq) const {
        check(hil_scenario_initial_state(h_, q, dq), "initial state");
    }
    void reference(double t, double *qd, double *dqd, double *ddqd) const {
        check(hil_scenario_reference(h_, t, qd, dqd, ddqd), "reference");
    }
    void f0(const double *q, const double *dq, double *out) const {
        check(hil_scenario_nominal_f0(h_, q, dq, out), "f0");
    }
    void b0_mul(const double *q, const double *u, double *out) const {
        check(hil_scenario_nominal_b0_mul(h_, q, u, out), "B0 u");
    }
    void b0_inv_mul(const double *q, const double *v, double *out) const {
        check(hil_scenario_nominal_b0_inv_mul(h_, q, v, out), "B0^-1 v");
    }

private:
    template <typename T, typename F> T get(F f, const char *what) const {
        T value;
        check(f(h_, &value), what);
        return value;
    }
    hil_scenario_t *h_ = nullptr;
};

// The run's controller: joined (hello) on construction, left (goodbye) by close() or
// the destructor.
class Controller {
public:
    // nullptr: the run's HIL_RUN_ID and HIL_SCENARIO.
    explicit Controller(const char *run_id = nullptr, const char *scenario = nullptr) {
        check(hil_controller_open(run_id, scenario, &h_), "joining the run");
    }
    ~Controller() {
        if (h_) hil_controller_close(h_);
    }
    Controller(const Controller &) = delete;
    Controller &operator=(const Controller &) = delete;

    // The next state in `out`: true; false when the run is over for this controller.
    bool wait(hil_state_t &out) {
        int status = hil_controller_wait_state(h_, &out);
        if (status == HIL_OK) return true;
        if (status > HIL_INVALID_ARGUMENT) {
            ended_ = status;
            return false;
        }
        check(status, "waiting for a state");
        return false;
    }
    void send(const hil_torque_t &torque, const hil_telemetry_t *telemetry) {
        check(hil_controller_send(h_, &torque, telemetry), "sending");
    }
    // Why wait() returned false (HIL_OK while it has not).
    int ended() const { return ended_; }
    void close() {
        hil_controller_t *h = h_;
        h_ = nullptr;
        check(hil_controller_close(h), "leaving the run");
    }

private:
    hil_controller_t *h_ = nullptr;
    int ended_ = HIL_OK;
};

// Runs `robot` as the run's plant until the run ends (hil_plant_run). `Robot` has
//   bool read_state(uint64_t k, double t, uint32_t dof, double *q, double *dq);
//   bool write_torque(const hil_robot_command_t &command, hil_robot_truth_t &truth);
// called from this thread, one cycle at a time; false (or an exception, which never
// crosses the C ABI) stops the run. Returns HIL_OK, or HIL_INTERRUPTED (SIGINT,
// SIGTERM, SIGHUP); throws Error otherwise (HIL_ROBOT when a call failed).
template <typename Robot>
int run_plant(Robot &robot, const char *run_id = nullptr, const char *scenario = nullptr) {
    struct Calls {
        static int read_state(void *user, uint64_t k, double t, uint32_t dof, double *q, double *dq) {
            try {
                return static_cast<Robot *>(user)->read_state(k, t, dof, q, dq) ? 0 : 1;
            } catch (...) {
                return 2;
            }
        }
        static int write_torque(void *user, const hil_robot_command_t *command, hil_robot_truth_t *truth) {
            try {
                return static_cast<Robot *>(user)->write_torque(*command, *truth) ? 0 : 1;
            } catch (...) {
                return 2;
            }
        }
    };
    hil_robot_t callbacks{&robot, &Calls::read_state, &Calls::write_torque};
    int status = hil_plant_run(run_id, scenario, &callbacks);
    if (status != HIL_INTERRUPTED) check(status, "running the robot");
    return status;
}

}  // namespace hil
