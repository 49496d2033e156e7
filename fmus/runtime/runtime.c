/* The version-agnostic core of the cosot FMI runtime (see cosot_runtime.h). */
#include "cosot_runtime.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define SNAPSHOT_MAGIC 0x434f534fu /* "COSO" */

/* ---------------------------------------------------------------- logging */

void cs_log(cs_instance *inst, cs_status status, const char *category, const char *fmt, ...) {
    if (!inst || !inst->log) return;
    /* errors and warnings always reach the importer; the rest only with logging on */
    if (status < CS_WARNING && !inst->logging_on) return;
    va_list args;
    va_start(args, fmt);
    vsnprintf(inst->message, sizeof inst->message, fmt, args);
    va_end(args);
    inst->log(inst, status, category, inst->message);
}

const char *cs_mode_name(cs_mode mode) {
    switch (mode) {
    case CS_INSTANTIATED: return "Instantiated";
    case CS_INITIALIZATION: return "Initialization Mode";
    case CS_EVENT: return "Event Mode";
    case CS_STEP: return "Step Mode";
    case CS_TERMINATED: return "Terminated";
    case CS_ERRORED: return "Error";
    case CS_FATALED: return "Fatal";
    }
    return "unknown";
}

cs_status cs_guard(cs_instance *inst, unsigned allowed, const char *function) {
    if (!inst || inst->magic != CS_INSTANCE_MAGIC) return CS_ERROR; /* NULL, or freed: nobody to log to */
    if (inst->mode & allowed) return CS_OK;
    CS_LOG_ERROR(inst, "%s must not be called in state %s.", function, cs_mode_name(inst->mode));
    return CS_ERROR;
}

cs_status cs_unsupported(cs_instance *inst, const char *function, const char *why) {
    CS_LOG_ERROR(inst, "%s is not supported by %s: %s.", function, inst->model->name, why);
    return CS_ERROR;
}

cs_status cs_no_variables_of_type(cs_instance *inst, size_t nvr, const char *function) {
    if (nvr == 0) return CS_OK;
    CS_LOG_ERROR(inst, "%s: %s has no variables of this type (all its variables are Float64/Real).", function,
                 inst->model->name);
    return CS_ERROR;
}

/* ---------------------------------------------------------------- variables */

static double *kind_array(cs_instance *inst, cs_kind kind) {
    switch (kind) {
    case CS_INPUT: return inst->u;
    case CS_OUTPUT: return inst->y;
    case CS_PARAMETER: return inst->p;
    }
    return NULL;
}

/* "name" or "name[i]" (1-based), as the variable appears in modelDescription.xml */
static const char *element_name(cs_instance *inst, const cs_var *v, int element, char *buf, size_t n) {
    (void)inst;
    if (v->size == 1) snprintf(buf, n, "%s", v->name);
    else snprintf(buf, n, "%s[%d]", v->name, element + 1);
    return buf;
}

static const cs_var *find_output(const cs_model *m, int offset, int *element) {
    for (int i = 0; i < m->nvars; i++) {
        const cs_var *v = &m->vars[i];
        if (v->kind == CS_OUTPUT && offset >= v->offset && offset < v->offset + v->size) {
            *element = offset - v->offset;
            return v;
        }
    }
    return NULL;
}

/* Resolve one value reference. FMI 2.0: a scalar (element set); FMI 3.0 (arrays):
 * a whole variable (element = -1). vr 0 is the independent variable `time` in
 * FMI 3.0 and is reported through *is_time. */
static const cs_var *resolve(cs_instance *inst, uint32_t vr, int arrays, int *element, int *is_time,
                             const char *function) {
    const cs_model *m = inst->model;
    *is_time = 0;
    if (arrays && vr == 0) {
        *is_time = 1;
        return NULL;
    }
    int32_t index = vr <= m->max_vr ? (arrays ? m->vr3_var : m->vr2_var)[vr] : -1;
    if (index < 0) {
        CS_LOG_ERROR(inst, "%s: unknown value reference %u (%s has no such variable).", function, (unsigned)vr,
                     m->name);
        return NULL;
    }
    const cs_var *v = &m->vars[index];
    *element = arrays ? -1 : (int)(vr - v->vr);
    return v;
}

