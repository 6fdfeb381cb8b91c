/* fmu_layer.h: the FMI 2.0 Co-Simulation layer shared by every FMU of the project.
 *
 * The layer owns the FMI side: the instance state machine, logging through the master's callback,
 * get/set dispatch over a generated variable table, string storage and the resources folder.
 * A model only says what it computes, through the hooks of one FmuModel it defines (FMU_MODEL).
 * Models never see fmi2Component; they get an FmuInstance and their own variables struct.
 */
#ifndef FMU_LAYER_H
#define FMU_LAYER_H

#include <stddef.h>
#include "fmi2Functions.h"
#include "fmi2/fmu_variable.h"

/* FMI 2.0's FMI2_FUNCTION_PREFIX: compiled with -DFMI2_FUNCTION_PREFIX=KaMdtwDetector_, the fmi2*
 * functions are KaMdtwDetector_fmi2Instantiate etc., so that several FMUs link statically into one
 * program. fmpy's fmi2Functions.h ignores the macro, so it is applied here. The layer's own external
 * symbols (FMU_SYMBOL) carry the prefix too: every FMU has a copy of the layer. */
#ifdef FMI2_FUNCTION_PREFIX
#define FMU_PASTE_(a, b) a##b
#define FMU_PASTE(a, b) FMU_PASTE_(a, b)
#define FMU_SYMBOL(name) FMU_PASTE(FMI2_FUNCTION_PREFIX, name)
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
#else
#define FMU_SYMBOL(name) name
#endif
#define FMU_MODEL FMU_SYMBOL(FMU_MODEL)
#define fmu_log FMU_SYMBOL(fmu_log)
#define fmu_uri_to_path FMU_SYMBOL(fmu_uri_to_path)

typedef enum {
    FMU_STATE_INSTANTIATED,
    FMU_STATE_INITIALIZATION,
    FMU_STATE_STEP_COMPLETE,
    FMU_STATE_TERMINATED,
    FMU_STATE_ERROR
} FmuState;

typedef struct FmuInstance FmuInstance;

typedef struct {
    const char *model_identifier;
    const char *guid;
    const FmuVariable *variables;       /* sorted by value reference */
    size_t n_variables;
    size_t variables_size;              /* sizeof the generated variables struct */
    void (*set_start_values)(void *variables);
    /* At fmi2ExitInitializationMode: check the parameters, reserve all memory, set initial outputs. */
    fmi2Status (*initialize)(FmuInstance *fmu);
    /* One communication step from time t of length h; inputs are in the variables struct. */
    fmi2Status (*do_step)(FmuInstance *fmu, double t, double h);
    /* At fmi2Terminate, if initialized (may be NULL): finish what the simulation's end finishes. */
    fmi2Status (*terminate)(FmuInstance *fmu);
    /* Free what initialize reserved (also after a failed initialize); must accept data == NULL. */
    void (*release)(FmuInstance *fmu);
    /* FMU state of the model's workspace (data != NULL): its size, a snapshot of it, and a new
     * workspace rebuilt from a snapshot (fmu->data is NULL when called; set it, even on failure). */
    size_t (*state_size)(const FmuInstance *fmu);
    void (*state_save)(const FmuInstance *fmu, unsigned char *out);
    fmi2Status (*state_restore)(FmuInstance *fmu, const unsigned char *in, size_t size);
} FmuModel;

struct FmuInstance {
    const FmuModel *model;
    char *instance_name;
    fmi2CallbackLogger logger;
    fmi2ComponentEnvironment environment;
    unsigned log_categories;            /* FMU_LOG_* of the categories on (fmi2SetDebugLogging) */
    FmuState state;
    double time;
    double start_time;
    char *resource_dir;                 /* decoded local path of the resources folder, or NULL */
    const char *no_resources;           /* why resource_dir is NULL (a constant text), for messages */
    int packaged;                       /* a packaged variant (its GUID says so): it needs its resources */
    void *variables;                    /* the model's generated variables struct */
    void *data;                         /* the model's workspace, owned by initialize/release */
};

/* Log categories as bits of FmuInstance.log_categories: OK messages, warnings (and discards), errors. */
enum { FMU_LOG_EVENTS = 1u, FMU_LOG_WARNINGS = 2u, FMU_LOG_ERRORS = 4u };
#define FMU_LOG_ALL (FMU_LOG_EVENTS | FMU_LOG_WARNINGS | FMU_LOG_ERRORS)
#define FMU_LOG_DEFAULT (FMU_LOG_WARNINGS | FMU_LOG_ERRORS)     /* loggingOn = fmi2False */

/* Each FMU defines exactly one model. */
extern const FmuModel FMU_MODEL;

/* printf-style message to the master's logger, formatted here (some masters do not format). */
void fmu_log(const FmuInstance *fmu, fmi2Status status, const char *category, const char *format, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;

/* "file:///a%20b/resources" -> "/a b/resources" (the scheme and "localhost" in any case; a plain
 * path as it is). NULL for NULL, "", another host or scheme, with *why saying so. Caller frees. */
char *fmu_uri_to_path(const char *uri, const char **why);

#endif
