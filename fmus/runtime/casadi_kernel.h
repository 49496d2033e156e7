/* A kernel made of casadi-generated functions (DESIGN.md §3, kernel kinds 1 and 2):
 *   init(p) -> x0,  step(t, h, x, u, p) -> x_next,  output(t, x, u, p) -> y.
 * With a sub-step parameter, one doStep of h runs ceil(h / substep) equal steps. */
#ifndef COSOT_CASADI_KERNEL_H
#define COSOT_CASADI_KERNEL_H

#include "cosot_runtime.h"

typedef long long int cs_casadi_int; /* casadi's default casadi_int */

typedef int (*cs_casadi_eval)(const double **arg, double **res, cs_casadi_int *iw, double *w, int mem);
typedef int (*cs_casadi_work)(cs_casadi_int *sz_arg, cs_casadi_int *sz_res, cs_casadi_int *sz_iw,
                              cs_casadi_int *sz_w);

typedef struct {
    cs_casadi_eval eval;
    cs_casadi_work work;
} cs_casadi_fn;

typedef struct {
    cs_casadi_fn init, step, output;
    int substep_param; /* index into p of the internal sub-step [s], or -1 */
} cs_casadi_kernel_data;

extern const cs_kernel cs_casadi_kernel;

#endif
