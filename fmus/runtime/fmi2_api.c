/* FMI 2.0 co-simulation entry points, translated onto the cosot core. */
#include "fmi2Functions.h"

#include <stdlib.h>
#include <string.h>

#include "cosot_runtime.h"
#include "uri.h"

#define GET_ALLOWED (CS_INITIALIZATION | CS_STEP | CS_TERMINATED | CS_ERRORED)
#define STATE_ALLOWED (CS_INSTANTIATED | CS_INITIALIZATION | CS_STEP | CS_TERMINATED | CS_ERRORED)

#define GUARD(c, mask, fn)                                                                                         \
    cs_instance *inst = (cs_instance *)(c);                                                                        \
    if (cs_guard(inst, (mask), (fn))) return fmi2Error

static void forward_log(cs_instance *inst, cs_status status, const char *category, const char *message) {
    const fmi2CallbackFunctions *f = (const fmi2CallbackFunctions *)inst->log_callback;
    if (f && f->logger) f->logger(f->componentEnvironment, inst->name, (fmi2Status)status, category, "%s", message);
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    GUARD(c, CS_ANY_ALIVE, "fmi2SetDebugLogging");
    if (nCategories > 0 && !categories) {
        CS_LOG_ERROR(inst, "fmi2SetDebugLogging: nCategories is %zu but categories is NULL.", nCategories);
        return fmi2Error;
    }
    inst->logging_on = loggingOn ? 1 : 0;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    (void)visible;
    if (!functions) return NULL;
    if (fmuType != fmi2CoSimulation) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, instanceName ? instanceName : "?", fmi2Error,
                              "logStatusError", "fmi2Instantiate: %s is a co-simulation FMU only.",
                              COSOT_MODEL.name);
        return NULL;
    }
    char *resources = fmuResourceLocation ? cs_uri_to_path(fmuResourceLocation) : NULL;
    /* the importer's struct is copied, so it need not outlive this call */
    _Static_assert(sizeof(fmi2CallbackFunctions) <= sizeof(((cs_instance *)0)->callbacks), "callbacks too large");
    cs_instance *inst = cs_instantiate(&COSOT_MODEL, 2, instanceName, fmuGUID, resources, loggingOn, forward_log,
                                       functions->componentEnvironment, functions, sizeof *functions);
    free(resources);
    return inst;
}

void fmi2FreeInstance(fmi2Component c) { cs_free((cs_instance *)c); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    (void)toleranceDefined, (void)tolerance;
    GUARD(c, CS_INSTANTIATED, "fmi2SetupExperiment");
    return (fmi2Status)cs_setup(inst, startTime, stopTimeDefined, stopTime);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    GUARD(c, CS_INSTANTIATED, "fmi2EnterInitializationMode");
    return (fmi2Status)cs_enter_initialization(inst);
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    GUARD(c, CS_INITIALIZATION, "fmi2ExitInitializationMode");
    return (fmi2Status)cs_exit_initialization(inst);
}

fmi2Status fmi2Terminate(fmi2Component c) {
    GUARD(c, CS_STEP, "fmi2Terminate");
    return (fmi2Status)cs_terminate(inst);
}

fmi2Status fmi2Reset(fmi2Component c) {
    GUARD(c, STATE_ALLOWED, "fmi2Reset");
    return (fmi2Status)cs_reset(inst);
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    return (fmi2Status)cs_get_float64((cs_instance *)c, vr, nvr, value, nvr, 0);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    return (fmi2Status)cs_set_float64((cs_instance *)c, vr, nvr, value, nvr, 0);
}

