/*
 * A tiny C importer for cosot's FMUs (any FMI 2.0/3.0 co-simulation binary):
 *   cycles N   instantiate, initialize, step, roll back, serialize, free -- N times
 *              (run under valgrind to prove the runtime leaks nothing)
 *   bench N    N doSteps of one instance, timed with a monotonic clock; prints
 *              ns per doStep and per (set inputs, doStep, get outputs), the inputs
 *              being set to the values they start with (read back from the FMU)
 *
 * usage: fmi_driver VERSION LIBRARY TOKEN RESOURCES MODE N STEP [in=VR,VR,...] [out=VR,VR,...]
 * In FMI 3.0 each VR names one scalar variable or a whole array; `in`/`out`
 * sizes are then given as VR:SIZE.
 */
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2Functions.h"
#include "fmi3Functions.h"

#define MAXV 4096

static unsigned in_vr[MAXV], out_vr[MAXV];
static size_t n_in, n_out, in_values, out_values;
static double in_buf[MAXV], out_buf[MAXV];

static void *sym(void *lib, const char *name) {
    void *p = dlsym(lib, name);
    if (!p) {
        fprintf(stderr, "fmi_driver: missing symbol %s\n", name);
        exit(2);
    }
    return p;
}

static void parse_refs(const char *arg, unsigned *vrs, size_t *n, size_t *values) {
    char *copy = strdup(arg), *save = NULL;
    for (char *tok = strtok_r(copy, ",", &save); tok; tok = strtok_r(NULL, ",", &save)) {
        char *colon = strchr(tok, ':');
        vrs[(*n)++] = (unsigned)strtoul(tok, NULL, 10);
        *values += colon ? strtoul(colon + 1, NULL, 10) : 1;
    }
    free(copy);
}

static double now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

