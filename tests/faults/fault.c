/* A clock FMU that fails on request, for tests/test_fault_injection.py: parameter `mode` (0 none,
 * 1 segfault, 2 abort, 3 hang in doStep (20 s), 4 return Error) takes effect at the first doStep from t >= `at`.
 * Outputs: the time at the end of the last step (`clock`) and twice it (`twice`). */
#include <stdlib.h>
#include <unistd.h>

#include "cosot_runtime.h"

static int init(cs_instance *inst) {
    inst->x[0] = inst->t_start;
    return 0;
}

static int step(cs_instance *inst, double t, double h) {
    int mode = (int)inst->p[0];
    if (mode && t + 1e-9 >= inst->p[1]) {
        switch (mode) {
        case 1: {
            volatile int *nowhere = NULL;
            *nowhere = 1;
            break;
        }
        case 2:
            abort();
        case 3: /* long past any test's patience, but not forever: the thread the master left behind
                 * returns before the test session ends instead of sleeping through the interpreter's exit */
            for (int k = 0; k < 20; k++) sleep(1);
            CS_LOG_ERROR(inst, "fault injected at t = %g s: hung for 20 s", t);
            return 1;
        case 4:
            CS_LOG_ERROR(inst, "fault injected at t = %g s", t);
            return 1;
        default:
            break;
        }
    }
    inst->x[0] = t + h;
    return 0;
}

static int output(cs_instance *inst, double t) {
    (void)t;
    inst->y[0] = inst->x[0];
    inst->y[1] = 2 * inst->x[0];
    return 0;
}

const cs_kernel cs_fault_kernel = {NULL, NULL, init, step, output, NULL, NULL, NULL};
