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
#include <stdint.h>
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
typedef int (*val2_fn)(void *, const unsigned *, size_t, void *);
typedef int (*val3_fn)(void *, const unsigned *, size_t, void *, size_t);
typedef void (*cs_fn)(void); /* any function pointer (cast to its real type for the call) */

/*
 * A channel: the values of one kind other than Float64 that a unit sets before its doStep (connected inputs of
 * that kind) or reads after it (its outputs of that kind), through the binary's Set<Kind>/Get<Kind>, converted
 * between the slots of V and the FMU's own type in buf. A slot holds a Float32 value as a double and every
 * integer-like value (integers of any width, Booleans, Enumerations) as the 64-bit two's-complement pattern of
 * the integer (a UInt64 as its unsigned pattern), so every width travels exactly (orchestrator/values.py).
 */
typedef enum {
    CS_F32 = 1, CS_I8, CS_U8, CS_I16, CS_U16, CS_I32, CS_U32, CS_I64, CS_U64,
    CS_B8,              /* an FMI 3.0 fmi3Boolean (a C bool) */
    CS_B32              /* an FMI 2.0 fmi2Boolean (an int) */
} cs_kind;

typedef struct {
    int kind;           /* a cs_kind */
    int output;         /* 0: set from the input buffer before doStep; 1: read into V after it */
    cs_fn fn;           /* the binary's Set<Kind> (an input) or Get<Kind> (an output) */
    const unsigned *vrs;
    size_t n_vrs;
    size_t n;           /* values */
    double *slots;      /* its n slots: in the input buffer (an input) or in V (an output) */
    void *buf;          /* n values of the FMU's type */
} cs_chan;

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
    size_t n_in_f64;    /* the Float64 values set by `set`: the first n_in_f64 of ubuf (n_in: all of it) */
    size_t n_out_f64;   /* the Float64 values read by `get`: the first n_out_f64 of out */
    const cs_chan *chans; /* the other kinds: n_in_chans input channels, then the output ones */
    size_t n_in_chans;
    size_t n_chans;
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
        offsetof(cs_unit, n_in_f64), offsetof(cs_unit, n_out_f64), offsetof(cs_unit, chans),
        offsetof(cs_unit, n_in_chans), offsetof(cs_unit, n_chans),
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

size_t cs_chan_size(void) { return sizeof(cs_chan); }

static void gather(cs_unit *u, const double *V) {
    /* slot by slot, as bytes: an integer's pattern is never read as a double */
    for (size_t k = 0; k < u->n_in; k++) memcpy(&u->ubuf[k], &V[u->gather[k]], sizeof(double));
}

static int64_t slot_int(const double *slot) {
    int64_t v;
    memcpy(&v, slot, sizeof v);
    return v;
}

static void put_int(double *slot, int64_t v) { memcpy(slot, &v, sizeof v); }

#define TO_FMU(T, EXPR) { T *b = (T *)c->buf; for (size_t k = 0; k < c->n; k++) b[k] = (EXPR); } break
#define FROM_FMU(T, EXPR) { const T *b = (const T *)c->buf; for (size_t k = 0; k < c->n; k++) EXPR; } break

/* The channel's slots into its buffer, converted to the FMU's type. */
static void to_fmu(const cs_chan *c) {
    const double *s = c->slots;
    switch (c->kind) {
    case CS_F32: TO_FMU(float, (float)s[k]);
    case CS_I8: TO_FMU(int8_t, (int8_t)slot_int(&s[k]));
    case CS_U8: TO_FMU(uint8_t, (uint8_t)slot_int(&s[k]));
    case CS_I16: TO_FMU(int16_t, (int16_t)slot_int(&s[k]));
    case CS_U16: TO_FMU(uint16_t, (uint16_t)slot_int(&s[k]));
    case CS_I32: TO_FMU(int32_t, (int32_t)slot_int(&s[k]));
    case CS_U32: TO_FMU(uint32_t, (uint32_t)slot_int(&s[k]));
    case CS_I64: TO_FMU(int64_t, slot_int(&s[k]));
    case CS_U64: TO_FMU(uint64_t, (uint64_t)slot_int(&s[k]));
    case CS_B8: TO_FMU(bool, slot_int(&s[k]) != 0);
    case CS_B32: TO_FMU(int, slot_int(&s[k]) != 0);
    default: break;
    }
}

/* The channel's buffer, as the FMU wrote it, into its slots. */
static void from_fmu(const cs_chan *c) {
    double *s = c->slots;
    switch (c->kind) {
    case CS_F32: FROM_FMU(float, s[k] = (double)b[k]);
    case CS_I8: FROM_FMU(int8_t, put_int(&s[k], b[k]));
    case CS_U8: FROM_FMU(uint8_t, put_int(&s[k], b[k]));
    case CS_I16: FROM_FMU(int16_t, put_int(&s[k], b[k]));
    case CS_U16: FROM_FMU(uint16_t, put_int(&s[k], b[k]));
    case CS_I32: FROM_FMU(int32_t, put_int(&s[k], b[k]));
    case CS_U32: FROM_FMU(uint32_t, put_int(&s[k], b[k]));
    case CS_I64: FROM_FMU(int64_t, put_int(&s[k], b[k]));
    case CS_U64: FROM_FMU(uint64_t, memcpy(&s[k], &b[k], sizeof(double)));
    case CS_B8: FROM_FMU(bool, put_int(&s[k], b[k] ? 1 : 0));
    case CS_B32: FROM_FMU(int, put_int(&s[k], b[k] != 0));
    default: break;
    }
}

static int chan_call(const cs_unit *u, const cs_chan *c) {
    return u->version == 2 ? ((val2_fn)c->fn)(u->component, c->vrs, c->n_vrs, c->buf)
                           : ((val3_fn)c->fn)(u->component, c->vrs, c->n_vrs, c->buf, c->n);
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
            if (u->n_in_f64) {
                s = u->version == 2 ? ((set2_fn)u->set)(u->component, u->in_vrs, u->n_in_vrs, u->ubuf)
                                    : ((set3_fn)u->set)(u->component, u->in_vrs, u->n_in_vrs, u->ubuf, u->n_in_f64);
                if (s > 1) return fail(failure, i, CS_SET, s);
            }
            for (size_t c = 0; c < u->n_in_chans; c++) {
                to_fmu(&u->chans[c]);
                s = chan_call(u, &u->chans[c]);
                if (s > 1) return fail(failure, i, CS_SET, s);
            }
        }
        if (u->version == 2) {
            s = ((step2_fn)u->step)(u->component, t, u->h, 1);
        } else {
            bool event = false, terminate = false, early = false;
            double last = 0.0;
            s = ((step3_fn)u->step)(u->component, t, u->h, true, &event, &terminate, &early, &last);
        }
        if (s > 1) return fail(failure, i, CS_STEP, s);
        if (u->n_out_f64) {
            s = u->version == 2 ? ((get2_fn)u->get)(u->component, u->out_vrs, u->n_out_vrs, u->out)
                                : ((get3_fn)u->get)(u->component, u->out_vrs, u->n_out_vrs, u->out, u->n_out_f64);
            if (s > 1) return fail(failure, i, CS_GET, s);
        }
        for (size_t c = u->n_in_chans; c < u->n_chans; c++) {
            s = chan_call(u, &u->chans[c]);
            if (s > 1) return fail(failure, i, CS_GET, s);
            from_fmu(&u->chans[c]);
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
