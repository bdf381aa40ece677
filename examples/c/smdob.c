/*
 * The paper's controller in C: the tracking law of Eq. (8) with the sliding-mode
 * disturbance observer of Eqs. (10)-(11), discretised like the built-in `smdob`
 * (explicit Euler at the control period h, sgn(0) = 0):
 *
 *     xt = dq - xhat
 *     xhat <- xhat + h (f0 + B0 u + dhat + l1 xt)
 *     dhat <- dhat + h (-l2 dhat + l3 sgn(xt))
 *
 * The reference and the nominal model (f0, B0) are the library's, so in lockstep this
 * gives the built-in controller's torques bit for bit. Run it in the loop:
 *     hil run --controller-cmd examples/c/smdob
 */
#include <stdio.h>

#include "hil_client.h"

static int fail(const char *what) {
    fprintf(stderr, "smdob.c: %s: %s\n", what, hil_last_error());
    return 1;
}

static double sgn(double x) { return x > 0.0 ? 1.0 : (x < 0.0 ? -1.0 : 0.0); }

int main(void) {
    hil_scenario_t *s;
    hil_controller_t *c;
    uint32_t dof;
    double h, a1, k, l1, l2, l3;
    if (hil_scenario_open(NULL, &s) || hil_scenario_dof(s, &dof) ||
        hil_scenario_period_s(s, &h) || hil_scenario_law_gains(s, &a1, &k) ||
        hil_scenario_gain(s, "smdob", "l1", &l1) || hil_scenario_gain(s, "smdob", "l2", &l2) ||
        hil_scenario_gain(s, "smdob", "l3", &l3))
        return fail("scenario");
    if (hil_controller_open(NULL, NULL, &c)) return fail("joining the run");

    double xhat[HIL_MAX_DOF] = {0}, dhat[HIL_MAX_DOF] = {0};
    double qd[HIL_MAX_DOF], dqd[HIL_MAX_DOF], ddqd[HIL_MAX_DOF], f0[HIL_MAX_DOF];
    double w[HIL_MAX_DOF], b0u[HIL_MAX_DOF];
    hil_state_t st;
    hil_torque_t torque = {0};
    hil_telemetry_t tm = {0};
    int started = 0, status;
    uint64_t last = 0;
    while ((status = hil_controller_wait_state(c, &st)) == HIL_OK) {
        /* Joining a running plant, or braked (locked joints): restart from the
         * measurement; after lost states: re-synchronise the velocity estimate. */
        int braked = (st.flags & HIL_PLANT_FLAGS_BRAKED) != 0;
        for (uint32_t j = 0; j < dof; j++) {
            if ((!started && st.seq > 0) || braked) {
                xhat[j] = st.dq[j];
                dhat[j] = 0.0;
            } else if (started && st.seq != last + 1) {
                xhat[j] = st.dq[j];
            }
        }
        started = 1;
        last = st.seq;

        hil_scenario_reference(s, st.t, qd, dqd, ddqd);
        hil_scenario_nominal_f0(s, st.q, st.dq, f0);
        for (uint32_t j = 0; j < dof; j++) {
            double e1 = qd[j] - st.q[j], de1 = dqd[j] - st.dq[j];
            double e2 = de1 + a1 * e1, v = ddqd[j] + a1 * de1;
            w[j] = k * e2 - f0[j] + v - dhat[j];
            tm.qd[j] = qd[j];
            tm.e1[j] = e1;
        }
        hil_scenario_nominal_b0_inv_mul(s, st.q, w, torque.u);
        hil_scenario_nominal_b0_mul(s, st.q, torque.u, b0u);
        for (uint32_t j = 0; j < dof; j++) {
            double acc = f0[j] + b0u[j], xt = st.dq[j] - xhat[j];
            tm.dhat[j] = dhat[j];
            tm.xhat[j] = xhat[j];
            tm.nominal_acc[j] = acc;
            xhat[j] += h * (acc + dhat[j] + l1 * xt);
            dhat[j] += h * (-l2 * dhat[j] + l3 * sgn(xt));
        }
        if (hil_controller_send(c, &torque, &tm)) {
            fail("sending");
            break;
        }
    }
    int ok = status == HIL_END_OF_RUN || status == HIL_PLANT_LOST;
    if (!ok && status != HIL_OK) fail("waiting");
    if (hil_controller_close(c)) return fail("leaving the run");
    hil_scenario_free(s);
    return ok ? 0 : 1;
}