static cs_status refresh_outputs(cs_instance *inst);

cs_status cs_get_float64(cs_instance *inst, const uint32_t *vr, size_t nvr, double *values, size_t nvalues,
                         int arrays) {
    const char *fn = arrays ? "fmi3GetFloat64" : "fmi2GetReal";
    if (cs_guard(inst, CS_INITIALIZATION | CS_EVENT | CS_STEP | CS_TERMINATED | CS_ERRORED, fn)) return CS_ERROR;
    if (nvr == 0) return CS_OK;
    if (!vr || !values) {
        CS_LOG_ERROR(inst, "%s: the value reference or value array is NULL.", fn);
        return CS_ERROR;
    }
    if (inst->outputs_stale && inst->mode != CS_ERRORED && refresh_outputs(inst)) return CS_ERROR;
    size_t k = 0;
    for (size_t i = 0; i < nvr; i++) {
        int element, is_time;
        const cs_var *v = resolve(inst, vr[i], arrays, &element, &is_time, fn);
        if (is_time) {
            if (k + 1 > nvalues) goto too_few;
            values[k++] = inst->t;
            continue;
        }
        if (!v) return CS_ERROR;
        const double *src = kind_array(inst, v->kind) + v->offset;
        if (element >= 0) {
            if (k + 1 > nvalues) goto too_few;
            values[k++] = src[element];
        } else {
            if (k + (size_t)v->size > nvalues) goto too_few;
            memcpy(values + k, src, (size_t)v->size * sizeof(double));
            k += (size_t)v->size;
        }
    }
    if (k != nvalues) {
        CS_LOG_ERROR(inst, "%s: nValues is %zu but the value references name %zu values.", fn, nvalues, k);
        return CS_ERROR;
    }
    return CS_OK;
too_few:
    CS_LOG_ERROR(inst, "%s: nValues (%zu) is smaller than the size of the variables requested.", fn, nvalues);
    return CS_ERROR;
}

/* Check one value before anything is written, so a rejected call changes nothing. */
static cs_status check_value(cs_instance *inst, const cs_var *v, int element, double value, const char *fn) {
    char name[160];
    if (v->kind == CS_OUTPUT) {
        CS_LOG_ERROR(inst, "%s: '%s' is an output and cannot be set.", fn, element_name(inst, v, element, name, sizeof name));
        return CS_ERROR;
    }
    if (v->kind == CS_PARAMETER && !v->tunable && (inst->mode & (CS_EVENT | CS_STEP))) {
        CS_LOG_ERROR(inst, "%s: '%s' is a fixed parameter; set it before initialization ends (or reset the instance).",
                     fn, element_name(inst, v, element, name, sizeof name));
        return CS_ERROR;
    }
    if (!isfinite(value)) {
        CS_LOG_ERROR(inst, "%s: '%s' was set to %s; only finite values are accepted.", fn,
                     element_name(inst, v, element, name, sizeof name), isnan(value) ? "NaN" : "Inf");
        return CS_ERROR;
    }
    if (value < v->min || value > v->max) {
        CS_LOG_ERROR(inst, "%s: '%s' = %.17g is outside its valid range [%g, %g].", fn,
                     element_name(inst, v, element, name, sizeof name), value, v->min, v->max);
        return CS_ERROR;
    }
    return CS_OK;
}

