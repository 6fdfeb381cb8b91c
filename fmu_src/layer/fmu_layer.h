/* fmu_layer.h: the Co-Simulation layer shared by every FMU of the project, whatever its FMI version.
 *
 * The layer owns the FMI side: the instance state machine, logging through the master's callback,
 * get/set dispatch over a generated variable table, string storage, the resources folder and FMU
 * state. A model only says what it computes, through the hooks of one FmuModel it defines (FMU_MODEL).
 * Models never see an FMI type; they get an FmuInstance and their own variables struct.
 *
 * An FMU's binary links this layer with one front end, the functions of one FMI version over it:
 * fmi2/fmi2_functions.c (FMI 2.0) or fmi3/fmi3_functions.c (FMI 3.0). The same model sources and the
 * same variable table make both.
 */
#ifndef FMU_LAYER_H
#define FMU_LAYER_H

#include <stddef.h>
#include "layer/fmu_variable.h"

/* FMI 2.0's FMI2_FUNCTION_PREFIX: compiled with -DFMI2_FUNCTION_PREFIX=KaMdtwDetector_, the fmi2*
 * functions are KaMdtwDetector_fmi2Instantiate etc., so that several FMUs link statically into one
 * program (fmi2/fmi2_functions.c applies it to them). The layer's own external symbols (FMU_SYMBOL)
 * carry the prefix too: every FMU has a copy of the layer. */
#ifdef FMI2_FUNCTION_PREFIX
#define FMU_PASTE_(a, b) a##b
#define FMU_PASTE(a, b) FMU_PASTE_(a, b)
#define FMU_SYMBOL(name) FMU_PASTE(FMI2_FUNCTION_PREFIX, name)
#else
#define FMU_SYMBOL(name) name
#endif
#define FMU_MODEL FMU_SYMBOL(FMU_MODEL)
#define fmu_log FMU_SYMBOL(fmu_log)
#define fmu_uri_to_path FMU_SYMBOL(fmu_uri_to_path)
#define fmu_names FMU_SYMBOL(fmu_names)

/* The status of a call, with the values of both fmi2Status and fmi3Status (OK 0 ... Fatal 4). */
typedef enum { FMU_OK, FMU_WARNING, FMU_DISCARD, FMU_ERROR, FMU_FATAL } FmuStatus;

typedef enum {
    FMU_STATE_INSTANTIATED,
    FMU_STATE_INITIALIZATION,
    FMU_STATE_STEP_COMPLETE,            /* FMI 3.0: Step Mode */
    FMU_STATE_TERMINATED,
    FMU_STATE_ERROR
} FmuState;

typedef struct FmuInstance FmuInstance;

typedef struct {
    const char *model_identifier;
    const char *guid;                   /* FMI 3.0: the instantiationToken */
    const FmuVariable *variables;       /* sorted by value reference */
    size_t n_variables;
    size_t variables_size;              /* sizeof the generated variables struct */
    void (*set_start_values)(void *variables);
    /* At ExitInitializationMode: check the parameters, reserve all memory, set initial outputs. */
    FmuStatus (*initialize)(FmuInstance *fmu);
    /* One communication step from time t of length h; inputs are in the variables struct. */
    FmuStatus (*do_step)(FmuInstance *fmu, double t, double h);
    /* At Terminate, if initialized (may be NULL): finish what the simulation's end finishes. */
    FmuStatus (*terminate)(FmuInstance *fmu);
    /* Free what initialize reserved (also after a failed initialize); must accept data == NULL. */
    void (*release)(FmuInstance *fmu);
    /* FMU state of the model's workspace (data != NULL): its size, a snapshot of it, and a new
     * workspace rebuilt from a snapshot (fmu->data is NULL when called; set it, even on failure). */
    size_t (*state_size)(const FmuInstance *fmu);
    void (*state_save)(const FmuInstance *fmu, unsigned char *out);
    FmuStatus (*state_restore)(FmuInstance *fmu, const unsigned char *in, size_t size);
} FmuModel;

struct FmuInstance {
    const FmuModel *model;
    char *instance_name;
    void (*logger)(void);               /* the master's logger, of its FMI version's type (the front end's) */
    void *environment;                  /* the master's pointer, passed back to its logger */
    unsigned log_categories;            /* FMU_LOG_* of the categories on (SetDebugLogging) */
    FmuState state;
    double time;
    double start_time;
    char *resource_dir;                 /* local path of the resources folder, or NULL */
    const char *no_resources;           /* why resource_dir is NULL (a constant text), for messages */
    int packaged;                       /* a packaged variant (its GUID says so): it needs its resources */
    void *variables;                    /* the model's generated variables struct */
    void *data;                         /* the model's workspace, owned by initialize/release */
};

/* The names the FMI version linked in gives its functions and types, for messages. */
typedef struct {
    const char *terminate;              /* "fmi2Terminate" */
    const char *reset;                  /* "fmi2Reset" */
    const char *set_state;              /* "fmi2SetFMUstate" */
    const char *token;                  /* what the XML calls the binary's GUID: "GUID", "instantiationToken" */
    const char *types[4];               /* the FmuType names: "Real", "Integer", ... */
} FmuNames;

extern const FmuNames fmu_names;

/* Log categories as bits of FmuInstance.log_categories: OK messages, warnings (and discards), errors. */
enum { FMU_LOG_EVENTS = 1u, FMU_LOG_WARNINGS = 2u, FMU_LOG_ERRORS = 4u };
#define FMU_LOG_ALL (FMU_LOG_EVENTS | FMU_LOG_WARNINGS | FMU_LOG_ERRORS)
#define FMU_LOG_DEFAULT (FMU_LOG_WARNINGS | FMU_LOG_ERRORS)     /* loggingOn = false */

/* Each FMU defines exactly one model. */
extern const FmuModel FMU_MODEL;

/* printf-style message to the master's logger, formatted here (some masters do not format). */
void fmu_log(const FmuInstance *fmu, FmuStatus status, const char *category, const char *format, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;

/* FMI 2.0's fmuResourceLocation, a URI, as a local path (FMI 3.0's resourcePath is one already):
 * "file:///a%20b/resources" -> "/a b/resources" (the scheme and "localhost" in any case; a plain
 * path as it is). NULL for NULL, "", another host or scheme, with *why saying so. Caller frees. */
char *fmu_uri_to_path(const char *uri, const char **why);

#endif
