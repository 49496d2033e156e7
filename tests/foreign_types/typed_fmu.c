/*
 * A co-simulation FMU with a variable of every FMI type, for tests/test_foreign_types.py: compiled as FMI 2.0
 * (-DFMI_VERSION=2) or FMI 3.0 (-DFMI_VERSION=3) around the variable table the test writes into vars.h (with
 * the modelDescription.xml that goes with it).
 *
 * Variables come in triples -- an input, a parameter and an output of one type and size -- and each output is
 * f(input, parameter): the sum for numbers (integers wrap at their width), the exclusive or for Booleans, the
 * parameter then the input for Strings and Binaries, the larger of the two for an Enumeration. VAR_N counts
 * the steps taken and VAR_ODD says whether that count is odd; VAR_SLEN is the length of the String output
 * STR_OUT, VAR_BLEN and VAR_BSUM the length and the byte sum of the Binary output BIN_OUT (-1: none).
 * Outputs are computed when the instance is made (from the start values), at every Get in initialization mode,
 * at exitInitializationMode and at the end of every doStep, from the values set.
 * Setting an output, a value reference the table does not have, or one of another type is an error, logged
 * with the variable's name.
 */
#include <stdarg.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

enum { K_F64, K_F32, K_I8, K_U8, K_I16, K_U16, K_I32, K_U32, K_I64, K_U64, K_BOOL, K_STR, K_BIN, K_ENUM };
enum { C_INDEPENDENT, C_INPUT, C_PARAMETER, C_OUTPUT };

typedef struct {
    const char *name;
    unsigned vr;     /* FMI 3.0: the variable's; FMI 2.0: its first scalar's (vr + k for element k) */
    int kind;
    int causality;
    int size;
    const char *start; /* space-separated start values (NULL: none) */
} var_def;

#include "vars.h" /* VARS[], N_VARS, FIRST_TRIPLE, N_TRIPLES, VAR_N, VAR_ODD, the lengths', MODEL_TOKEN */

typedef struct {
    double f;
    int64_t i;
    uint64_t u;
    bool b;
    char *s;
    unsigned char *bin;
    size_t len;
} value;

typedef struct {
    value *v[N_VARS];
    char *name;
    void *env;
#if FMI_VERSION == 2
    void (*logger)(void *, const char *, int, const char *, const char *, ...);
#else
    void (*logger)(void *, int, const char *, const char *);
#endif
    double time;
    bool initializing; /* in initialization mode: a Get computes the outputs from the values set */
} instance;