cs_status cs_set_float64(cs_instance *inst, const uint32_t *vr, size_t nvr, const double *values,
                         size_t nvalues, int arrays) {
    const char *fn = arrays ? "fmi3SetFloat64" : "fmi2SetReal";
    if (cs_guard(inst, CS_INSTANTIATED | CS_INITIALIZATION | CS_EVENT | CS_STEP, fn)) return CS_ERROR;
    if (nvr == 0) return CS_OK;
    if (!vr || !values) {
        CS_LOG_ERROR(inst, "%s: the value reference or value array is NULL.", fn);
        return CS_ERROR;
    }
    /* pass 1: validate everything */
    size_t k = 0;
    for (size_t i = 0; i < nvr; i++) {
        int element, is_time;
        const cs_var *v = resolve(inst, vr[i], arrays, &element, &is_time, fn);
        if (is_time) {
            CS_LOG_ERROR(inst, "%s: 'time' is the independent variable and cannot be set.", fn);
            return CS_ERROR;
        }
        if (!v) return CS_ERROR;
        int n = element >= 0 ? 1 : v->size;
        if (k + (size_t)n > nvalues) {
            CS_LOG_ERROR(inst, "%s: nValues (%zu) is smaller than the size of the variables given.", fn, nvalues);
            return CS_ERROR;
        }
        for (int j = 0; j < n; j++)
            if (check_value(inst, v, element >= 0 ? element : j, values[k + (size_t)j], fn)) return CS_ERROR;
        k += (size_t)n;
    }
    if (k != nvalues) {
        CS_LOG_ERROR(inst, "%s: nValues is %zu but the value references name %zu values.", fn, nvalues, k);
        return CS_ERROR;
    }
    /* pass 2: write; a value that changes (bit for bit) before initialization ends makes the kernel's
     * init due again, so that repeated Gets in initialization mode with nothing changed do not redo it */
    k = 0;
    int changed = 0;
    for (size_t i = 0; i < nvr; i++) {
        int element, is_time;
        const cs_var *v = resolve(inst, vr[i], arrays, &element, &is_time, fn);
        double *dst = kind_array(inst, v->kind) + v->offset;
        size_t n = element >= 0 ? 1 : (size_t)v->size;
        if (element >= 0) dst += element;
        if (memcmp(dst, values + k, n * sizeof(double)) != 0) {
            changed = 1;
            memcpy(dst, values + k, n * sizeof(double));
        }
        k += n;
    }
    if (changed && (inst->mode & (CS_INSTANTIATED | CS_INITIALIZATION))) inst->init_dirty = 1;
    inst->outputs_stale = 1;
    return CS_OK;
}

/* ---------------------------------------------------------------- kernel calls */

static cs_status fail(cs_instance *inst, cs_status status) {
    if (status >= CS_ERROR) inst->mode = status == CS_FATAL ? CS_FATALED : CS_ERRORED;
    return status;
}

static cs_status check_finite(cs_instance *inst, const char *when) {
    const cs_model *m = inst->model;
    for (int i = 0; i < m->ny; i++) {
        if (!isfinite(inst->y[i])) {
            int element = 0;
            const cs_var *v = find_output(m, i, &element);
            char name[160];
            CS_LOG_ERROR(inst, "%s at t = %.9g s: output '%s' is not finite (%g).", when, inst->t,
                         v ? element_name(inst, v, element, name, sizeof name) : "?", inst->y[i]);
            return CS_ERROR;
        }
    }
    for (int i = 0; i < m->nx; i++) {
        if (!isfinite(inst->x[i])) {
            CS_LOG_ERROR(inst, "%s at t = %.9g s: internal state element %d is not finite (%g).", when, inst->t, i,
                         inst->x[i]);
            return CS_ERROR;
        }
    }
    return CS_OK;
}

static cs_status compute_outputs(cs_instance *inst, const char *when) {
    const cs_kernel *k = inst->model->kernel;
    if (k->output && k->output(inst, inst->t)) {
        CS_LOG_ERROR(inst, "%s at t = %.9g s: the kernel failed to compute the outputs.", when, inst->t);
        return CS_ERROR;
    }
    if (check_finite(inst, when)) return CS_ERROR;
    inst->outputs_stale = 0;
    return CS_OK;
}

