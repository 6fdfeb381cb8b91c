/* fmi3_functions.c: the FMI 3.0 Co-Simulation functions over the layer (layer/fmu_internal.h), beside
 * fmi2/fmi2_functions.c: the same models, variables and behaviour, FMI 3.0's types, signatures and
 * names. The FMUs are Co-Simulation without Event Mode (hasEventMode="false"), with variables of the
 * types Float64, Int32, Boolean and String; every other function refuses with fmi3Error, saying why. */
#include "layer/fmu_internal.h"

#include "fmi3Functions.h"

#include <stdlib.h>
#include <string.h>

const FmuNames fmu_names = {
    "fmi3Terminate", "fmi3Reset", "fmi3SetFMUState", "instantiationToken",
    {"Float64", "Int32", "Boolean", "String"},
};

void fmu_emit(const FmuInstance *fmu, FmuStatus status, const char *category, const char *message)
{
    /* FMI 3.0's messages are plain text (no #r12# variable references to escape) */
    ((fmi3LogMessageCallback)fmu->logger)(fmu->environment, (fmi3Status)status, category, message);
}

static FmuInstance *fmu_instance(fmi3Instance instance) { return (FmuInstance *)instance; }

/* FMI 3.0's resourcePath is a local path, with a trailing separator: the folder without it (freed by
 * the caller), or NULL with *why. */
static char *resource_folder(const char *path, const char **why)
{
    size_t n;
    char *folder;
    *why = NULL;
    if (path == NULL || *path == '\0') {
        *why = path == NULL ? "resourcePath is NULL" : "resourcePath is empty";
        return NULL;
    }
    n = strlen(path);
    while (n > 1 && (path[n - 1] == '/' || path[n - 1] == '\\'))
        n--;
    folder = (char *)malloc(n + 1);
    if (folder == NULL) {
        *why = "out of memory for the path of the resources folder";
        return NULL;
    }
    memcpy(folder, path, n);
    folder[n] = '\0';
    return folder;
}

static void probe_for(FmuInstance *probe, fmi3String instanceName, fmi3Boolean loggingOn,
                      fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage)
{
    memset(probe, 0, sizeof *probe);
    probe->model = &FMU_MODEL;
    probe->instance_name = (char *)(instanceName ? instanceName : "?");
    probe->log_categories = loggingOn ? FMU_LOG_ALL : FMU_LOG_DEFAULT;
    probe->logger = (void (*)(void))logMessage;
    probe->environment = instanceEnvironment;
}

/* ------------------------------------------------------------------ lifecycle */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    FmuInstance probe;
    const char *no_resources;
    char *resource_dir;
    /* no Event Mode (hasEventMode="false": eventModeUsed changes nothing), no early return, no
     * intermediate update: a step always runs to its end */
    (void)visible; (void)eventModeUsed; (void)earlyReturnAllowed; (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables; (void)intermediateUpdate;
    probe_for(&probe, instanceName, loggingOn, instanceEnvironment, logMessage);
    resource_dir = resource_folder(resourcePath, &no_resources);
    return fmu_instantiate(&probe, instantiationToken, resource_dir, no_resources, resourcePath);
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    FmuInstance probe;
    (void)instantiationToken; (void)resourcePath; (void)visible;
    probe_for(&probe, instanceName, loggingOn, instanceEnvironment, logMessage);
    fmu_log(&probe, FMU_ERROR, NULL, "%s supports Co-Simulation only", FMU_MODEL.model_identifier);
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption)
{
    FmuInstance probe;
    (void)instantiationToken; (void)resourcePath; (void)visible; (void)clockUpdate; (void)lockPreemption;
    (void)unlockPreemption;
    probe_for(&probe, instanceName, loggingOn, instanceEnvironment, logMessage);
    fmu_log(&probe, FMU_ERROR, NULL, "%s supports Co-Simulation only", FMU_MODEL.model_identifier);
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) { fmu_free_instance(fmu_instance(instance)); }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    return (fmi3Status)fmu_set_debug_logging(fmu_instance(instance), loggingOn, nCategories, categories,
                                             "fmi3SetDebugLogging");
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    return (fmi3Status)fmu_enter_initialization(fmu_instance(instance), startTime, "fmi3EnterInitializationMode");
}

