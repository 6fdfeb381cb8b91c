/* fmi2_functions.c: the FMI 2.0 Co-Simulation functions over the layer (layer/fmu_internal.h): FMI
 * 2.0's types, signatures and names, the layer doing the rest. */
#include "layer/fmu_internal.h"

#include "fmi2Functions.h"

#include <stdlib.h>
#include <string.h>

/* FMI2_FUNCTION_PREFIX (see layer/fmu_layer.h): fmpy's fmi2Functions.h ignores the macro, so it is
 * applied here. */
#ifdef FMI2_FUNCTION_PREFIX
#undef fmi2FullName
#define fmi2FullName(name) FMU_SYMBOL(name)
/* fmi2Functions.h declared the names before the prefix applied: the prefixed ones, declared here */
#define FMU_DECLARE(f) f##TYPE f;
FMU_DECLARE(fmi2GetTypesPlatform) FMU_DECLARE(fmi2GetVersion) FMU_DECLARE(fmi2SetDebugLogging)
FMU_DECLARE(fmi2Instantiate) FMU_DECLARE(fmi2FreeInstance) FMU_DECLARE(fmi2SetupExperiment)
FMU_DECLARE(fmi2EnterInitializationMode) FMU_DECLARE(fmi2ExitInitializationMode) FMU_DECLARE(fmi2Terminate)
FMU_DECLARE(fmi2Reset) FMU_DECLARE(fmi2GetReal) FMU_DECLARE(fmi2GetInteger) FMU_DECLARE(fmi2GetBoolean)
FMU_DECLARE(fmi2GetString) FMU_DECLARE(fmi2SetReal) FMU_DECLARE(fmi2SetInteger) FMU_DECLARE(fmi2SetBoolean)
FMU_DECLARE(fmi2SetString) FMU_DECLARE(fmi2GetFMUstate) FMU_DECLARE(fmi2SetFMUstate) FMU_DECLARE(fmi2FreeFMUstate)
FMU_DECLARE(fmi2SerializedFMUstateSize) FMU_DECLARE(fmi2SerializeFMUstate) FMU_DECLARE(fmi2DeSerializeFMUstate)
FMU_DECLARE(fmi2GetDirectionalDerivative) FMU_DECLARE(fmi2SetRealInputDerivatives)
FMU_DECLARE(fmi2GetRealOutputDerivatives) FMU_DECLARE(fmi2DoStep) FMU_DECLARE(fmi2CancelStep)
FMU_DECLARE(fmi2GetStatus) FMU_DECLARE(fmi2GetRealStatus) FMU_DECLARE(fmi2GetIntegerStatus)
FMU_DECLARE(fmi2GetBooleanStatus) FMU_DECLARE(fmi2GetStringStatus)
#undef FMU_DECLARE
#endif

#define FMU_MESSAGE_MAX 2048

const FmuNames fmu_names = {
    "fmi2Terminate", "fmi2Reset", "fmi2SetFMUstate", "GUID", {"Real", "Integer", "Boolean", "String"},
};

void fmu_emit(const FmuInstance *fmu, FmuStatus status, const char *category, const char *message)
{
    char escaped[2 * FMU_MESSAGE_MAX];
    size_t i, j;
    /* In FMI 2.0 messages "#" starts a variable reference (#r12#); a literal one is "##". */
    for (i = 0, j = 0; message[i] != '\0' && j + 2 < sizeof escaped; i++) {
        if (message[i] == '#')
            escaped[j++] = '#';
        escaped[j++] = message[i];
    }
    escaped[j] = '\0';
    ((fmi2CallbackLogger)fmu->logger)(fmu->environment, fmu->instance_name, (fmi2Status)status, category, escaped);
}

static FmuInstance *fmu_instance(fmi2Component c) { return (FmuInstance *)c; }