/* The kernel's init, when a value it reads changed since it last ran (init_dirty). */
static int run_init_if_due(cs_instance *inst) {
    const cs_kernel *k = inst->model->kernel;
    if (!inst->init_dirty) return 0;
    if (k->init && k->init(inst)) return 1;
    inst->init_dirty = 0;
    cs_log(inst, CS_OK, "logEvents", "initialization: the %s kernel computed its initial state.", inst->model->name);
    return 0;
}

/* In initialization mode the internal state still follows the parameters and inputs: the kernel's init
 * runs again when one of them changed since it last ran (and only then: it may be expensive, e.g. the
 * plant's settling). */
static cs_status refresh_outputs(cs_instance *inst) {
    if (inst->mode == CS_INITIALIZATION && run_init_if_due(inst)) {
        CS_LOG_ERROR(inst, "initialization failed: the kernel could not compute the initial state.");
        return fail(inst, CS_ERROR);
    }
    if (compute_outputs(inst, inst->mode == CS_INITIALIZATION ? "initialization" : "output update"))
        return fail(inst, CS_ERROR);
    return CS_OK;
}

/* ---------------------------------------------------------------- life cycle */

static char *copy_string(const char *s) {
    size_t n = strlen(s) + 1;
    char *c = malloc(n);
    if (c) memcpy(c, s, n);
    return c;
}

static void load_start_values(cs_instance *inst) {
    const cs_model *m = inst->model;
    memset(inst->x, 0, sizeof(double) * (size_t)(m->nx + 1));
    memset(inst->y, 0, sizeof(double) * (size_t)(m->ny + 1));
    memcpy(inst->u, m->u_start, sizeof(double) * (size_t)m->nu);
    memcpy(inst->p, m->p_start, sizeof(double) * (size_t)m->np);
    inst->t = inst->t_start = 0.0;
    inst->t_stop = 0.0;
    inst->stop_defined = 0;
    inst->outputs_stale = 1;
    inst->init_dirty = 1;
    inst->mode = CS_INSTANTIATED;
}

cs_instance *cs_instantiate(const cs_model *model, int fmi_version, const char *name, const char *token,
                            const char *resource_dir, int logging_on, cs_log_fn log, void *log_env,
                            const void *callbacks, size_t callbacks_size) {
    cs_instance probe; /* lets us log through the importer before anything is allocated */
    memset(&probe, 0, sizeof probe);
    probe.model = model;
    probe.fmi_version = fmi_version;
    probe.name = (char *)(name ? name : "?");
    probe.log = log;
    probe.log_env = log_env;
    probe.log_callback = callbacks; /* the caller's copy, valid during this call */
    probe.logging_on = logging_on;
    if (!name || !name[0]) {
        CS_LOG_ERROR(&probe, "Instantiate: instanceName must be a non-empty string.");
        return NULL;
    }
    if (!token || strcmp(token, model->token) != 0) {
        CS_LOG_ERROR(&probe, "Instantiate: the %s '%s' does not match this binary's '%s' (modelDescription.xml and "
                             "binary come from different builds).",
                     fmi_version == 2 ? "GUID" : "instantiationToken", token ? token : "(null)", model->token);
        return NULL;
    }
    cs_instance *inst = calloc(1, sizeof *inst);
    if (!inst) return NULL;
    *inst = probe;
    inst->magic = CS_INSTANCE_MAGIC;
    if (callbacks_size > sizeof inst->callbacks) callbacks_size = sizeof inst->callbacks;
    if (callbacks) memcpy(inst->callbacks, callbacks, callbacks_size);
    inst->log_callback = inst->callbacks;
    inst->name = copy_string(name);
    inst->resource_dir = resource_dir ? copy_string(resource_dir) : NULL;
    inst->x = calloc((size_t)model->nx + 1, sizeof(double));
    inst->u = calloc((size_t)model->nu + 1, sizeof(double));
    inst->p = calloc((size_t)model->np + 1, sizeof(double));
    inst->y = calloc((size_t)model->ny + 1, sizeof(double));
    if (!inst->name || (resource_dir && !inst->resource_dir) || !inst->x || !inst->u || !inst->p || !inst->y) {
        CS_LOG_ERROR(&probe, "Instantiate: out of memory.");
        cs_free(inst);
        return NULL;
    }
    load_start_values(inst);
    if (model->kernel->create && model->kernel->create(inst)) {
        CS_LOG_ERROR(inst, "Instantiate: the %s kernel could not be created.", model->name);
        cs_free(inst);
        return NULL;
    }
    return inst;
}

