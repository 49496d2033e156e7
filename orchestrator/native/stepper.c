/*
 * The master's macro step in C: for each component in order, gather its inputs
 * from the value vector V, set them, doStep, get its outputs into V. Python
 * calls cs_macro_step once per macro step (events, recording and errors stay
 * in Python); the loop over components costs a few nanoseconds instead of
 * microseconds of interpreter time. The FMI functions are called through the
 * pointers the FMU's binary exports, exactly as the Python loop would.
 *
 * cs_unit and cs_failure are mirrored by ctypes structures in __init__.py,
 * which compares their layouts with cs_unit_layout and cs_failure_size at load.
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
typedef void (*cs_fn)(void); /* any function pointer (cast to its real type for the call) */

typedef struct {
    int version;        /* 2 or 3 */
    int rate;           /* steps every `rate` macro steps */
    double h;           /* its communication step [s] */
    void *component;
    cs_fn set, step, get; /* the binary's Set/DoStep/Get (2: ...Real, 3: ...Float64) */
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

/* What failed: which unit (index into the array passed), in which phase, with which FMI status. */
typedef enum { CS_OK = 0, CS_SET = 1, CS_STEP = 2, CS_GET = 3 } cs_phase;

typedef struct {
    int unit;
    int phase;          /* a cs_phase */
    int status;         /* the FMI status returned (> 1) */
} cs_failure;

size_t cs_unit_size(void) { return sizeof(cs_unit); }

size_t cs_failure_size(void) { return sizeof(cs_failure); }

/* Writes the offset of each cs_unit field, in declaration order, into offsets[0..max); returns the count. */
size_t cs_unit_layout(size_t *offsets, size_t max) {
    const size_t all[] = {
        offsetof(cs_unit, version), offsetof(cs_unit, rate), offsetof(cs_unit, h), offsetof(cs_unit, component),
        offsetof(cs_unit, set), offsetof(cs_unit, step), offsetof(cs_unit, get),
        offsetof(cs_unit, in_vrs), offsetof(cs_unit, n_in_vrs), offsetof(cs_unit, ubuf), offsetof(cs_unit, n_in),
        offsetof(cs_unit, gather),
        offsetof(cs_unit, out_vrs), offsetof(cs_unit, n_out_vrs), offsetof(cs_unit, out), offsetof(cs_unit, n_out),
        offsetof(cs_unit, wall),
    };
    const size_t count = sizeof all / sizeof all[0];
    for (size_t k = 0; k < count && k < max; k++) offsets[k] = all[k];
    return count;
}

static double now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void gather(cs_unit *u, const double *V) {
    for (size_t k = 0; k < u->n_in; k++) u->ubuf[k] = V[u->gather[k]];
}

static int fail(cs_failure *failure, int unit, cs_phase phase, int status) {
    failure->unit = unit;
    failure->phase = (int)phase;
    failure->status = status;
    return (int)phase;
}

/* Macro step n (at time t) of every unit; returns CS_OK, or the phase that failed (and fills *failure). */
int cs_macro_step(cs_unit *units, int n_units, double *V, int jacobi, cs_failure *failure, long n, double t) {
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
            if (s > 1) return fail(failure, i, CS_SET, s);
        }
        if (u->version == 2) {
            s = ((step2_fn)u->step)(u->component, t, u->h, 1);
        } else {
            bool event = false, terminate = false, early = false;
            double last = 0.0;
            s = ((step3_fn)u->step)(u->component, t, u->h, true, &event, &terminate, &early, &last);
        }
        if (s > 1) return fail(failure, i, CS_STEP, s);
        if (u->n_out) {
            s = u->version == 2 ? ((get2_fn)u->get)(u->component, u->out_vrs, u->n_out_vrs, u->out)
                                : ((get3_fn)u->get)(u->component, u->out_vrs, u->n_out_vrs, u->out, u->n_out);
            if (s > 1) return fail(failure, i, CS_GET, s);
        }
        u->wall += now() - t0;
    }
    return CS_OK;
}
