// The paper's SMDOB controller (Eq. (8) with Eqs. (10)-(11)) through the C++ wrapper:
// the same arithmetic as examples/c/smdob.c and the built-in `smdob`, bit for bit.
// Run it in the loop:  hil run --controller-cmd examples/cpp/smdob
#include <cstdio>

#include "hil_client.hpp"

namespace {

double sgn(double x) { return x > 0.0 ? 1.0 : (x < 0.0 ? -1.0 : 0.0); }

struct Smdob {
    double l1, l2, l3;
    double xhat[HIL_MAX_DOF] = {0}, dhat[HIL_MAX_DOF] = {0};
    void reset(uint32_t j, const hil_state_t &st) { xhat[j] = st.dq[j], dhat[j] = 0.0; }
    void update(uint32_t j, double dq, double acc, double h) {
        double xt = dq - xhat[j];
        xhat[j] += h * (acc + dhat[j] + l1 * xt);
        dhat[j] += h * (-l2 * dhat[j] + l3 * sgn(xt));
    }
};

int serve() {
    hil::Scenario s;
    const uint32_t dof = s.dof();
    const double h = s.period_s();
    double a1, k;
    s.law_gains(a1, k);
    Smdob obs{s.gain("smdob", "l1"), s.gain("smdob", "l2"), s.gain("smdob", "l3")};
    hil::Controller c;
    double qd[HIL_MAX_DOF], dqd[HIL_MAX_DOF], ddqd[HIL_MAX_DOF], f0[HIL_MAX_DOF];
    double w[HIL_MAX_DOF], b0u[HIL_MAX_DOF];
    hil_state_t st;
    hil_torque_t torque{};
    hil_telemetry_t tm{};
    bool started = false;
    uint64_t last = 0;
    while (c.wait(st)) {
        const bool braked = (st.flags & HIL_PLANT_FLAGS_BRAKED) != 0;
        for (uint32_t j = 0; j < dof; j++) {
            if ((!started && st.seq > 0) || braked) obs.reset(j, st);
            else if (started && st.seq != last + 1) obs.xhat[j] = st.dq[j];
        }
        started = true;
        last = st.seq;
        s.reference(st.t, qd, dqd, ddqd);
        s.f0(st.q, st.dq, f0);
        for (uint32_t j = 0; j < dof; j++) {
            double e1 = qd[j] - st.q[j], de1 = dqd[j] - st.dq[j];
            double e2 = de1 + a1 * e1, v = ddqd[j] + a1 * de1;
            w[j] = k * e2 - f0[j] + v - obs.dhat[j];
            tm.qd[j] = qd[j];
            tm.e1[j] = e1;
        }
        s.b0_inv_mul(st.q, w, torque.u);
        s.b0_mul(st.q, torque.u, b0u);
        for (uint32_t j = 0; j < dof; j++) {
            tm.dhat[j] = obs.dhat[j];
            tm.xhat[j] = obs.xhat[j];
            tm.nominal_acc[j] = f0[j] + b0u[j];
            obs.update(j, st.dq[j], tm.nominal_acc[j], h);
        }
        c.send(torque, &tm);
    }
    const int ended = c.ended();
    c.close();
    return ended == HIL_END_OF_RUN || ended == HIL_PLANT_LOST ? 0 : 1;
}

}  // namespace

int main() {
    try {
        return serve();
    } catch (const hil::Error &e) {
        std::fprintf(stderr, "smdob.cpp: %s\n", e.what());
        return 1;
    }
}
