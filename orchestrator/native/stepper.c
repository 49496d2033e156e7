/*
 * The master's macro step in C: for each component in order, gather its inputs
 * from the value vector V, set them, doStep, get its outputs into V. Python
 * calls cs_macro_step once per macro step (events, recording and errors stay
 * in Python); the loop over components costs a few nanoseconds instead of
 * microseconds of interpreter time. The FMI functions are called through the
 * pointers the FMU's binary exports, exactly as the Python loop would.
 */
#include <stdbool.h>
#include <stddef.h>
#include <time.h>

typedef int (*set2_fn)(void *, const unsigned *, size_t, const double *);
typedef int (*get2_fn)(void *, const unsigned *, size_t, double *);
typedef int (*step2_fn)(void *, double, double, int);
typedef int (*set3_fn)(void *, const unsigned *, size_t, const double *, size_t);
typedef int (*get3_fn)(void *, const unsigned *, size_t, double *, size_t);
typedef int (*step3_fn)(void *, double, double, bool, bool *, bool *, bool *, double *);

typedef struct {
    int version;        /* 2 or 3 */
    int rate;           /* steps every `rate` macro steps */
    double h;           /* its communication step [s] */
    void *component;
    void *set, *step, *get;
    const unsigned *in_vrs;
    size_t n_in_vrs;
    double *ubuf;
    size_t n_in;
    const long *gather; /* n_in indices into V */
    const unsigned *out_vrs;
    size_t n_out_vrs;
    double *out;        /* into V */
    size_t n_out;
    double wall;        /* accumulated wall time of set + doStep + get [s] */
} cs_unit;

static double now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void gather(cs_unit *u, const double *V) {
    for (size_t k = 0; k < u->n_in; k++) u->ubuf[k] = V[u->gather[k]];
}

/* Returns 0, or (index of the failing unit + 1) * 4 + what (1 set, 2 doStep, 3 get); *status gets the FMI status. */
int cs_macro_step(cs_unit *units, int n_units, double *V, long n, double t, int jacobi, int *status) {
    if (jacobi)
        for (int i = 0; i < n_units; i++)
            if (n % units[i].rate == 0 && units[i].n_in) gather(&units[i], V);
    for (int i = 0; i < n_units; i++) {
        cs_unit *u = &units[i];
        if (n % u->rate) continue;
        double t0 = now();
        int s;
        if (u->n_in) {
            if (!jacobi) gather(u, V);
            s = u->version == 2 ? ((set2_fn)u->set)(u->component, u->in_vrs, u->n_in_vrs, u->ubuf)
                                : ((set3_fn)u->set)(u->component, u->in_vrs, u->n_in_vrs, u->ubuf, u->n_in);
            if (s > 1) return *status = s, (i + 1) * 4 + 1;
        }
        if (u->version == 2) {
            s = ((step2_fn)u->step)(u->component, t, u->h, 1);
        } else {
            bool event = false, terminate = false, early = false;
            double last = 0.0;
            s = ((step3_fn)u->step)(u->component, t, u->h, true, &event, &terminate, &early, &last);
        }
        if (s > 1) return *status = s, (i + 1) * 4 + 2;
        if (u->n_out) {
            s = u->version == 2 ? ((get2_fn)u->get)(u->component, u->out_vrs, u->n_out_vrs, u->out)
                                : ((get3_fn)u->get)(u->component, u->out_vrs, u->n_out_vrs, u->out, u->n_out);
            if (s > 1) return *status = s, (i + 1) * 4 + 3;
        }
        u->wall += now() - t0;
    }
    return 0;
}
