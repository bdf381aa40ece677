// A robot's driver as the plant of a hil run: the skeleton of a real arm's driver on
// the client library's plant side (hil_plant_run, wrapped by hil::run_plant). The
// library owns the loop: the ticks, the deadline on every torque, the hold-then-brake
// policy, the events, the recording and the plant's report. The driver only measures
// the arm's state and acts on what it is told.
//
// The places where a vendor SDK's calls go are marked VENDOR SDK. Here they are backed
// by a tiny fake arm (each joint an inertia with viscous friction, integrated with
// semi-implicit Euler), so the path a real arm takes is exercised end to end:
//   hil run --mode lockstep --plant-cmd examples/cpp/fake_robot
// `--fail-at K` makes the fake arm refuse the torque of cycle K, which ends the run
// there as a failing driver would.
//
// What stays with a real arm: its own firmware watchdog. When this process dies the
// library cannot brake the arm; the arm must stop on its own when no torque comes.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "hil_client.hpp"

namespace {

// The fake arm standing in for the hardware: what the SDK would talk to.
class FakeArm {
public:
    FakeArm(uint32_t dof, const double *q0, const double *dq0, double period_s)
        : q_(q0, q0 + dof), dq_(dq0, dq0 + dof), h_max_(period_s / 10.0) {}

    void measure(double *q, double *dq) const {
        for (size_t j = 0; j < q_.size(); ++j) {
            q[j] = q_[j];
            dq[j] = dq_[j];
        }
    }

    double acceleration(size_t j, double u) const { return (u - kFriction * dq_[j]) / kInertia; }

    // Lets `u` act for `dt` seconds, or holds the joints still when `locked`.
    void act(const double *u, bool locked, double dt) {
        if (dt <= 0.0) return;
        if (locked) {
            for (double &v : dq_) v = 0.0;
            return;
        }
        int steps = static_cast<int>(std::ceil(dt / h_max_));
        double h = dt / steps;
        for (int s = 0; s < steps; ++s) {
            for (size_t j = 0; j < q_.size(); ++j) {
                dq_[j] += h * acceleration(j, u[j]);
                q_[j] += h * dq_[j];  // semi-implicit: the new velocity moves the joint
            }
        }
    }

private:
    static constexpr double kInertia = 0.5;   // kg m^2 per joint
    static constexpr double kFriction = 0.1;  // N m s / rad
    std::vector<double> q_, dq_;
    double h_max_;
};

// The driver hil::run_plant calls, one cycle at a time, from the loop's thread.
class RobotDriver {
public:
    RobotDriver(const hil::Scenario &scenario, uint64_t fail_at)
        : dof_(scenario.dof()), period_s_(scenario.period_s()), fail_at_(fail_at),
          arm_(make_arm(scenario)) {
        // VENDOR SDK: connect to the arm, switch it to torque control, read its limits.
    }

    // The measured state at tick k: joint positions and velocities, `dof` each.
    bool read_state(uint64_t /*k*/, double /*t*/, uint32_t dof, double *q, double *dq) {
        if (dof != dof_) return false;
        // VENDOR SDK: the arm's latest joint positions and velocities, e.g.
        //   sdk.read_joint_state(q, dq);
        arm_.measure(q, dq);
        return true;
    }

    // The cycle's decision: `u` (saturated at the scenario's limits) acts, or the
    // brake is engaged (`locked`), from `at_s` into the period.
    bool write_torque(const hil_robot_command_t &c, hil_robot_truth_t &truth) {
        if (c.k == fail_at_) return false;
        // VENDOR SDK: a real arm is told now, at the decision's instant:
        //   if (c.locked) sdk.engage_brake();
        //   else { if (c.decision == HIL_DECISION_REARM) sdk.release_brake();
        //          sdk.set_joint_torques(c.u); }
        // The fake arm instead simulates the period: what acted before the decision,
        // then the decision to the period's end.
        for (uint32_t j = 0; j < c.dof; ++j) {
            truth.qdd[j] = c.locked ? 0.0 : arm_.acceleration(j, c.u[j]);
        }
        truth.known = HIL_TRUTH_QDD;  // no disturbance is known to this arm
        arm_.act(c.u_before, c.locked_before != 0, c.at_s);
        arm_.act(c.u, c.locked != 0, period_s_ - c.at_s);
        return true;
    }

private:
    static FakeArm make_arm(const hil::Scenario &scenario) {
        double q0[HIL_MAX_DOF] = {0}, dq0[HIL_MAX_DOF] = {0};
        scenario.initial_state(q0, dq0);
        return FakeArm(scenario.dof(), q0, dq0, scenario.period_s());
    }

    uint32_t dof_;
    double period_s_;
    uint64_t fail_at_;
    FakeArm arm_;
};

}  // namespace

int main(int argc, char **argv) {
    uint64_t fail_at = UINT64_MAX;
    if (argc == 3 && std::strcmp(argv[1], "--fail-at") == 0) {
        fail_at = std::strtoull(argv[2], nullptr, 10);
    } else if (argc != 1) {
        std::fprintf(stderr, "usage: fake_robot [--fail-at CYCLE]\n");
        return 2;
    }
    try {
        hil::Scenario scenario;  // the run's HIL_SCENARIO
        RobotDriver driver(scenario, fail_at);
        int status = hil::run_plant(driver);
        // VENDOR SDK: leave the arm braked, whatever ended the run.
        return status == HIL_OK ? 0 : 1;
    } catch (const hil::Error &e) {
        std::fprintf(stderr, "fake_robot: %s\n", e.what());
        return 1;
    }
}
