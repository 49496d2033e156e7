/*
 * cosot runtime: the one co-simulation layer every cosot FMU shares.
 *
 * The FMI 2.0 and FMI 3.0 entry points (fmi2_api.c, fmi3_api.c) are thin
 * translations onto the version-agnostic core declared here (runtime.c): the
 * state machine, logging, value access with range and NaN checks, and FMU
 * state capture and serialization. A model is a const description generated
 * by the builder (model.c: variables, start values, instantiation token) plus
 * a kernel: a small table of hooks (create, init, step, output, ...) that the
 * core calls. Nothing here is global and mutable: every instance owns its
 * memory, so any number of instances can live in one process.
 */
#ifndef COSOT_RUNTIME_H
#define COSOT_RUNTIME_H

#include <stddef.h>
#include <stdint.h>

/* Status codes: numerically equal to fmi2Status and fmi3Status. */
typedef enum { CS_OK = 0, CS_WARNING = 1, CS_DISCARD = 2, CS_ERROR = 3, CS_FATAL = 4 } cs_status;

/* The states of the FMI co-simulation state machine, shared by both versions
 * (FMI 2.0 "slaveInitialized"/"stepComplete" is CS_STEP; CS_EVENT exists only
 * in FMI 3.0 with eventModeUsed). One bit each, so that a function states the
 * set of states it may be called in as a mask. */
typedef enum {
    CS_INSTANTIATED = 1 << 0,
    CS_INITIALIZATION = 1 << 1,
    CS_EVENT = 1 << 2,
    CS_STEP = 1 << 3,
    CS_TERMINATED = 1 << 4,
    CS_ERRORED = 1 << 5,
    CS_FATALED = 1 << 6
} cs_mode;

#define CS_ANY_ALIVE (CS_INSTANTIATED | CS_INITIALIZATION | CS_EVENT | CS_STEP | CS_TERMINATED | CS_ERRORED)

/* Which array a variable lives in. */
typedef enum { CS_INPUT = 0, CS_OUTPUT = 1, CS_PARAMETER = 2 } cs_kind;

typedef struct {
    const char *name;       /* port name without index, e.g. "wrench" */
    uint32_t vr;            /* FMI 3.0 value reference; FMI 2.0 uses vr .. vr+size-1 */
    cs_kind kind;
    int tunable;            /* parameters: may change in step mode */
    int offset;             /* first element in the kind's array */
    int size;               /* number of scalars */
    double min, max;        /* valid range of every element (-inf/inf for none) */
} cs_var;

struct cs_instance;

/* Hooks a kernel fills. Return 0 on success; on failure log through
 * cs_log() and return non-zero. Unused hooks may be NULL. */
typedef struct {
    /* allocate kernel memory (inst->kernel_mem); resources are in inst->resource_dir */
    int (*create)(struct cs_instance *inst);
    void (*destroy)(struct cs_instance *inst);
    /* internal state from the parameters and inputs: run in initialization mode before outputs are read
     * and at its exit, once per change of the values (the runtime tracks them, see init_dirty) */
    int (*init)(struct cs_instance *inst);
    /* advance the internal state from t over h [s] with inputs held */
    int (*step)(struct cs_instance *inst, double t, double h);
    /* outputs from state, inputs and parameters at time t */
    int (*output)(struct cs_instance *inst, double t);
    /* opaque state beyond inst->x (e.g. MuJoCo's), in doubles; 0 if none */
    size_t (*extra_state_size)(const struct cs_instance *inst);
    void (*save_extra)(const struct cs_instance *inst, double *dst);
    void (*load_extra)(struct cs_instance *inst, const double *src);
} cs_kernel;

typedef struct {
    const char *name;              /* model identifier */
    const char *token;             /* GUID / instantiation token */
    int nx, nu, ny, np;            /* sizes of state, inputs, outputs, parameters */
    const cs_var *vars;
    int nvars;
    uint32_t max_vr;               /* largest FMI 2.0 scalar value reference */
    const int32_t *vr2_var;        /* FMI 2.0: scalar vr -> variable index or -1 (max_vr+1 entries) */
    const int32_t *vr3_var;        /* FMI 3.0: vr -> variable index or -1 (max_vr+1 entries) */
    const double *u_start, *p_start;
    const cs_kernel *kernel;
    const void *kernel_data;       /* kernel-specific constant table (e.g. casadi functions) */
} cs_model;

