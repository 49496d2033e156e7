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
#define _XOPEN_SOURCE 700 /* sigaltstack, SA_ONSTACK */
#include <signal.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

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

/* Where the step loop is, for the master's doStep watchdog (read from another thread) and the crash
 * report: the unit being stepped (index into the array passed, -1 between macro steps) and its step. */
volatile int cs_current_unit = -1;
volatile long cs_current_step = -1;

static int macro_step(cs_unit *units, int n_units, double *V, int jacobi, cs_failure *failure, long n, double t) {
    if (jacobi)
        for (int i = 0; i < n_units; i++)
            if (n % units[i].rate == 0 && units[i].n_in) gather(&units[i], V);
    for (int i = 0; i < n_units; i++) {
        cs_unit *u = &units[i];
        if (n % u->rate) continue;
        cs_current_unit = i;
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

/* Macro step n (at time t) of every unit; returns CS_OK, or the phase that failed (and fills *failure). */
int cs_macro_step(cs_unit *units, int n_units, double *V, int jacobi, cs_failure *failure, long n, double t) {
    cs_current_step = n;
    int status = macro_step(units, n_units, V, jacobi, failure, n, t);
    cs_current_unit = -1;
    return status;
}

/*
 * The crash report. An FMU that segfaults or aborts kills the process it runs in; before it dies, this
 * handler overwrites the run folder's summary.json (through a descriptor the master opened at the start)
 * with a JSON object made of a head rendered in advance by Python, the signal and the component being
 * stepped, then re-raises the signal with the handler that was there before (so the exit status still
 * says which signal it was). Only async-signal-safe calls: ftruncate, pwrite, fsync, sigaction, raise.
 */
static const int crash_signals[] = {SIGSEGV, SIGBUS, SIGFPE, SIGILL, SIGABRT};
#define N_CRASH_SIGNALS (int)(sizeof crash_signals / sizeof crash_signals[0])
static struct sigaction crash_previous[N_CRASH_SIGNALS];
static int crash_fd = -1;
static char *crash_head = NULL;      /* '{"system": ..., "status": "crashed", ...' without the closing brace */
static char **crash_names = NULL;    /* JSON string literals (quoted, escaped) of the units' names, in order */
static int crash_n_names = 0;
static volatile sig_atomic_t crash_armed = 0;

static size_t append(char *buf, size_t at, size_t cap, const char *text) {
    while (*text && at + 1 < cap) buf[at++] = *text++;
    buf[at] = 0;
    return at;
}

static size_t append_long(char *buf, size_t at, size_t cap, long v) {
    char digits[24];
    int k = 0;
    unsigned long u = v < 0 ? (unsigned long)(-(v + 1)) + 1 : (unsigned long)v;
    do { digits[k++] = (char)('0' + u % 10); u /= 10; } while (u && k < 23);
    if (v < 0) at = append(buf, at, cap, "-");
    while (k && at + 1 < cap) buf[at++] = digits[--k];
    buf[at] = 0;
    return at;
}

static const char *signal_name(int sig) {
    switch (sig) {
    case SIGSEGV: return "SIGSEGV";
    case SIGBUS: return "SIGBUS";
    case SIGFPE: return "SIGFPE";
    case SIGILL: return "SIGILL";
    case SIGABRT: return "SIGABRT";
    default: return "?";
    }
}

static void crash_handler(int sig) {
    static char buf[65536];
    if (crash_armed) {
        crash_armed = 0;
        int unit = cs_current_unit;
        long step = cs_current_step;
        const char *name = (unit >= 0 && unit < crash_n_names) ? crash_names[unit] : "null";
        size_t at = append(buf, 0, sizeof buf, crash_head);
        at = append(buf, at, sizeof buf, ", \"signal\": ");
        at = append_long(buf, at, sizeof buf, sig);
        at = append(buf, at, sizeof buf, ", \"signal_name\": \"");
        at = append(buf, at, sizeof buf, signal_name(sig));
        at = append(buf, at, sizeof buf, "\", \"crashed_step\": ");
        at = append_long(buf, at, sizeof buf, step);
        at = append(buf, at, sizeof buf, ", \"error\": {\"message\": \"the process was killed by ");
        at = append(buf, at, sizeof buf, signal_name(sig));
        at = append(buf, at, sizeof buf, unit >= 0 ? " in a component's set/doStep/get\", \"component\": "
                                                  : " outside the step loop\", \"component\": ");
        at = append(buf, at, sizeof buf, name);
        at = append(buf, at, sizeof buf, "}}\n");
        if (ftruncate(crash_fd, 0) == 0) {
            size_t done = 0;
            while (done < at) {
                ssize_t w = pwrite(crash_fd, buf + done, at - done, (off_t)done);
                if (w <= 0) break;
                done += (size_t)w;
            }
            fsync(crash_fd);
        }
        /* and one line on stderr, since the process is about to die without a word */
        at = append(buf, 0, sizeof buf, "cosot: killed by ");
        at = append(buf, at, sizeof buf, signal_name(sig));
        at = append(buf, at, sizeof buf, unit >= 0 ? " in component " : " outside the step loop");
        if (unit >= 0) at = append(buf, at, sizeof buf, name);
        at = append(buf, at, sizeof buf, "; summary.json says so and the traces hold every block flushed before\n");
        if (write(2, buf, at) < 0) { /* nothing more can be done */ }
    }
    for (int k = 0; k < N_CRASH_SIGNALS; k++)
        if (crash_signals[k] == sig) sigaction(sig, &crash_previous[k], NULL);
    raise(sig);
}

static void crash_free(void) {
    free(crash_head);
    crash_head = NULL;
    for (int k = 0; k < crash_n_names; k++) free(crash_names[k]);
    free(crash_names);
    crash_names = NULL;
    crash_n_names = 0;
}

/* Arm the crash report: fd of summary.json, the head, n JSON-quoted names. Returns 0, or -1. */
int cs_crash_arm(int fd, const char *head, const char *const *names, int n) {
    if (crash_armed) return -1;
    crash_free();
    crash_head = strdup(head);
    crash_names = calloc((size_t)(n > 0 ? n : 1), sizeof *crash_names);
    if (!crash_head || !crash_names) { crash_free(); return -1; }
    for (int k = 0; k < n; k++) {
        crash_names[k] = strdup(names[k]);
        if (!crash_names[k]) { crash_n_names = k; crash_free(); return -1; }
    }
    crash_n_names = n;
    crash_fd = fd;
    cs_current_unit = -1;
    cs_current_step = -1;
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = crash_handler;
    sa.sa_flags = SA_ONSTACK;
    sigemptyset(&sa.sa_mask);
    for (int k = 0; k < N_CRASH_SIGNALS; k++) sigaction(crash_signals[k], &sa, &crash_previous[k]);
    crash_armed = 1;
    return 0;
}

/* Disarm: the previous handlers back. */
void cs_crash_disarm(void) {
    if (!crash_armed) return;
    crash_armed = 0;
    for (int k = 0; k < N_CRASH_SIGNALS; k++) sigaction(crash_signals[k], &crash_previous[k], NULL);
    crash_free();
}

/* An alternate signal stack for the calling thread, so that a stack overflow still gets its report. */
int cs_crash_altstack(void) {
    static __thread char *stack = NULL;
    if (stack) return 0;
    stack = malloc(1 << 16);
    if (!stack) return -1;
    stack_t ss;
    ss.ss_sp = stack;
    ss.ss_size = 1 << 16;
    ss.ss_flags = 0;
    return sigaltstack(&ss, NULL);
}