/* Freed instances, kept out of reuse (see CS_INSTANCE_MAGIC): a ring of the last CS_QUARANTINE, each
 * released when a newer one takes its slot, and all when the library is unloaded. */
static cs_instance *quarantine[CS_QUARANTINE];
static unsigned quarantine_next;

static void quarantine_put(cs_instance *inst) {
    unsigned slot = __atomic_fetch_add(&quarantine_next, 1u, __ATOMIC_RELAXED) % CS_QUARANTINE;
    free(__atomic_exchange_n(&quarantine[slot], inst, __ATOMIC_ACQ_REL));
}

__attribute__((destructor)) static void quarantine_release(void) {
    for (unsigned i = 0; i < CS_QUARANTINE; i++) free(__atomic_exchange_n(&quarantine[i], NULL, __ATOMIC_ACQ_REL));
}

void cs_free(cs_instance *inst) {
    if (!inst || inst->magic != CS_INSTANCE_MAGIC) return; /* NULL, or freed already */
    inst->magic = 0;
    if (inst->model->kernel->destroy && inst->kernel_mem) inst->model->kernel->destroy(inst);
    free(inst->x);
    free(inst->u);
    free(inst->p);
    free(inst->y);
    free(inst->resource_dir);
    free(inst->name);
    inst->x = inst->u = inst->p = inst->y = NULL;
    inst->resource_dir = inst->name = NULL;
    inst->kernel_mem = NULL;
    inst->mode = 0;
    quarantine_put(inst);
}

cs_status cs_setup(cs_instance *inst, double start, int stop_defined, double stop) {
    if (!isfinite(start) || (stop_defined && (!isfinite(stop) || stop < start))) {
        CS_LOG_ERROR(inst, "setup: start time %g and stop time %g are not a valid interval.", start, stop);
        return CS_ERROR;
    }
    inst->t = inst->t_start = start;
    inst->stop_defined = stop_defined;
    inst->t_stop = stop;
    inst->init_dirty = 1;
    return CS_OK;
}

cs_status cs_enter_initialization(cs_instance *inst) {
    inst->mode = CS_INITIALIZATION;
    inst->outputs_stale = 1;
    return CS_OK;
}

/* The kernel's init runs here only if a value changed since it last ran in initialization mode (or since
 * an FMU state restored in initialization mode was taken): the state is then the one init computed from
 * the same values, bit for bit. */
cs_status cs_exit_initialization(cs_instance *inst) {
    if (run_init_if_due(inst)) {
        CS_LOG_ERROR(inst, "ExitInitializationMode: the kernel could not compute the initial state.");
        return fail(inst, CS_ERROR);
    }
    if (compute_outputs(inst, "ExitInitializationMode")) return fail(inst, CS_ERROR);
    inst->mode = inst->event_mode_used ? CS_EVENT : CS_STEP;
    return CS_OK;
}

cs_status cs_terminate(cs_instance *inst) {
    inst->mode = CS_TERMINATED;
    return CS_OK;
}

cs_status cs_reset(cs_instance *inst) {
    load_start_values(inst);
    return CS_OK;
}