/* Without Event Mode the FMU goes from Initialization Mode straight to Step Mode. */
fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    return (fmi3Status)fmu_exit_initialization(fmu_instance(instance), "fmi3ExitInitializationMode");
}

fmi3Status fmi3Terminate(fmi3Instance instance) { return (fmi3Status)fmu_terminate(fmu_instance(instance), "fmi3Terminate"); }

fmi3Status fmi3Reset(fmi3Instance instance) { return (fmi3Status)fmu_reset(fmu_instance(instance)); }

/* A step runs to its end (no early return), raises no event and never asks to end the simulation:
 * an FMU that cannot go on says so with fmi3Error (or fmi3Fatal) and its message. lastSuccessfulTime
 * is the end of the step, or where the FMU stands after a failed one. */
fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    FmuInstance *fmu = fmu_instance(instance);
    FmuStatus status;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (fmu != NULL && (eventHandlingNeeded == NULL || terminateSimulation == NULL || earlyReturn == NULL ||
                        lastSuccessfulTime == NULL)) {
        fmu_log(fmu, FMU_ERROR, NULL, "fmi3DoStep: NULL pointer for eventHandlingNeeded, terminateSimulation, "
                "earlyReturn or lastSuccessfulTime");
        return fmi3Error;
    }
    status = fmu_do_step(fmu, currentCommunicationPoint, communicationStepSize, "fmi3DoStep");
    if (fmu != NULL) {
        *eventHandlingNeeded = fmi3False;
        *terminateSimulation = fmi3False;
        *earlyReturn = fmi3False;
        *lastSuccessfulTime = fmu->time;
    }
    return (fmi3Status)status;
}

/* ------------------------------------------------------------------ get / set */

/* Every variable is a scalar: one value per value reference. */
static int one_value_each(FmuInstance *fmu, const char *function, size_t nvr, size_t n_values)
{
    if (n_values != nvr) {
        fmu_log(fmu, FMU_ERROR, NULL, "%s: nValues = %lu for %lu value references of scalar variables", function,
                (unsigned long)n_values, (unsigned long)nvr);
        return 0;
    }
    return 1;
}

