/*
 * The smallest controller: the paper's law, Eq. (8), without an observer (the built-in
 * `pd`): u = B0^-1 (k e2 - f0 + v), e2 = de1 + a1 e1, v = qdd_d + a1 de1.
 * Run it in the loop:  hil run --controller-cmd examples/c/pd
 */
#include <stdio.h>

#include "hil_client.h"

static int fail(const char *what) {
    fprintf(stderr, "pd.c: %s: %s\n", what, hil_last_error());
    return 1;
}

int main(void) {
    hil_scenario_t *s;
    hil_controller_t *c;
    uint32_t dof;
    double a1, k;
    if (hil_scenario_open(NULL, &s) || hil_scenario_dof(s, &dof) ||
        hil_scenario_law_gains(s, &a1, &k))
        return fail("scenario");
    if (hil_controller_open(NULL, NULL, &c)) return fail("joining the run");

    double qd[HIL_MAX_DOF], dqd[HIL_MAX_DOF], ddqd[HIL_MAX_DOF], f0[HIL_MAX_DOF];
    double w[HIL_MAX_DOF], b0u[HIL_MAX_DOF];
    hil_state_t st;
    hil_torque_t torque = {0};
    hil_telemetry_t tm = {0};
    int status;
    while ((status = hil_controller_wait_state(c, &st)) == HIL_OK) {
        hil_scenario_reference(s, st.t, qd, dqd, ddqd);
        hil_scenario_nominal_f0(s, st.q, st.dq, f0);
        for (uint32_t j = 0; j < dof; j++) {
            double e1 = qd[j] - st.q[j], de1 = dqd[j] - st.dq[j];
            w[j] = k * (de1 + a1 * e1) - f0[j] + (ddqd[j] + a1 * de1);
            tm.qd[j] = qd[j];
            tm.e1[j] = e1;
        }
        hil_scenario_nominal_b0_inv_mul(s, st.q, w, torque.u);
        hil_scenario_nominal_b0_mul(s, st.q, torque.u, b0u);
        for (uint32_t j = 0; j < dof; j++) tm.nominal_acc[j] = f0[j] + b0u[j];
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