typedef void (*cs_log_fn)(struct cs_instance *inst, cs_status status, const char *category, const char *message);

/* Every live instance starts with this magic; cs_free clears it and keeps the freed instance's memory out
 * of reuse for the next CS_QUARANTINE frees of the library, so a call on a freed instance (freeInstance
 * twice included) finds no magic and answers an error (nothing can be logged: the importer's callbacks
 * belong to the freed instance). Past that, the memory is released and such a call is undefined, as FMI
 * says. */
#define CS_INSTANCE_MAGIC 0x746f736fu
#define CS_QUARANTINE 256

/* The most sub-steps one doStep may take (a kernel's `substep` or the plant's `timestep`): a larger step
 * is refused with an error naming the parameter, instead of running for hours uninterruptibly. */
#define CS_MAX_SUBSTEPS 1000000.0

typedef struct cs_instance {
    uint32_t magic;                /* CS_INSTANCE_MAGIC while the instance lives */
    const cs_model *model;
    int fmi_version;               /* 2 or 3 */
    char *name;
    char *resource_dir;            /* plain path with trailing '/', or NULL */
    cs_mode mode;
    int logging_on;
    int event_mode_used;           /* FMI 3.0 */
    cs_log_fn log;                 /* version-specific forwarder to the importer */
    void *log_env;                 /* importer's environment / callbacks */
    const void *log_callback;      /* points into `callbacks` */
    void *callbacks[8];            /* the importer's callback struct, copied at instantiation */
    double t, t_start, t_stop;
    int stop_defined;
    int outputs_stale;             /* inputs or parameters changed since the outputs were computed */
    int init_dirty;                /* a value the kernel's init reads (a parameter or input) changed, or
                                      setup ran, since init last ran: init must run before the next Get
                                      in initialization mode or at ExitInitializationMode */
    double *x, *u, *p, *y;
    void *kernel_mem;
    char message[1024];            /* formatting buffer for log messages */
} cs_instance;

/* logging */
void cs_log(cs_instance *inst, cs_status status, const char *category, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;
#define CS_LOG_ERROR(inst, ...) cs_log((inst), CS_ERROR, "logStatusError", __VA_ARGS__)

const char *cs_mode_name(cs_mode mode);

/* life cycle */
/* `callbacks` (callbacks_size bytes, at most sizeof(cs_instance.callbacks)) is copied into the instance */
cs_instance *cs_instantiate(const cs_model *model, int fmi_version, const char *name, const char *token,
                            const char *resource_dir, int logging_on, cs_log_fn log, void *log_env,
                            const void *callbacks, size_t callbacks_size);
void cs_free(cs_instance *inst);

/* state-machine guard: CS_OK if inst->mode is in `allowed`, else logs and returns CS_ERROR */
cs_status cs_guard(cs_instance *inst, unsigned allowed, const char *function);

cs_status cs_setup(cs_instance *inst, double start, int stop_defined, double stop);
cs_status cs_enter_initialization(cs_instance *inst);
cs_status cs_exit_initialization(cs_instance *inst);
cs_status cs_terminate(cs_instance *inst);
cs_status cs_reset(cs_instance *inst);
cs_status cs_do_step(cs_instance *inst, double t, double h);

/* values: with `arrays` (FMI 3.0) a vr names a whole variable, else one scalar */
cs_status cs_get_float64(cs_instance *inst, const uint32_t *vr, size_t nvr, double *values, size_t nvalues,
                         int arrays);
cs_status cs_set_float64(cs_instance *inst, const uint32_t *vr, size_t nvr, const double *values,
                         size_t nvalues, int arrays);
/* for types the models do not have: an error unless nvr == 0 */
cs_status cs_no_variables_of_type(cs_instance *inst, size_t nvr, const char *function);
cs_status cs_unsupported(cs_instance *inst, const char *function, const char *why);

/* FMU state */
cs_status cs_get_state(cs_instance *inst, void **state);
cs_status cs_set_state(cs_instance *inst, const void *state);
cs_status cs_free_state(cs_instance *inst, void **state);
cs_status cs_serialized_size(cs_instance *inst, const void *state, size_t *size);
cs_status cs_serialize(cs_instance *inst, const void *state, unsigned char *bytes, size_t size);
cs_status cs_deserialize(cs_instance *inst, const unsigned char *bytes, size_t size, void **state);

/* The model the builder generated for this shared library. */
extern const cs_model COSOT_MODEL;

#endif