cs_status cs_do_step(cs_instance *inst, double t, double h) {
    const char *fn = inst->fmi_version == 2 ? "fmi2DoStep" : "fmi3DoStep";
    if (!(h > 0.0) || !isfinite(h)) {
        CS_LOG_ERROR(inst, "%s: communicationStepSize must be finite and > 0, got %g.", fn, h);
        return CS_ERROR;
    }
    double tol = 1e-9 * (1.0 + fabs(inst->t));
    if (!isfinite(t) || fabs(t - inst->t) > tol) {
        CS_LOG_ERROR(inst, "%s: currentCommunicationPoint %.17g does not match the instance time %.17g.", fn, t,
                     inst->t);
        return CS_ERROR;
    }
    if (inst->stop_defined && t + h > inst->t_stop + tol) {
        CS_LOG_ERROR(inst, "%s: a step to %.17g s would pass the stop time %.17g s set at setup.", fn, t + h,
                     inst->t_stop);
        return CS_ERROR;
    }
    const cs_kernel *k = inst->model->kernel;
    if (k->step && k->step(inst, t, h)) {
        CS_LOG_ERROR(inst, "%s: the %s kernel failed in the step from t = %.9g s.", fn, inst->model->name, t);
        return fail(inst, CS_ERROR);
    }
    inst->t = t + h;
    if (compute_outputs(inst, fn)) return fail(inst, CS_ERROR);
    return CS_OK;
}

/* ---------------------------------------------------------------- FMU state */

typedef struct {
    uint32_t magic;
    uint32_t mode;
    uint64_t token_hash;
    uint64_t ndoubles;
    double t, t_start, t_stop;
    int32_t stop_defined, outputs_stale;
    int32_t init_dirty, reserved;
    double data[]; /* x, u, p, y, kernel extra */
} snapshot;

static uint64_t hash_string(const char *s) { /* FNV-1a */
    uint64_t h = 1469598103934665603ull;
    for (; *s; s++) h = (h ^ (unsigned char)*s) * 1099511628211ull;
    return h;
}

static size_t extra_size(const cs_instance *inst) {
    const cs_kernel *k = inst->model->kernel;
    return k->extra_state_size ? k->extra_state_size(inst) : 0;
}

static size_t snapshot_doubles(const cs_instance *inst) {
    const cs_model *m = inst->model;
    return (size_t)(m->nx + m->nu + m->np + m->ny) + extra_size(inst);
}

static void save_into(const cs_instance *inst, snapshot *s) {
    const cs_model *m = inst->model;
    s->magic = SNAPSHOT_MAGIC;
    s->mode = (uint32_t)inst->mode;
    s->token_hash = hash_string(m->token);
    s->ndoubles = snapshot_doubles(inst);
    s->t = inst->t;
    s->t_start = inst->t_start;
    s->t_stop = inst->t_stop;
    s->stop_defined = inst->stop_defined;
    s->outputs_stale = inst->outputs_stale;
    s->init_dirty = inst->init_dirty;
    s->reserved = 0;
    double *d = s->data;
    memcpy(d, inst->x, sizeof(double) * (size_t)m->nx), d += m->nx;
    memcpy(d, inst->u, sizeof(double) * (size_t)m->nu), d += m->nu;
    memcpy(d, inst->p, sizeof(double) * (size_t)m->np), d += m->np;
    memcpy(d, inst->y, sizeof(double) * (size_t)m->ny), d += m->ny;
    if (inst->model->kernel->save_extra) inst->model->kernel->save_extra(inst, d);
}

static cs_status check_snapshot(cs_instance *inst, const snapshot *s, const char *fn) {
    if (s->magic != SNAPSHOT_MAGIC || s->token_hash != hash_string(inst->model->token) ||
        s->ndoubles != snapshot_doubles(inst)) {
        CS_LOG_ERROR(inst, "%s: the FMU state was not made by an instance of %s (this build).", fn, inst->model->name);
        return CS_ERROR;
    }
    return CS_OK;
}

cs_status cs_get_state(cs_instance *inst, void **state) {
    if (!state) {
        CS_LOG_ERROR(inst, "GetFMUState: the FMUState pointer is NULL.");
        return CS_ERROR;
    }
    size_t bytes = sizeof(snapshot) + sizeof(double) * snapshot_doubles(inst);
    snapshot *s = *state;
    if (s && check_snapshot(inst, s, "GetFMUState")) return CS_ERROR;
    if (!s) s = malloc(bytes); /* reuse the importer's previous state when given */
    if (!s) {
        CS_LOG_ERROR(inst, "GetFMUState: out of memory.");
        return CS_ERROR;
    }
    save_into(inst, s);
    *state = s;
    return CS_OK;
}

