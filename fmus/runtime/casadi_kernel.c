#include "casadi_kernel.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

typedef struct {
    const double **arg;
    double **res;
    cs_casadi_int *iw;
    double *w;
    double *x_next;
    double t, h; /* scalars handed to casadi by address */
} workspace;

static const cs_casadi_kernel_data *data_of(const cs_instance *inst) {
    return (const cs_casadi_kernel_data *)inst->model->kernel_data;
}

static int create(cs_instance *inst) {
    const cs_casadi_kernel_data *d = data_of(inst);
    const cs_casadi_fn *fns[3] = {&d->init, &d->step, &d->output};
    cs_casadi_int n_arg = 0, n_res = 0, n_iw = 0, n_w = 0;
    for (int i = 0; i < 3; i++) {
        cs_casadi_int a = 0, r = 0, iw = 0, w = 0;
        if (fns[i]->work(&a, &r, &iw, &w)) return 1;
        if (a > n_arg) n_arg = a;
        if (r > n_res) n_res = r;
        if (iw > n_iw) n_iw = iw;
        if (w > n_w) n_w = w;
    }
    workspace *ws = calloc(1, sizeof *ws);
    if (!ws) return 1;
    inst->kernel_mem = ws;
    ws->arg = calloc((size_t)n_arg + 1, sizeof *ws->arg);
    ws->res = calloc((size_t)n_res + 1, sizeof *ws->res);
    ws->iw = calloc((size_t)n_iw + 1, sizeof *ws->iw);
    ws->w = calloc((size_t)n_w + 1, sizeof *ws->w);
    ws->x_next = calloc((size_t)inst->model->nx + 1, sizeof *ws->x_next);
    return !(ws->arg && ws->res && ws->iw && ws->w && ws->x_next);
}

static void destroy(cs_instance *inst) {
    workspace *ws = inst->kernel_mem;
    free(ws->arg);
    free(ws->res);
    free(ws->iw);
    free(ws->w);
    free(ws->x_next);
    free(ws);
    inst->kernel_mem = NULL;
}

static int init(cs_instance *inst) {
    workspace *ws = inst->kernel_mem;
    ws->arg[0] = inst->p;
    ws->res[0] = inst->x;
    return data_of(inst)->init.eval(ws->arg, ws->res, ws->iw, ws->w, 0);
}

/* The name of the parameter at index `offset` of p (the sub-step), for messages. */
static const char *substep_name(const cs_instance *inst, int offset) {
    const cs_model *m = inst->model;
    for (int i = 0; i < m->nvars; i++)
        if (m->vars[i].kind == CS_PARAMETER && m->vars[i].offset == offset) return m->vars[i].name;
    return "substep";
}

static int step(cs_instance *inst, double t, double h) {
    const cs_casadi_kernel_data *d = data_of(inst);
    workspace *ws = inst->kernel_mem;
    long n = 1;
    if (d->substep_param >= 0) {
        double substep = inst->p[d->substep_param];
        /* the tolerance keeps h = k * substep from rounding up to k + 1 */
        double steps = ceil(h / substep - 1e-9);
        if (!(steps <= CS_MAX_SUBSTEPS)) { /* NaN too; checked before the cast, which would overflow */
            CS_LOG_ERROR(inst, "a step of %.9g s needs %.3g sub-steps of %.9g s (parameter '%s'), more than the "
                               "maximum of %.0f per doStep: take a smaller communication step or a larger '%s'",
                         h, steps, substep, substep_name(inst, d->substep_param),
                         CS_MAX_SUBSTEPS, substep_name(inst, d->substep_param));
            return 1;
        }
        n = (long)steps;
        if (n < 1) n = 1;
    }
    ws->h = h / (double)n;
    ws->arg[0] = &ws->t;
    ws->arg[1] = &ws->h;
    ws->arg[2] = inst->x;
    ws->arg[3] = inst->u;
    ws->arg[4] = inst->p;
    ws->res[0] = ws->x_next;
    size_t bytes = sizeof(double) * (size_t)inst->model->nx;
    for (long i = 0; i < n; i++) {
        ws->t = t + (double)i * ws->h;
        if (d->step.eval(ws->arg, ws->res, ws->iw, ws->w, 0)) return 1;
        memcpy(inst->x, ws->x_next, bytes);
    }
    return 0;
}

static int output(cs_instance *inst, double t) {
    workspace *ws = inst->kernel_mem;
    ws->t = t;
    ws->arg[0] = &ws->t;
    ws->arg[1] = inst->x;
    ws->arg[2] = inst->u;
    ws->arg[3] = inst->p;
    ws->res[0] = inst->y;
    return data_of(inst)->output.eval(ws->arg, ws->res, ws->iw, ws->w, 0);
}

const cs_kernel cs_casadi_kernel = {
    .create = create,
    .destroy = destroy,
    .init = init,
    .step = step,
    .output = output,
};