#define CHECK(call)                                                                                                \
    do {                                                                                                           \
        int status_ = (int)(call);                                                                                 \
        if (status_ > 1) {                                                                                         \
            fprintf(stderr, "fmi_driver: %s returned %d\n", #call, status_);                                       \
            exit(1);                                                                                               \
        }                                                                                                          \
    } while (0)

/* ---------------------------------------------------------------- FMI 2.0 */

static void logger2(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                 fmi2String message, ...) {
    (void)env, (void)category;
    if (status < fmi2Warning) return;
    va_list args;
    va_start(args, message);
    fprintf(stderr, "[%s] ", name);
    vfprintf(stderr, message, args);
    fputc('\n', stderr);
    va_end(args);
}

typedef struct {
    fmi2InstantiateTYPE *instantiate;
    fmi2FreeInstanceTYPE *free_instance;
    fmi2SetupExperimentTYPE *setup;
    fmi2EnterInitializationModeTYPE *enter;
    fmi2ExitInitializationModeTYPE *exit_;
    fmi2TerminateTYPE *terminate;
    fmi2SetRealTYPE *set;
    fmi2GetRealTYPE *get;
    fmi2DoStepTYPE *step;
    fmi2GetFMUstateTYPE *get_state;
    fmi2SetFMUstateTYPE *set_state;
    fmi2FreeFMUstateTYPE *free_state;
    fmi2SerializedFMUstateSizeTYPE *size;
    fmi2SerializeFMUstateTYPE *serialize;
    fmi2DeSerializeFMUstateTYPE *deserialize;
} api2;

static fmi2Component start2(const api2 *a, const char *token, const char *resources) {
    static const fmi2CallbackFunctions cb = {logger2, calloc, free, NULL, NULL};
    fmi2Component c = a->instantiate("driver", fmi2CoSimulation, token, resources, &cb, fmi2False, fmi2False);
    if (!c) exit(1);
    CHECK(a->setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
    CHECK(a->enter(c));
    CHECK(a->exit_(c));
    return c;
}

static int run2(void *lib, const char *token, const char *resources, const char *mode, long n, double h) {
    api2 a = {sym(lib, "fmi2Instantiate"), sym(lib, "fmi2FreeInstance"), sym(lib, "fmi2SetupExperiment"),
              sym(lib, "fmi2EnterInitializationMode"), sym(lib, "fmi2ExitInitializationMode"),
              sym(lib, "fmi2Terminate"), sym(lib, "fmi2SetReal"), sym(lib, "fmi2GetReal"), sym(lib, "fmi2DoStep"),
              sym(lib, "fmi2GetFMUstate"), sym(lib, "fmi2SetFMUstate"), sym(lib, "fmi2FreeFMUstate"),
              sym(lib, "fmi2SerializedFMUstateSize"), sym(lib, "fmi2SerializeFMUstate"),
              sym(lib, "fmi2DeSerializeFMUstate")};
    if (strcmp(mode, "cycles") == 0) {
        for (long i = 0; i < n; i++) {
            fmi2Component c = start2(&a, token, resources);
            for (size_t k = 0; k < n_in; k++) in_buf[k] = 0.5 * (double)(i % 7);
            CHECK(a.set(c, in_vr, n_in, in_buf));
            fmi2FMUstate s = NULL, s2 = NULL;
            CHECK(a.get_state(c, &s));
            CHECK(a.step(c, 0.0, h, fmi2True));
            CHECK(a.set_state(c, s));
            size_t size = 0;
            CHECK(a.size(c, s, &size));
            fmi2Byte *bytes = malloc(size);
            CHECK(a.serialize(c, s, bytes, size));
            CHECK(a.deserialize(c, bytes, size, &s2));
            free(bytes);
            CHECK(a.step(c, 0.0, h, fmi2True));
            CHECK(a.get(c, out_vr, n_out, out_buf));
            CHECK(a.free_state(c, &s));
            CHECK(a.free_state(c, &s2));
            CHECK(a.terminate(c));
            a.free_instance(c);
        }
        printf("cycles %ld ok\n", n);
        return 0;
    }
    fmi2Component c = start2(&a, token, resources);
    CHECK(a.get(c, in_vr, n_in, in_buf));
    double t = 0.0, t0 = now();
    for (long i = 0; i < n; i++, t += h) CHECK(a.step(c, t, h, fmi2True));
    double step_only = (now() - t0) / (double)n;
    t0 = now();
    for (long i = 0; i < n; i++, t += h) {
        CHECK(a.set(c, in_vr, n_in, in_buf));
        CHECK(a.step(c, t, h, fmi2True));
        CHECK(a.get(c, out_vr, n_out, out_buf));
    }
    double full = (now() - t0) / (double)n;
    printf("doStep_ns %.1f\nset_step_get_ns %.1f\n", step_only * 1e9, full * 1e9);
    a.free_instance(c);
    return 0;
}

/* ---------------------------------------------------------------- FMI 3.0 */

static void logger3(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message) {
    (void)env, (void)category;
    if (status >= fmi3Warning) fprintf(stderr, "[driver] %s\n", message);
}

typedef struct {
    fmi3InstantiateCoSimulationTYPE *instantiate;
    fmi3FreeInstanceTYPE *free_instance;
    fmi3EnterInitializationModeTYPE *enter;
    fmi3ExitInitializationModeTYPE *exit_;
    fmi3TerminateTYPE *terminate;
    fmi3SetFloat64TYPE *set;
    fmi3GetFloat64TYPE *get;
    fmi3DoStepTYPE *step;
    fmi3GetFMUStateTYPE *get_state;
    fmi3SetFMUStateTYPE *set_state;
    fmi3FreeFMUStateTYPE *free_state;
    fmi3SerializedFMUStateSizeTYPE *size;
    fmi3SerializeFMUStateTYPE *serialize;
    fmi3DeserializeFMUStateTYPE *deserialize;
} api3;

static fmi3Instance start3(const api3 *a, const char *token, const char *resources) {
    fmi3Instance c = a->instantiate("driver", token, resources, fmi3False, fmi3False, fmi3False, fmi3False, NULL, 0,
                                    NULL, logger3, NULL);
    if (!c) exit(1);
    CHECK(a->enter(c, fmi3False, 0.0, 0.0, fmi3False, 0.0));
    CHECK(a->exit_(c));
    return c;
}

static int run3(void *lib, const char *token, const char *resources, const char *mode, long n, double h) {
    api3 a = {sym(lib, "fmi3InstantiateCoSimulation"), sym(lib, "fmi3FreeInstance"),
              sym(lib, "fmi3EnterInitializationMode"), sym(lib, "fmi3ExitInitializationMode"),
              sym(lib, "fmi3Terminate"), sym(lib, "fmi3SetFloat64"), sym(lib, "fmi3GetFloat64"),
              sym(lib, "fmi3DoStep"), sym(lib, "fmi3GetFMUState"), sym(lib, "fmi3SetFMUState"),
              sym(lib, "fmi3FreeFMUState"), sym(lib, "fmi3SerializedFMUStateSize"),
              sym(lib, "fmi3SerializeFMUState"), sym(lib, "fmi3DeserializeFMUState")};
    fmi3Boolean event, terminate, early;
    fmi3Float64 last;
    if (strcmp(mode, "cycles") == 0) {
        for (long i = 0; i < n; i++) {
            fmi3Instance c = start3(&a, token, resources);
            for (size_t k = 0; k < in_values; k++) in_buf[k] = 0.5 * (double)(i % 7);
            CHECK(a.set(c, in_vr, n_in, in_buf, in_values));
            fmi3FMUState s = NULL, s2 = NULL;
            CHECK(a.get_state(c, &s));
            CHECK(a.step(c, 0.0, h, fmi3True, &event, &terminate, &early, &last));
            CHECK(a.set_state(c, s));
            size_t size = 0;
            CHECK(a.size(c, s, &size));
            fmi3Byte *bytes = malloc(size);
            CHECK(a.serialize(c, s, bytes, size));
            CHECK(a.deserialize(c, bytes, size, &s2));
            free(bytes);
            CHECK(a.step(c, 0.0, h, fmi3True, &event, &terminate, &early, &last));
            CHECK(a.get(c, out_vr, n_out, out_buf, out_values));
            CHECK(a.free_state(c, &s));
            CHECK(a.free_state(c, &s2));
            CHECK(a.terminate(c));
            a.free_instance(c);
        }
        printf("cycles %ld ok\n", n);
        return 0;
    }
    fmi3Instance c = start3(&a, token, resources);
    CHECK(a.get(c, in_vr, n_in, in_buf, in_values));
    double t = 0.0, t0 = now();
    for (long i = 0; i < n; i++, t += h) CHECK(a.step(c, t, h, fmi3True, &event, &terminate, &early, &last));
    double step_only = (now() - t0) / (double)n;
    t0 = now();
    for (long i = 0; i < n; i++, t += h) {
        CHECK(a.set(c, in_vr, n_in, in_buf, in_values));
        CHECK(a.step(c, t, h, fmi3True, &event, &terminate, &early, &last));
        CHECK(a.get(c, out_vr, n_out, out_buf, out_values));
    }
    double full = (now() - t0) / (double)n;
    printf("doStep_ns %.1f\nset_step_get_ns %.1f\n", step_only * 1e9, full * 1e9);
    a.free_instance(c);
    return 0;
}

int main(int argc, char **argv) {
    if (argc < 8) {
        fprintf(stderr, "usage: %s VERSION LIBRARY TOKEN RESOURCES cycles|bench N STEP [in=..] [out=..]\n", argv[0]);
        return 2;
    }
    for (int i = 8; i < argc; i++) {
        if (strncmp(argv[i], "in=", 3) == 0) parse_refs(argv[i] + 3, in_vr, &n_in, &in_values);
        else if (strncmp(argv[i], "out=", 4) == 0) parse_refs(argv[i] + 4, out_vr, &n_out, &out_values);
    }
    void *lib = dlopen(argv[2], RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "fmi_driver: %s\n", dlerror());
        return 2;
    }
    long n = strtol(argv[6], NULL, 10);
    double h = strtod(argv[7], NULL);
    int rc = argv[1][0] == '2' ? run2(lib, argv[3], argv[4], argv[5], n, h) : run3(lib, argv[3], argv[4], argv[5], n, h);
    dlclose(lib);
    return rc;
}