/* ------------------------------------------------------------------ lifecycle */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    FmuInstance probe;
    const char *no_resources;
    char *resource_dir;
    (void)visible;

    memset(&probe, 0, sizeof probe);
    probe.model = &FMU_MODEL;
    probe.instance_name = (char *)(instanceName ? instanceName : "?");
    probe.log_categories = loggingOn ? FMU_LOG_ALL : FMU_LOG_DEFAULT;
    if (functions != NULL) {
        probe.logger = (void (*)(void))functions->logger;
        probe.environment = functions->componentEnvironment;
    }
    if (fmuType != fmi2CoSimulation) {
        fmu_log(&probe, FMU_ERROR, NULL, "%s supports Co-Simulation only", FMU_MODEL.model_identifier);
        return NULL;
    }
    resource_dir = fmu_uri_to_path(fmuResourceLocation, &no_resources);
    return fmu_instantiate(&probe, fmuGUID, resource_dir, no_resources, fmuResourceLocation);
}

void fmi2FreeInstance(fmi2Component c) { fmu_free_instance(fmu_instance(c)); }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    return (fmi2Status)fmu_set_debug_logging(fmu_instance(c), loggingOn, nCategories, categories,
                                             "fmi2SetDebugLogging");
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    FmuInstance *fmu = fmu_instance(c);
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    if (!fmu_check_state(fmu, "fmi2SetupExperiment", S_INST))
        return fmi2Error;
    fmu->start_time = startTime;
    fmu->time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    FmuInstance *fmu = fmu_instance(c);
    return (fmi2Status)fmu_enter_initialization(fmu, fmu != NULL ? fmu->start_time : 0.0, "fmi2EnterInitializationMode");
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    return (fmi2Status)fmu_exit_initialization(fmu_instance(c), "fmi2ExitInitializationMode");
}

fmi2Status fmi2Terminate(fmi2Component c) { return (fmi2Status)fmu_terminate(fmu_instance(c), "fmi2Terminate"); }

fmi2Status fmi2Reset(fmi2Component c) { return (fmi2Status)fmu_reset(fmu_instance(c)); }

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    return (fmi2Status)fmu_do_step(fmu_instance(c), currentCommunicationPoint, communicationStepSize, "fmi2DoStep");
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    FmuInstance *fmu = fmu_instance(c);
    fmu_log(fmu, FMU_ERROR, NULL, "fmi2CancelStep: steps run synchronously, there is none to cancel");
    return fmi2Error;
}

/* ------------------------------------------------------------------ get / set */

