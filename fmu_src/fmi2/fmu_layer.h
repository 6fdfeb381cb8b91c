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
    int logging_on;
    int log_events;
    FmuState state;
    double time;
    double start_time;
    char *resource_dir;                 /* decoded local path of the resources folder, or NULL */
    void *variables;                    /* the model's generated variables struct */
    void *data;                         /* the model's workspace, owned by initialize/release */
};

/* Each FMU defines exactly one model. */
extern const FmuModel FMU_MODEL;

/* printf-style message to the master's logger, formatted here (some masters do not format). */
void fmu_log(const FmuInstance *fmu, fmi2Status status, const char *category, const char *format, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;

/* "file:///a%20b/resources" -> "/a b/resources"; NULL for a non-local URI. Caller frees. */
char *fmu_uri_to_path(const char *uri);

#endif