static void say(instance *m, int status, const char *fmt, ...) {
    char text[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    if (!m->logger) return;
#if FMI_VERSION == 2
    m->logger(m->env, m->name, status, "logStatusError", "%s", text);
#else
    m->logger(m->env, status, "logStatusError", text);
#endif
}

static int is_unsigned(int kind) { return kind == K_U8 || kind == K_U16 || kind == K_U32 || kind == K_U64; }

static void set_string(value *x, const char *s) {
    free(x->s);
    x->s = strdup(s ? s : "");
}

static void set_binary(value *x, const unsigned char *data, size_t len) {
    free(x->bin);
    x->bin = malloc(len ? len : 1);
    if (len) memcpy(x->bin, data, len);
    x->len = len;
}

static int hexval(char c) {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    return c >= 'A' && c <= 'F' ? c - 'A' + 10 : 0;
}

static void starts(instance *m) {
    for (int j = 0; j < N_VARS; j++) {
        const var_def *d = &VARS[j];
        const char *p = d->start;
        for (int k = 0; k < d->size; k++) {
            value *x = &m->v[j][k];
            if (d->kind == K_STR) {
                set_string(x, p);
                continue;
            }
            if (d->kind == K_BIN) {
                size_t n = p ? strlen(p) / 2 : 0;
                unsigned char buf[256];
                for (size_t q = 0; q < n && q < sizeof buf; q++)
                    buf[q] = (unsigned char)(hexval(p[2 * q]) * 16 + hexval(p[2 * q + 1]));
                set_binary(x, buf, n < sizeof buf ? n : sizeof buf);
                continue;
            }
            if (!p || !*p) continue;
            while (*p == ' ') p++;
            char *end = NULL;
            if (d->kind == K_F64 || d->kind == K_F32) x->f = strtod(p, &end);
            else if (d->kind == K_BOOL) {
                x->b = strncmp(p, "true", 4) == 0 || *p == '1';
                end = (char *)p;
                while (*end && *end != ' ') end++;
            } else if (is_unsigned(d->kind)) x->u = strtoull(p, &end, 10);
            else x->i = strtoll(p, &end, 10);
            p = end;
        }
    }
}

static int64_t wrap_signed(int kind, int64_t a, int64_t b) {
    uint64_t s = (uint64_t)a + (uint64_t)b;
    switch (kind) {
    case K_I8: return (int8_t)(uint8_t)s;
    case K_I16: return (int16_t)(uint16_t)s;
    case K_I32: return (int32_t)(uint32_t)s;
    default: return (int64_t)s;
    }
}

static uint64_t wrap_unsigned(int kind, uint64_t a, uint64_t b) {
    uint64_t s = a + b;
    switch (kind) {
    case K_U8: return (uint8_t)s;
    case K_U16: return (uint16_t)s;
    case K_U32: return (uint32_t)s;
    default: return s;
    }
}

static void set_count(instance *m, int j, uint64_t count) {
    if (j < 0) return;
    if (is_unsigned(VARS[j].kind)) m->v[j][0].u = count;
    else m->v[j][0].i = (int64_t)count;
}

static void outputs(instance *m, int steps) {
    for (int t = 0; t < N_TRIPLES; t++) {
        int j = FIRST_TRIPLE + 3 * t;
        const var_def *d = &VARS[j];
        for (int k = 0; k < d->size; k++) {
            value *in = &m->v[j][k], *p = &m->v[j + 1][k], *out = &m->v[j + 2][k];
            switch (d->kind) {
            case K_F64: out->f = in->f + p->f; break;
            case K_F32: out->f = (double)((float)in->f + (float)p->f); break;
            case K_BOOL: out->b = in->b != p->b; break;
            case K_ENUM: out->i = in->i > p->i ? in->i : p->i; break;
            case K_STR: {
                size_t a = strlen(p->s), b = strlen(in->s);
                char *s = malloc(a + b + 1);
                memcpy(s, p->s, a);
                memcpy(s + a, in->s, b + 1);
                free(out->s);
                out->s = s;
                break;
            }
            case K_BIN: {
                unsigned char *s = malloc(p->len + in->len + 1);
                if (p->len) memcpy(s, p->bin, p->len);
                if (in->len) memcpy(s + p->len, in->bin, in->len);
                free(out->bin);
                out->bin = s;
                out->len = p->len + in->len;
                break;
            }
            default:
                if (is_unsigned(d->kind)) out->u = wrap_unsigned(d->kind, in->u, p->u);
                else out->i = wrap_signed(d->kind, in->i, p->i);
            }
        }
    }
    if (steps >= 0) {
        value *n = &m->v[VAR_N][0];
        if (is_unsigned(VARS[VAR_N].kind)) n->u = (uint64_t)steps;
        else n->i = steps;
        m->v[VAR_ODD][0].b = steps % 2 == 1;
    }
    set_count(m, VAR_SLEN, STR_OUT < 0 ? 0 : strlen(m->v[STR_OUT][0].s));
    if (BIN_OUT >= 0) {
        const value *b = &m->v[BIN_OUT][0];
        uint64_t sum = 0;
        for (size_t q = 0; q < b->len; q++) sum += b->bin[q];
        set_count(m, VAR_BLEN, b->len);
        set_count(m, VAR_BSUM, sum);
    }
}

static int step_count(instance *m) {
    value *n = &m->v[VAR_N][0];
    return is_unsigned(VARS[VAR_N].kind) ? (int)n->u : (int)n->i;
}

static instance *make(const char *name) {
    instance *m = calloc(1, sizeof *m);
    m->name = strdup(name ? name : "");
    for (int j = 0; j < N_VARS; j++) m->v[j] = calloc((size_t)VARS[j].size, sizeof(value));
    starts(m);
    outputs(m, 0);
    return m;
}

static void release(instance *m) {
    for (int j = 0; j < N_VARS; j++) {
        for (int k = 0; k < VARS[j].size; k++) {
            free(m->v[j][k].s);
            free(m->v[j][k].bin);
        }
        free(m->v[j]);
    }
    free(m->name);
    free(m);
}

/* The variable and element of a value reference, or -1. */
static int find(unsigned vr, int *element) {
    for (int j = 0; j < N_VARS; j++) {
        unsigned span = FMI_VERSION == 2 ? (unsigned)VARS[j].size : 1u;
        if (vr >= VARS[j].vr && vr < VARS[j].vr + span) {
            *element = (int)(vr - VARS[j].vr);
            return j;
        }
    }
    return -1;
}

static int kind_matches(int var_kind, int fn_kind) {
#if FMI_VERSION == 2
    if (fn_kind == K_I32) return var_kind == K_I32 || var_kind == K_ENUM;
#else
    if (fn_kind == K_I64) return var_kind == K_I64 || var_kind == K_ENUM;
#endif
    return var_kind == fn_kind;
}

static const char *kind_name(int kind) {
    static const char *names[] = {"Float64", "Float32", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32",
                                  "Int64", "UInt64", "Boolean", "String", "Binary", "Enumeration"};
    return names[kind];
}

/*
 * Walk the value references of a Set or Get: for each value, the variable's value slot. Returns the number of
 * values, or -1 after logging what is wrong.
 */
typedef struct {
    int j;
    int k;
} slot;

static int walk(instance *m, const char *fn, int fn_kind, int setting, const unsigned *vrs, size_t nvr,
                slot *slots, size_t max) {
    size_t n = 0;
    for (size_t q = 0; q < nvr; q++) {
        int element = 0;
        int j = find(vrs[q], &element);
        if (j < 0) {
            say(m, 3, "%s: no variable has value reference %u", fn, vrs[q]);
            return -1;
        }
        if (!kind_matches(VARS[j].kind, fn_kind)) {
            say(m, 3, "%s: '%s' is of type %s", fn, VARS[j].name, kind_name(VARS[j].kind));
            return -1;
        }
        if (setting && (VARS[j].causality == C_OUTPUT || VARS[j].causality == C_INDEPENDENT)) {
            say(m, 3, "%s: '%s' is an output; it cannot be set", fn, VARS[j].name);
            return -1;
        }
        int first = FMI_VERSION == 2 ? element : 0, count = FMI_VERSION == 2 ? 1 : VARS[j].size;
        for (int k = first; k < first + count; k++) {
            if (n >= max) {
                say(m, 3, "%s: more values than given", fn);
                return -1;
            }
            slots[n].j = j;
            slots[n].k = k;
            n++;
        }
    }
    return (int)n;
}

#define MAX_VALUES 256

/* One Set and one Get per number type: the slot's f (floats), i (signed, Enumerations) or u (unsigned). */
#define NUMBER_ACCESS(NAME, CTYPE, KIND, FIELD)                                                        \
    static __attribute__((unused)) int set_##NAME(instance *m, const unsigned *vrs, size_t nvr,              \
                                                  const CTYPE *values, size_t nv) {                          \
        slot slots[MAX_VALUES];                                                                              \
        int n = walk(m, "Set" #NAME, KIND, 1, vrs, nvr, slots, MAX_VALUES);                                  \
        if (n < 0 || (nv != (size_t)-1 && (size_t)n != nv)) return 3;                                       \
        for (int q = 0; q < n; q++) m->v[slots[q].j][slots[q].k].FIELD = values[q];                        \
        return 0;                                                                                            \
    }                                                                                                        \
    static __attribute__((unused)) int get_##NAME(instance *m, const unsigned *vrs, size_t nvr, CTYPE *values, \
                                                  size_t nv) {                                               \
        slot slots[MAX_VALUES];                                                                              \
        if (m->initializing) outputs(m, -1);                                                                 \
        int n = walk(m, "Get" #NAME, KIND, 0, vrs, nvr, slots, MAX_VALUES);                                  \
        if (n < 0 || (nv != (size_t)-1 && (size_t)n != nv)) return 3;                                       \
        for (int q = 0; q < n; q++) values[q] = (CTYPE)m->v[slots[q].j][slots[q].k].FIELD;                 \
        return 0;                                                                                            \
    }

NUMBER_ACCESS(Float64, double, K_F64, f)
NUMBER_ACCESS(Float32, float, K_F32, f)
NUMBER_ACCESS(Int8, int8_t, K_I8, i)
NUMBER_ACCESS(UInt8, uint8_t, K_U8, u)
NUMBER_ACCESS(Int16, int16_t, K_I16, i)
NUMBER_ACCESS(UInt16, uint16_t, K_U16, u)
NUMBER_ACCESS(Int32, int32_t, K_I32, i)
NUMBER_ACCESS(UInt32, uint32_t, K_U32, u)
NUMBER_ACCESS(Int64, int64_t, K_I64, i)
NUMBER_ACCESS(UInt64, uint64_t, K_U64, u)

static int set_bools(instance *m, const unsigned *vrs, size_t nvr, const void *values, size_t width, size_t nv) {
    slot slots[MAX_VALUES];
    int n = walk(m, "SetBoolean", K_BOOL, 1, vrs, nvr, slots, MAX_VALUES);
    if (n < 0 || (nv != (size_t)-1 && (size_t)n != nv)) return 3;
    for (int q = 0; q < n; q++)
        m->v[slots[q].j][slots[q].k].b = width == 1 ? ((const bool *)values)[q] : ((const int *)values)[q] != 0;
    return 0;
}

static int get_bools(instance *m, const unsigned *vrs, size_t nvr, void *values, size_t width, size_t nv) {
    slot slots[MAX_VALUES];
    if (m->initializing) outputs(m, -1);
    int n = walk(m, "GetBoolean", K_BOOL, 0, vrs, nvr, slots, MAX_VALUES);
    if (n < 0 || (nv != (size_t)-1 && (size_t)n != nv)) return 3;
    for (int q = 0; q < n; q++) {
        bool b = m->v[slots[q].j][slots[q].k].b;
        if (width == 1) ((bool *)values)[q] = b;
        else ((int *)values)[q] = b;
    }
    return 0;
}

static int set_strings(instance *m, const unsigned *vrs, size_t nvr, const char *const *values, size_t nv) {
    slot slots[MAX_VALUES];
    int n = walk(m, "SetString", K_STR, 1, vrs, nvr, slots, MAX_VALUES);
    if (n < 0 || (nv != (size_t)-1 && (size_t)n != nv)) return 3;
    for (int q = 0; q < n; q++) set_string(&m->v[slots[q].j][slots[q].k], values[q]);
    return 0;
}

static int get_strings(instance *m, const unsigned *vrs, size_t nvr, const char **values, size_t nv) {
    slot slots[MAX_VALUES];
    if (m->initializing) outputs(m, -1);
    int n = walk(m, "GetString", K_STR, 0, vrs, nvr, slots, MAX_VALUES);
    if (n < 0 || (nv != (size_t)-1 && (size_t)n != nv)) return 3;
    for (int q = 0; q < n; q++) values[q] = m->v[slots[q].j][slots[q].k].s;
    return 0;
}

static void enter_initialization(instance *m, double start) {
    m->time = start;
    m->initializing = true;
}

static void exit_initialization(instance *m) {
    m->initializing = false;
    outputs(m, step_count(m));
}

static void do_step(instance *m, double t, double h) {
    m->time = t + h;
    outputs(m, step_count(m) + 1);
}

static void reset(instance *m) {
    starts(m);
    outputs(m, 0);
    m->time = 0.0;
    m->initializing = false;
}

#define EXPORT __attribute__((visibility("default")))

#if FMI_VERSION == 2
/* ------------------------------------------------------------------ FMI 2.0 */
typedef struct {
    void (*logger)(void *, const char *, int, const char *, const char *, ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(void *, int);
    void *componentEnvironment;
} callbacks2;

EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }
EXPORT int fmi2SetDebugLogging(void *c, int on, size_t n, const char *const cats[]) {
    (void)c, (void)on, (void)n, (void)cats;
    return 0;
}
EXPORT void *fmi2Instantiate(const char *name, int type, const char *guid, const char *resources,
                             const callbacks2 *functions, int visible, int loggingOn) {
    (void)type, (void)resources, (void)visible, (void)loggingOn;
    if (strcmp(guid, MODEL_TOKEN) != 0) return NULL;
    instance *m = make(name);
    m->logger = functions->logger;
    m->env = functions->componentEnvironment;
    return m;
}
EXPORT void fmi2FreeInstance(void *c) { if (c) release(c); }
EXPORT int fmi2SetupExperiment(void *c, int tolDefined, double tol, double start, int stopDefined, double stop) {
    (void)tolDefined, (void)tol, (void)stopDefined, (void)stop;
    ((instance *)c)->time = start;
    return 0;
}
EXPORT int fmi2EnterInitializationMode(void *c) { enter_initialization(c, ((instance *)c)->time); return 0; }
EXPORT int fmi2ExitInitializationMode(void *c) { exit_initialization(c); return 0; }
EXPORT int fmi2Terminate(void *c) { (void)c; return 0; }
EXPORT int fmi2Reset(void *c) { reset(c); return 0; }
EXPORT int fmi2SetReal(void *c, const unsigned *vr, size_t n, const double *v) {
    return set_Float64(c, vr, n, v, (size_t)-1);
}
EXPORT int fmi2GetReal(void *c, const unsigned *vr, size_t n, double *v) {
    return get_Float64(c, vr, n, v, (size_t)-1);
}
EXPORT int fmi2SetInteger(void *c, const unsigned *vr, size_t n, const int *v) {
    return set_Int32(c, vr, n, v, (size_t)-1);
}
EXPORT int fmi2GetInteger(void *c, const unsigned *vr, size_t n, int *v) { return get_Int32(c, vr, n, v, (size_t)-1); }
EXPORT int fmi2SetBoolean(void *c, const unsigned *vr, size_t n, const int *v) {
    return set_bools(c, vr, n, v, sizeof(int), (size_t)-1);
}
EXPORT int fmi2GetBoolean(void *c, const unsigned *vr, size_t n, int *v) {
    return get_bools(c, vr, n, v, sizeof(int), (size_t)-1);
}
EXPORT int fmi2SetString(void *c, const unsigned *vr, size_t n, const char *const *v) {
    return set_strings(c, vr, n, v, (size_t)-1);
}
EXPORT int fmi2GetString(void *c, const unsigned *vr, size_t n, const char **v) {
    return get_strings(c, vr, n, v, (size_t)-1);
}
EXPORT int fmi2DoStep(void *c, double t, double h, int noSetPrior) {
    (void)noSetPrior;
    do_step(c, t, h);
    return 0;
}
/* what this FMU does not do (its modelDescription.xml says so): Error */
#define UNSUPPORTED(NAME) EXPORT int NAME(void) { return 3; }
UNSUPPORTED(fmi2CancelStep) UNSUPPORTED(fmi2GetStatus) UNSUPPORTED(fmi2GetRealStatus)
UNSUPPORTED(fmi2GetIntegerStatus) UNSUPPORTED(fmi2GetBooleanStatus) UNSUPPORTED(fmi2GetStringStatus)
UNSUPPORTED(fmi2GetFMUstate) UNSUPPORTED(fmi2SetFMUstate) UNSUPPORTED(fmi2FreeFMUstate)
UNSUPPORTED(fmi2SerializedFMUstateSize) UNSUPPORTED(fmi2SerializeFMUstate) UNSUPPORTED(fmi2DeSerializeFMUstate)
UNSUPPORTED(fmi2GetDirectionalDerivative) UNSUPPORTED(fmi2SetRealInputDerivatives)
UNSUPPORTED(fmi2GetRealOutputDerivatives)

#else
/* ------------------------------------------------------------------ FMI 3.0 */
EXPORT const char *fmi3GetVersion(void) { return "3.0"; }
EXPORT int fmi3SetDebugLogging(void *c, bool on, size_t n, const char *const cats[]) {
    (void)c, (void)on, (void)n, (void)cats;
    return 0;
}
EXPORT void *fmi3InstantiateCoSimulation(const char *name, const char *token, const char *resources, bool visible,
                                         bool loggingOn, bool eventModeUsed, bool earlyReturnAllowed,
                                         const unsigned *required, size_t nRequired, void *env,
                                         void (*logMessage)(void *, int, const char *, const char *),
                                         void *intermediateUpdate) {
    (void)resources, (void)visible, (void)loggingOn, (void)eventModeUsed, (void)earlyReturnAllowed;
    (void)required, (void)nRequired, (void)intermediateUpdate;
    if (strcmp(token, MODEL_TOKEN) != 0) return NULL;
    instance *m = make(name);
    m->logger = logMessage;
    m->env = env;
    return m;
}
EXPORT void fmi3FreeInstance(void *c) { if (c) release(c); }
EXPORT int fmi3EnterInitializationMode(void *c, bool tolDefined, double tol, double start, bool stopDefined,
                                       double stop) {
    (void)tolDefined, (void)tol, (void)stopDefined, (void)stop;
    enter_initialization(c, start);
    return 0;
}
EXPORT int fmi3ExitInitializationMode(void *c) { exit_initialization(c); return 0; }
EXPORT int fmi3EnterEventMode(void *c) { (void)c; return 0; }
EXPORT int fmi3EnterStepMode(void *c) { (void)c; return 0; }
EXPORT int fmi3Terminate(void *c) { (void)c; return 0; }
EXPORT int fmi3Reset(void *c) { reset(c); return 0; }

#define FMI3_NUMBERS(NAME, CTYPE)                                                                                 \
    EXPORT int fmi3Set##NAME(void *c, const unsigned *vr, size_t n, const CTYPE *v, size_t nv) {              \
        return set_##NAME(c, vr, n, v, nv);                                                                       \
    }                                                                                                             \
    EXPORT int fmi3Get##NAME(void *c, const unsigned *vr, size_t n, CTYPE *v, size_t nv) {                    \
        return get_##NAME(c, vr, n, v, nv);                                                                       \
    }