#define DEFINE_GET(FN, FMI_T, C_T, TYPE)                                                            \
    fmi2Status FN(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, FMI_T value[])        \
    {                                                                                               \
        FmuInstance *fmu = fmu_instance(c);                                                         \
        size_t i;                                                                                   \
        if (!fmu_begin_access(fmu, #FN, S_ANY, nvr, vr, value))                                     \
            return fmi2Error;                                                                       \
        for (i = 0; i < nvr; i++) {                                                                 \
            const FmuVariable *v = fmu_lookup(fmu, vr[i], TYPE, #FN);                               \
            if (v == NULL)                                                                          \
                return fmi2Error;                                                                   \
            value[i] = (FMI_T)(*(C_T *)fmu_slot(fmu, v));                                           \
        }                                                                                           \
        return fmi2OK;                                                                              \
    }

/* may_set does the finer checks of which variable may be set in which state */
#define DEFINE_SET(FN, FMI_T, C_T, TYPE, CONVERT)                                                   \
    fmi2Status FN(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const FMI_T value[])  \
    {                                                                                               \
        FmuInstance *fmu = fmu_instance(c);                                                         \
        size_t i;                                                                                   \
        if (!fmu_begin_access(fmu, #FN, S_ANY, nvr, vr, value))                                     \
            return fmi2Error;                                                                       \
        for (i = 0; i < nvr; i++) {                                                                 \
            const FmuVariable *v = fmu_lookup(fmu, vr[i], TYPE, #FN);                               \
            if (v == NULL || !fmu_may_set(fmu, v, #FN) ||                                           \
                (TYPE != FMU_BOOLEAN && !fmu_in_range(fmu, v, (double)value[i], #FN)))              \
                return fmi2Error;                                                                   \
            *(C_T *)fmu_slot(fmu, v) = CONVERT(value[i]);                                           \
        }                                                                                           \
        return fmi2OK;                                                                              \
    }

#define AS_IS(x) (x)
#define AS_BOOL(x) ((x) ? 1 : 0)

DEFINE_GET(fmi2GetReal, fmi2Real, double, FMU_REAL)
DEFINE_GET(fmi2GetInteger, fmi2Integer, int, FMU_INTEGER)
DEFINE_GET(fmi2GetBoolean, fmi2Boolean, int, FMU_BOOLEAN)
DEFINE_SET(fmi2SetReal, fmi2Real, double, FMU_REAL, AS_IS)
DEFINE_SET(fmi2SetInteger, fmi2Integer, int, FMU_INTEGER, AS_IS)
DEFINE_SET(fmi2SetBoolean, fmi2Boolean, int, FMU_BOOLEAN, AS_BOOL)

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    FmuInstance *fmu = fmu_instance(c);
    size_t i;
    if (!fmu_begin_access(fmu, "fmi2GetString", S_ANY, nvr, vr, value))
        return fmi2Error;
    for (i = 0; i < nvr; i++) {
        const FmuVariable *v = fmu_lookup(fmu, vr[i], FMU_STRING, "fmi2GetString");
        char *s;
        if (v == NULL)
            return fmi2Error;
        s = *(char **)fmu_slot(fmu, v);
        value[i] = s ? s : "";
    }
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    FmuInstance *fmu = fmu_instance(c);
    size_t i;
    if (!fmu_begin_access(fmu, "fmi2SetString", S_ANY, nvr, vr, value))
        return fmi2Error;
    for (i = 0; i < nvr; i++) {
        const FmuVariable *v = fmu_lookup(fmu, vr[i], FMU_STRING, "fmi2SetString");
        if (v == NULL || !fmu_may_set(fmu, v, "fmi2SetString") || fmu_set_string(fmu, v, value[i], "fmi2SetString") != FMU_OK)
            return fmi2Error;
    }
    return fmi2OK;
}

/* ------------------------------------------------------------------ FMU state */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    return (fmi2Status)fmu_state_get(fmu_instance(c), state, "fmi2GetFMUstate");
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    return (fmi2Status)fmu_state_set(fmu_instance(c), state, "fmi2SetFMUstate");
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    (void)c;
    fmu_state_free(state);
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{
    return (fmi2Status)fmu_state_size(fmu_instance(c), state, size, "fmi2SerializedFMUstateSize");
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size)
{
    return (fmi2Status)fmu_state_serialize(fmu_instance(c), state, (unsigned char *)bytes, size,
                                           "fmi2SerializeFMUstate");
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state)
{
    return (fmi2Status)fmu_state_deserialize(fmu_instance(c), (const unsigned char *)bytes, size, state,
                                             "fmi2DeSerializeFMUstate");
}

/* ------------------------------------------------------------------ not provided (see modelDescription) */

static fmi2Status unsupported(fmi2Component c, const char *function)
{
    fmu_log(fmu_instance(c), FMU_ERROR, NULL, "%s is not supported by %s", function, FMU_MODEL.model_identifier);
    return fmi2Error;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[])
{ (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz; return unsupported(c, "fmi2GetDirectionalDerivative"); }
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{ (void)vr; (void)nvr; (void)order; (void)value; return unsupported(c, "fmi2SetRealInputDerivatives"); }
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{ (void)vr; (void)nvr; (void)order; (void)value; return unsupported(c, "fmi2GetRealOutputDerivatives"); }

static fmi2Status no_status(fmi2Component c, const char *function)
{
    fmu_log(fmu_instance(c), FMU_DISCARD, NULL, "%s: steps run synchronously, no asynchronous status", function);
    return fmi2Discard;
}
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v)
{ (void)k; (void)v; return no_status(c, "fmi2GetStatus"); }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v)
{
    FmuInstance *fmu = fmu_instance(c);
    if (fmu != NULL && k == fmi2LastSuccessfulTime && v != NULL) {
        *v = fmu->time;
        return fmi2OK;
    }
    return no_status(c, "fmi2GetRealStatus");
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v)
{ (void)k; (void)v; return no_status(c, "fmi2GetIntegerStatus"); }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v)
{ (void)k; (void)v; return no_status(c, "fmi2GetBooleanStatus"); }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v)
{ (void)k; (void)v; return no_status(c, "fmi2GetStringStatus"); }