cs_status cs_set_state(cs_instance *inst, const void *state) {
    const snapshot *s = state;
    if (!s) {
        CS_LOG_ERROR(inst, "SetFMUState: the FMUState is NULL.");
        return CS_ERROR;
    }
    if (check_snapshot(inst, s, "SetFMUState")) return CS_ERROR;
    const cs_model *m = inst->model;
    const double *d = s->data;
    memcpy(inst->x, d, sizeof(double) * (size_t)m->nx), d += m->nx;
    memcpy(inst->u, d, sizeof(double) * (size_t)m->nu), d += m->nu;
    memcpy(inst->p, d, sizeof(double) * (size_t)m->np), d += m->np;
    memcpy(inst->y, d, sizeof(double) * (size_t)m->ny), d += m->ny;
    if (m->kernel->load_extra) m->kernel->load_extra(inst, d);
    inst->mode = (cs_mode)s->mode;
    inst->t = s->t;
    inst->t_start = s->t_start;
    inst->t_stop = s->t_stop;
    inst->stop_defined = s->stop_defined;
    inst->outputs_stale = s->outputs_stale;
    inst->init_dirty = s->init_dirty;
    return CS_OK;
}

cs_status cs_free_state(cs_instance *inst, void **state) {
    (void)inst;
    if (!state) return CS_OK; /* nothing to free */
    free(*state);
    *state = NULL;
    return CS_OK;
}

cs_status cs_serialized_size(cs_instance *inst, const void *state, size_t *size) {
    if (!state || !size) {
        CS_LOG_ERROR(inst, "SerializedFMUStateSize: the FMUState or the size pointer is NULL.");
        return CS_ERROR;
    }
    const snapshot *s = state;
    if (check_snapshot(inst, s, "SerializedFMUStateSize")) return CS_ERROR;
    *size = sizeof(snapshot) + sizeof(double) * (size_t)s->ndoubles;
    return CS_OK;
}

cs_status cs_serialize(cs_instance *inst, const void *state, unsigned char *bytes, size_t size) {
    size_t need;
    if (!bytes) {
        CS_LOG_ERROR(inst, "SerializeFMUState: the byte buffer is NULL.");
        return CS_ERROR;
    }
    if (cs_serialized_size(inst, state, &need)) return CS_ERROR;
    if (size < need) {
        CS_LOG_ERROR(inst, "SerializeFMUState: the buffer holds %zu bytes, %zu are needed.", size, need);
        return CS_ERROR;
    }
    memcpy(bytes, state, need);
    return CS_OK;
}

cs_status cs_deserialize(cs_instance *inst, const unsigned char *bytes, size_t size, void **state) {
    if (!bytes || !state) {
        CS_LOG_ERROR(inst, "DeserializeFMUState: the byte buffer or the FMUState pointer is NULL.");
        return CS_ERROR;
    }
    size_t need = sizeof(snapshot) + sizeof(double) * snapshot_doubles(inst);
    if (size != need) {
        CS_LOG_ERROR(inst, "DeserializeFMUState: %zu bytes given, a state of %s has %zu.", size, inst->model->name,
                     need);
        return CS_ERROR;
    }
    snapshot header; /* copied out: the importer's bytes need not be aligned */
    memcpy(&header, bytes, sizeof header);
    if (check_snapshot(inst, &header, "DeserializeFMUState")) return CS_ERROR;
    /* like GetFMUState, a state handed in (one this instance made) is reused */
    snapshot *s = *state;
    if (s && check_snapshot(inst, s, "DeserializeFMUState")) return CS_ERROR;
    if (!s) s = malloc(need);
    if (!s) {
        CS_LOG_ERROR(inst, "DeserializeFMUState: out of memory.");
        return CS_ERROR;
    }
    memcpy(s, bytes, need);
    *state = s; /* the importer frees it with FreeFMUState */
    return CS_OK;
}