/* cosot FMUs have Real variables only */
#define NO_VARIABLES(fn, mask, valuetype)                                                                          \
    fmi2Status fn(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, valuetype value[]) {                \
        (void)vr, (void)value;                                                                                     \
        GUARD(c, mask, #fn);                                                                                       \
        return (fmi2Status)cs_no_variables_of_type(inst, nvr, #fn);                                                \
    }
NO_VARIABLES(fmi2GetInteger, GET_ALLOWED, fmi2Integer)
NO_VARIABLES(fmi2GetBoolean, GET_ALLOWED, fmi2Boolean)
NO_VARIABLES(fmi2GetString, GET_ALLOWED, fmi2String)
NO_VARIABLES(fmi2SetInteger, CS_INSTANTIATED | CS_INITIALIZATION | CS_STEP, const fmi2Integer)
NO_VARIABLES(fmi2SetBoolean, CS_INSTANTIATED | CS_INITIALIZATION | CS_STEP, const fmi2Boolean)
NO_VARIABLES(fmi2SetString, CS_INSTANTIATED | CS_INITIALIZATION | CS_STEP, const fmi2String)

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    GUARD(c, STATE_ALLOWED, "fmi2GetFMUstate");
    return (fmi2Status)cs_get_state(inst, state);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    GUARD(c, STATE_ALLOWED, "fmi2SetFMUstate");
    return (fmi2Status)cs_set_state(inst, state);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    GUARD(c, STATE_ALLOWED, "fmi2FreeFMUstate");
    return (fmi2Status)cs_free_state(inst, state);
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    GUARD(c, STATE_ALLOWED, "fmi2SerializedFMUstateSize");
    return (fmi2Status)cs_serialized_size(inst, state, size);
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    GUARD(c, STATE_ALLOWED, "fmi2SerializeFMUstate");
    return (fmi2Status)cs_serialize(inst, state, (unsigned char *)bytes, size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state) {
    GUARD(c, STATE_ALLOWED, "fmi2DeSerializeFMUstate");
    return (fmi2Status)cs_deserialize(inst, (const unsigned char *)bytes, size, state);
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown[], size_t nUnknown,
                                        const fmi2ValueReference vKnown[], size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    (void)vUnknown, (void)nUnknown, (void)vKnown, (void)nKnown, (void)dvKnown, (void)dvUnknown;
    GUARD(c, CS_ANY_ALIVE, "fmi2GetDirectionalDerivative");
    return (fmi2Status)cs_unsupported(inst, "fmi2GetDirectionalDerivative",
                                      "providesDirectionalDerivative is false");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr, (void)nvr, (void)order, (void)value;
    GUARD(c, CS_ANY_ALIVE, "fmi2SetRealInputDerivatives");
    return (fmi2Status)cs_unsupported(inst, "fmi2SetRealInputDerivatives", "canInterpolateInputs is false");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr, (void)nvr, (void)order, (void)value;
    GUARD(c, CS_ANY_ALIVE, "fmi2GetRealOutputDerivatives");
    return (fmi2Status)cs_unsupported(inst, "fmi2GetRealOutputDerivatives", "maxOutputDerivativeOrder is 0");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)noSetFMUStatePriorToCurrentPoint;
    GUARD(c, CS_STEP, "fmi2DoStep");
    return (fmi2Status)cs_do_step(inst, currentCommunicationPoint, communicationStepSize);
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    GUARD(c, CS_ANY_ALIVE, "fmi2CancelStep");
    return (fmi2Status)cs_unsupported(inst, "fmi2CancelStep", "fmi2DoStep always completes synchronously");
}

#define NO_STATUS(fn, valuetype)                                                                                   \
    fmi2Status fn(fmi2Component c, const fmi2StatusKind s, valuetype *value) {                                     \
        (void)s, (void)value;                                                                                      \
        GUARD(c, CS_ANY_ALIVE, #fn);                                                                               \
        return (fmi2Status)cs_unsupported(inst, #fn, "fmi2DoStep never returns fmi2Pending");                      \
    }
NO_STATUS(fmi2GetStatus, fmi2Status)
NO_STATUS(fmi2GetRealStatus, fmi2Real)
NO_STATUS(fmi2GetIntegerStatus, fmi2Integer)
NO_STATUS(fmi2GetBooleanStatus, fmi2Boolean)
NO_STATUS(fmi2GetStringStatus, fmi2String)