#define DEFINE_GET(FN, FMI_T, C_T, TYPE)                                                            \
    fmi3Status FN(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, FMI_T value[],  \
                  size_t nValues)                                                                   \
    {                                                                                               \
        FmuInstance *fmu = fmu_instance(instance);                                                  \
        size_t i;                                                                                   \
        if (!fmu_begin_access(fmu, #FN, S_ANY, nvr, vr, value) || !one_value_each(fmu, #FN, nvr, nValues)) \
            return fmi3Error;                                                                       \
        for (i = 0; i < nvr; i++) {                                                                 \
            const FmuVariable *v = fmu_lookup(fmu, vr[i], TYPE, #FN);                               \
            if (v == NULL)                                                                          \
                return fmi3Error;                                                                   \
            value[i] = (FMI_T)(*(C_T *)fmu_slot(fmu, v));                                           \
        }                                                                                           \
        return fmi3OK;                                                                              \
    }

/* fmu_may_set does the finer checks of which variable may be set in which state */
#define DEFINE_SET(FN, FMI_T, C_T, TYPE, CONVERT)                                                   \
    fmi3Status FN(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const FMI_T value[], \
                  size_t nValues)                                                                   \
    {                                                                                               \
        FmuInstance *fmu = fmu_instance(instance);                                                  \
        size_t i;                                                                                   \
        if (!fmu_begin_access(fmu, #FN, S_ANY, nvr, vr, value) || !one_value_each(fmu, #FN, nvr, nValues)) \
            return fmi3Error;                                                                       \
        for (i = 0; i < nvr; i++) {                                                                 \
            const FmuVariable *v;                                                                   \
            if (TYPE == FMU_REAL && vr[i] == FMU_TIME_VR) {                                         \
                fmu_log(fmu, FMU_ERROR, NULL, "%s: cannot set time (value reference %u), the "      \
                        "independent variable", #FN, FMU_TIME_VR);                                  \
                return fmi3Error;                                                                   \
            }                                                                                       \
            v = fmu_lookup(fmu, vr[i], TYPE, #FN);                                                  \
            if (v == NULL || !fmu_may_set(fmu, v, #FN) ||                                           \
                (TYPE != FMU_BOOLEAN && !fmu_in_range(fmu, v, (double)value[i], #FN)))              \
                return fmi3Error;                                                                   \
            *(C_T *)fmu_slot(fmu, v) = CONVERT(value[i]);                                           \
        }                                                                                           \
        return fmi3OK;                                                                              \
    }

#define AS_IS(x) (x)
#define AS_BOOL(x) ((x) ? 1 : 0)

/* Float64 also has the independent variable, time (FMU_TIME_VR): it reads as the FMU's time and
 * cannot be set. */
fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 value[],
                          size_t nValues)
{
    FmuInstance *fmu = fmu_instance(instance);
    size_t i;
    if (!fmu_begin_access(fmu, "fmi3GetFloat64", S_ANY, nvr, vr, value) ||
        !one_value_each(fmu, "fmi3GetFloat64", nvr, nValues))
        return fmi3Error;
    for (i = 0; i < nvr; i++) {
        const FmuVariable *v;
        if (vr[i] == FMU_TIME_VR) {
            value[i] = fmu->time;
            continue;
        }
        if ((v = fmu_lookup(fmu, vr[i], FMU_REAL, "fmi3GetFloat64")) == NULL)
            return fmi3Error;
        value[i] = *(double *)fmu_slot(fmu, v);
    }
    return fmi3OK;
}

DEFINE_GET(fmi3GetInt32, fmi3Int32, int, FMU_INTEGER)
DEFINE_GET(fmi3GetBoolean, fmi3Boolean, int, FMU_BOOLEAN)
DEFINE_SET(fmi3SetFloat64, fmi3Float64, double, FMU_REAL, AS_IS)
DEFINE_SET(fmi3SetInt32, fmi3Int32, int, FMU_INTEGER, AS_IS)
DEFINE_SET(fmi3SetBoolean, fmi3Boolean, int, FMU_BOOLEAN, AS_BOOL)

fmi3Status fmi3GetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3String value[],
                         size_t nValues)
{
    FmuInstance *fmu = fmu_instance(instance);
    size_t i;
    if (!fmu_begin_access(fmu, "fmi3GetString", S_ANY, nvr, vr, value) ||
        !one_value_each(fmu, "fmi3GetString", nvr, nValues))
        return fmi3Error;
    for (i = 0; i < nvr; i++) {
        const FmuVariable *v = fmu_lookup(fmu, vr[i], FMU_STRING, "fmi3GetString");
        char *s;
        if (v == NULL)
            return fmi3Error;
        s = *(char **)fmu_slot(fmu, v);
        value[i] = s ? s : "";
    }
    return fmi3OK;
}

fmi3Status fmi3SetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3String value[],
                         size_t nValues)
{
    FmuInstance *fmu = fmu_instance(instance);
    size_t i;
    if (!fmu_begin_access(fmu, "fmi3SetString", S_ANY, nvr, vr, value) ||
        !one_value_each(fmu, "fmi3SetString", nvr, nValues))
        return fmi3Error;
    for (i = 0; i < nvr; i++) {
        const FmuVariable *v = fmu_lookup(fmu, vr[i], FMU_STRING, "fmi3SetString");
        if (v == NULL || !fmu_may_set(fmu, v, "fmi3SetString") || fmu_set_string(fmu, v, value[i], "fmi3SetString") != FMU_OK)
            return fmi3Error;
    }
    return fmi3OK;
}

/* The FMUs have no variable of FMI 3.0's other types: an empty call is fine, any value reference is
 * unknown or of another type. */
static fmi3Status no_variable_of(fmi3Instance instance, const char *function, const char *type,
                                 const fmi3ValueReference vr[], size_t nvr)
{
    FmuInstance *fmu = fmu_instance(instance);
    const FmuVariable *v;
    if (!fmu_check_state(fmu, function, S_ANY))
        return fmi3Error;
    if (nvr == 0)
        return fmi3OK;
    if (vr == NULL) {
        fmu_log(fmu, FMU_ERROR, NULL, "%s: NULL array for %u values", function, (unsigned)nvr);
        return fmi3Error;
    }
    v = fmu_find_variable(fmu->model, vr[0]);
    if (v == NULL)
        fmu_log(fmu, FMU_ERROR, NULL, "%s: unknown value reference %u", function, (unsigned)vr[0]);
    else
        fmu_log(fmu, FMU_ERROR, NULL, "%s: value reference %u (%s) is a %s, not a %s (%s has no %s variables)", function,
                (unsigned)vr[0], v->name, fmu_names.types[v->type], type, FMU_MODEL.model_identifier, type);
    return fmi3Error;
}

#define DEFINE_NONE(FN, FMI_T, TYPE_NAME)                                                           \
    fmi3Status fmi3Get##FN(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, FMI_T value[], \
                           size_t nValues)                                                          \
    { (void)value; (void)nValues; return no_variable_of(instance, "fmi3Get" #FN, TYPE_NAME, vr, nvr); } \
    fmi3Status fmi3Set##FN(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const FMI_T value[], \
                           size_t nValues)                                                          \
    { (void)value; (void)nValues; return no_variable_of(instance, "fmi3Set" #FN, TYPE_NAME, vr, nvr); }

DEFINE_NONE(Float32, fmi3Float32, "Float32")
DEFINE_NONE(Int8, fmi3Int8, "Int8")
DEFINE_NONE(UInt8, fmi3UInt8, "UInt8")
DEFINE_NONE(Int16, fmi3Int16, "Int16")
DEFINE_NONE(UInt16, fmi3UInt16, "UInt16")
DEFINE_NONE(UInt32, fmi3UInt32, "UInt32")
DEFINE_NONE(Int64, fmi3Int64, "Int64")
DEFINE_NONE(UInt64, fmi3UInt64, "UInt64")

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, size_t valueSizes[],
                         fmi3Binary values[], size_t nValues)
{ (void)valueSizes; (void)values; (void)nValues; return no_variable_of(instance, "fmi3GetBinary", "Binary", vr, nvr); }
fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues)
{ (void)valueSizes; (void)values; (void)nValues; return no_variable_of(instance, "fmi3SetBinary", "Binary", vr, nvr); }
fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[])
{ (void)values; return no_variable_of(instance, "fmi3GetClock", "Clock", vr, nvr); }
fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[])
{ (void)values; return no_variable_of(instance, "fmi3SetClock", "Clock", vr, nvr); }

/* ------------------------------------------------------------------ FMU state */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    return (fmi3Status)fmu_state_get(fmu_instance(instance), FMUState, "fmi3GetFMUState");
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState)
{
    return (fmi3Status)fmu_state_set(fmu_instance(instance), FMUState, "fmi3SetFMUState");
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    (void)instance;
    fmu_state_free(FMUState);
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size)
{
    return (fmi3Status)fmu_state_size(fmu_instance(instance), FMUState, size, "fmi3SerializedFMUStateSize");
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[], size_t size)
{
    return (fmi3Status)fmu_state_serialize(fmu_instance(instance), FMUState, serializedState, size,
                                           "fmi3SerializeFMUState");
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState)
{
    return (fmi3Status)fmu_state_deserialize(fmu_instance(instance), serializedState, size, FMUState,
                                             "fmi3DeserializeFMUState");
}

/* ------------------------------------------------------------------ not provided (see modelDescription) */

static fmi3Status unsupported(fmi3Instance instance, const char *function, const char *why)
{
    fmu_log(fmu_instance(instance), FMU_ERROR, NULL, "%s is not supported by %s: %s", function,
            FMU_MODEL.model_identifier, why);
    return fmi3Error;
}

#define NO_EVENTS "it is a Co-Simulation FMU without Event Mode (hasEventMode=\"false\")"
#define NO_ME "it is a Co-Simulation FMU only"

fmi3Status fmi3EnterEventMode(fmi3Instance instance)
{ return unsupported(instance, "fmi3EnterEventMode", NO_EVENTS); }
fmi3Status fmi3EnterStepMode(fmi3Instance instance)
{ return unsupported(instance, "fmi3EnterStepMode", NO_EVENTS); }
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance)
{ return unsupported(instance, "fmi3EvaluateDiscreteStates", NO_EVENTS); }
fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime)
{
    (void)discreteStatesNeedUpdate; (void)terminateSimulation; (void)nominalsOfContinuousStatesChanged;
    (void)valuesOfContinuousStatesChanged; (void)nextEventTimeDefined; (void)nextEventTime;
    return unsupported(instance, "fmi3UpdateDiscreteStates", NO_EVENTS);
}
fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance)
{ return unsupported(instance, "fmi3EnterConfigurationMode", "it has no structural parameters"); }
fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance)
{ return unsupported(instance, "fmi3ExitConfigurationMode", "it has no structural parameters"); }
fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies)
{
    (void)valueReference; (void)nDependencies;
    return unsupported(instance, "fmi3GetNumberOfVariableDependencies", "its ModelStructure states the dependencies");
}
fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies)
{
    (void)dependent; (void)elementIndicesOfDependent; (void)independents; (void)elementIndicesOfIndependents;
    (void)dependencyKinds; (void)nDependencies;
    return unsupported(instance, "fmi3GetVariableDependencies", "its ModelStructure states the dependencies");
}
fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity;
    (void)nSensitivity;
    return unsupported(instance, "fmi3GetDirectionalDerivative", "providesDirectionalDerivative=\"false\"");
}
fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity;
    (void)nSensitivity;
    return unsupported(instance, "fmi3GetAdjointDerivative", "providesAdjointDerivatives=\"false\"");
}
fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues)
{
    (void)valueReferences; (void)nValueReferences; (void)orders; (void)values; (void)nValues;
    return unsupported(instance, "fmi3GetOutputDerivatives", "its maxOutputDerivativeOrder is 0");
}