FMI3_NUMBERS(Float64, double)
FMI3_NUMBERS(Float32, float)
FMI3_NUMBERS(Int8, int8_t)
FMI3_NUMBERS(UInt8, uint8_t)
FMI3_NUMBERS(Int16, int16_t)
FMI3_NUMBERS(UInt16, uint16_t)
FMI3_NUMBERS(Int32, int32_t)
FMI3_NUMBERS(UInt32, uint32_t)
FMI3_NUMBERS(Int64, int64_t)
FMI3_NUMBERS(UInt64, uint64_t)
EXPORT int fmi3SetBoolean(void *c, const unsigned *vr, size_t n, const bool *v, size_t nv) {
    return set_bools(c, vr, n, v, 1, nv);
}
EXPORT int fmi3GetBoolean(void *c, const unsigned *vr, size_t n, bool *v, size_t nv) {
    return get_bools(c, vr, n, v, 1, nv);
}
EXPORT int fmi3SetString(void *c, const unsigned *vr, size_t n, const char *const *v, size_t nv) {
    return set_strings(c, vr, n, v, nv);
}
EXPORT int fmi3GetString(void *c, const unsigned *vr, size_t n, const char **v, size_t nv) {
    return get_strings(c, vr, n, v, nv);
}
EXPORT int fmi3SetBinary(void *c, const unsigned *vr, size_t n, const size_t *sizes, const unsigned char *const *v,
                         size_t nv) {
    instance *m = c;
    slot slots[MAX_VALUES];
    int count = walk(m, "SetBinary", K_BIN, 1, vr, n, slots, MAX_VALUES);
    if (count < 0 || (size_t)count != nv) return 3;
    for (int q = 0; q < count; q++) set_binary(&m->v[slots[q].j][slots[q].k], v[q], sizes[q]);
    return 0;
}
EXPORT int fmi3GetBinary(void *c, const unsigned *vr, size_t n, size_t *sizes, const unsigned char **v, size_t nv) {
    instance *m = c;
    slot slots[MAX_VALUES];
    int count = walk(m, "GetBinary", K_BIN, 0, vr, n, slots, MAX_VALUES);
    if (count < 0 || (size_t)count != nv) return 3;
    for (int q = 0; q < count; q++) {
        v[q] = m->v[slots[q].j][slots[q].k].bin;
        sizes[q] = m->v[slots[q].j][slots[q].k].len;
    }
    return 0;
}
EXPORT int fmi3DoStep(void *c, double t, double h, bool noSetPrior, bool *eventNeeded, bool *terminate,
                      bool *earlyReturn, double *lastTime) {
    (void)noSetPrior;
    do_step(c, t, h);
    *eventNeeded = false;
    *terminate = false;
    *earlyReturn = false;
    *lastTime = t + h;
    return 0;
}
/* what this FMU does not do (its modelDescription.xml says so): Error */
#define UNSUPPORTED(NAME) EXPORT int NAME(void) { return 3; }
UNSUPPORTED(fmi3InstantiateModelExchange) UNSUPPORTED(fmi3InstantiateScheduledExecution)
UNSUPPORTED(fmi3EnterConfigurationMode) UNSUPPORTED(fmi3ExitConfigurationMode) UNSUPPORTED(fmi3GetClock)
UNSUPPORTED(fmi3SetClock) UNSUPPORTED(fmi3GetNumberOfVariableDependencies) UNSUPPORTED(fmi3GetVariableDependencies)
UNSUPPORTED(fmi3GetFMUState) UNSUPPORTED(fmi3SetFMUState) UNSUPPORTED(fmi3FreeFMUState)
UNSUPPORTED(fmi3SerializedFMUStateSize) UNSUPPORTED(fmi3SerializeFMUState) UNSUPPORTED(fmi3DeserializeFMUState)
UNSUPPORTED(fmi3GetDirectionalDerivative) UNSUPPORTED(fmi3GetAdjointDerivative) UNSUPPORTED(fmi3GetIntervalDecimal)
UNSUPPORTED(fmi3GetIntervalFraction) UNSUPPORTED(fmi3GetShiftDecimal) UNSUPPORTED(fmi3GetShiftFraction)
UNSUPPORTED(fmi3SetIntervalDecimal) UNSUPPORTED(fmi3SetIntervalFraction) UNSUPPORTED(fmi3SetShiftDecimal)
UNSUPPORTED(fmi3SetShiftFraction) UNSUPPORTED(fmi3EvaluateDiscreteStates) UNSUPPORTED(fmi3UpdateDiscreteStates)
UNSUPPORTED(fmi3EnterContinuousTimeMode) UNSUPPORTED(fmi3CompletedIntegratorStep) UNSUPPORTED(fmi3SetTime)
UNSUPPORTED(fmi3SetContinuousStates) UNSUPPORTED(fmi3GetContinuousStateDerivatives)
UNSUPPORTED(fmi3GetEventIndicators) UNSUPPORTED(fmi3GetContinuousStates)
UNSUPPORTED(fmi3GetNominalsOfContinuousStates) UNSUPPORTED(fmi3GetNumberOfEventIndicators)
UNSUPPORTED(fmi3GetNumberOfContinuousStates) UNSUPPORTED(fmi3GetOutputDerivatives)
UNSUPPORTED(fmi3ActivateModelPartition)
#endif