#define NO_CLOCKS "it has no clocks"
fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                  fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[])
{ (void)vr; (void)nvr; (void)intervals; (void)qualifiers; return unsupported(instance, "fmi3GetIntervalDecimal", NO_CLOCKS); }
fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                   fmi3UInt64 counters[], fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions; (void)qualifiers;
    return unsupported(instance, "fmi3GetIntervalFraction", NO_CLOCKS);
}
fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 shifts[])
{ (void)vr; (void)nvr; (void)shifts; return unsupported(instance, "fmi3GetShiftDecimal", NO_CLOCKS); }
fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[])
{ (void)vr; (void)nvr; (void)counters; (void)resolutions; return unsupported(instance, "fmi3GetShiftFraction", NO_CLOCKS); }
fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                  const fmi3Float64 intervals[])
{ (void)vr; (void)nvr; (void)intervals; return unsupported(instance, "fmi3SetIntervalDecimal", NO_CLOCKS); }
fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    return unsupported(instance, "fmi3SetIntervalFraction", NO_CLOCKS);
}
fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               const fmi3Float64 shifts[])
{ (void)vr; (void)nvr; (void)shifts; return unsupported(instance, "fmi3SetShiftDecimal", NO_CLOCKS); }
fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    return unsupported(instance, "fmi3SetShiftFraction", NO_CLOCKS);
}
fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime)
{ (void)clockReference; (void)activationTime; return unsupported(instance, "fmi3ActivateModelPartition", NO_ME); }

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance)
{ return unsupported(instance, "fmi3EnterContinuousTimeMode", NO_ME); }
fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint; (void)enterEventMode; (void)terminateSimulation;
    return unsupported(instance, "fmi3CompletedIntegratorStep", NO_ME);
}
fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time)
{ (void)time; return unsupported(instance, "fmi3SetTime", NO_ME); }
fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[], size_t nContinuousStates)
{ (void)continuousStates; (void)nContinuousStates; return unsupported(instance, "fmi3SetContinuousStates", NO_ME); }
fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[], size_t nContinuousStates)
{ (void)derivatives; (void)nContinuousStates; return unsupported(instance, "fmi3GetContinuousStateDerivatives", NO_ME); }
fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators)
{ (void)eventIndicators; (void)nEventIndicators; return unsupported(instance, "fmi3GetEventIndicators", NO_ME); }
fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates)
{ (void)continuousStates; (void)nContinuousStates; return unsupported(instance, "fmi3GetContinuousStates", NO_ME); }
fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[], size_t nContinuousStates)
{ (void)nominals; (void)nContinuousStates; return unsupported(instance, "fmi3GetNominalsOfContinuousStates", NO_ME); }
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators)
{ (void)nEventIndicators; return unsupported(instance, "fmi3GetNumberOfEventIndicators", NO_ME); }
fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates)
{ (void)nContinuousStates; return unsupported(instance, "fmi3GetNumberOfContinuousStates", NO_ME); }
