/* fmu_internal.h: what the files of the layer and its FMI front ends share among themselves (not for
 * models).
 *
 *   layer/fmu_layer.c         lifecycle and dispatch: the state machine, get/set checks, logging
 *   layer/fmu_start_values.c  the packaged start values (resources/startValues.txt)
 *   layer/fmu_state.c         FMU state: get/set/free, serialize/deserialize
 *   fmi2/fmi2_functions.c     the FMI 2.0 functions over them (one front end per binary)
 *   fmi3/fmi3_functions.c     the FMI 3.0 functions over them
 *
 * A front end defines fmu_names and fmu_emit; every function here takes the name of the FMI
 * function it serves (`function`) for its messages.
 */
#ifndef FMU_INTERNAL_H
#define FMU_INTERNAL_H

#include "layer/fmu_layer.h"

#define fmu_emit FMU_SYMBOL(fmu_emit)
#define fmu_check_state FMU_SYMBOL(fmu_check_state)
#define fmu_in_range FMU_SYMBOL(fmu_in_range)
#define fmu_lookup FMU_SYMBOL(fmu_lookup)
#define fmu_find_variable FMU_SYMBOL(fmu_find_variable)
#define fmu_may_set FMU_SYMBOL(fmu_may_set)
#define fmu_begin_access FMU_SYMBOL(fmu_begin_access)
#define fmu_set_string FMU_SYMBOL(fmu_set_string)
#define fmu_free_strings FMU_SYMBOL(fmu_free_strings)
#define fmu_release_model FMU_SYMBOL(fmu_release_model)
#define fmu_apply_start_values FMU_SYMBOL(fmu_apply_start_values)
#define fmu_instantiate FMU_SYMBOL(fmu_instantiate)
#define fmu_free_instance FMU_SYMBOL(fmu_free_instance)
#define fmu_set_debug_logging FMU_SYMBOL(fmu_set_debug_logging)
#define fmu_enter_initialization FMU_SYMBOL(fmu_enter_initialization)
#define fmu_exit_initialization FMU_SYMBOL(fmu_exit_initialization)
#define fmu_terminate FMU_SYMBOL(fmu_terminate)
#define fmu_reset FMU_SYMBOL(fmu_reset)
#define fmu_do_step FMU_SYMBOL(fmu_do_step)
#define fmu_state_get FMU_SYMBOL(fmu_state_get)
#define fmu_state_set FMU_SYMBOL(fmu_state_set)
#define fmu_state_free FMU_SYMBOL(fmu_state_free)
#define fmu_state_size FMU_SYMBOL(fmu_state_size)
#define fmu_state_serialize FMU_SYMBOL(fmu_state_serialize)
#define fmu_state_deserialize FMU_SYMBOL(fmu_state_deserialize)
#define fmu_state_seal FMU_SYMBOL(fmu_state_seal)

/* Bit masks of FmuState for fmu_check_state. */
#define S_INST (1u << FMU_STATE_INSTANTIATED)
#define S_INIT (1u << FMU_STATE_INITIALIZATION)
#define S_STEP (1u << FMU_STATE_STEP_COMPLETE)
#define S_TERM (1u << FMU_STATE_TERMINATED)
#define S_ERR (1u << FMU_STATE_ERROR)
#define S_ANY (S_INST | S_INIT | S_STEP | S_TERM | S_ERR)

/* Where a variable's value lives in the instance's variables struct. */
static inline void *fmu_slot(const FmuInstance *fmu, const FmuVariable *v)
{
    return (char *)fmu->variables + v->offset;
}

/* The front end's: passes a formatted message to the master's logger (fmu->logger, of its type). */
void fmu_emit(const FmuInstance *fmu, FmuStatus status, const char *category, const char *message);

/* 1 if fmu is not NULL and its state is one of allowed (S_* bits); else logs why, 0. */
int fmu_check_state(FmuInstance *fmu, const char *function, unsigned allowed);

/* 1 if value lies within v's min/max from the table, and is finite where the table says so; else
 * logs it (naming function), 0. */
int fmu_in_range(FmuInstance *fmu, const FmuVariable *v, double value, const char *function);

/* The model's variable of value reference vr, or NULL. */
const FmuVariable *fmu_find_variable(const FmuModel *model, unsigned int vr);

/* The variable for vr if it exists and has the type; else logs why and returns NULL. */
const FmuVariable *fmu_lookup(FmuInstance *fmu, unsigned int vr, FmuType type, const char *function);

/* 1 if v may be set in the instance's state (FMI's rules); else logs why, 0. */
int fmu_may_set(FmuInstance *fmu, const FmuVariable *v, const char *function);

/* The checks every get/set call starts with: a valid instance in an allowed state, and arrays. */
int fmu_begin_access(FmuInstance *fmu, const char *function, unsigned allowed, size_t nvr, const void *vr,
                     const void *value);

/* Stores a copy of value (NULL: "") in the String variable v; FMU_ERROR (logged) without memory. */
FmuStatus fmu_set_string(FmuInstance *fmu, const FmuVariable *v, const char *value, const char *function);

/* Frees every String variable (they read as "" afterwards). */
void fmu_free_strings(FmuInstance *fmu);

/* The model's release hook; fmu->data is NULL afterwards. */
void fmu_release_model(FmuInstance *fmu);

/* Applies resources/startValues.txt: a packaged variant's must be there, a plain FMU may have one.
 * Returns 0, or -1 after logging why. */
int fmu_apply_start_values(FmuInstance *fmu);

/* A new instance of FMU_MODEL for the GUID (instantiation token) given, from probe (instance_name,
 * logger, environment and log_categories set, the rest zero), with the resources folder resource_dir
 * (taken over; NULL: none, because of no_resources) that the master gave as resource_location; NULL
 * after logging why. */
FmuInstance *fmu_instantiate(const FmuInstance *probe, const char *guid, char *resource_dir, const char *no_resources,
                             const char *resource_location);
void fmu_free_instance(FmuInstance *fmu);

/* The lifecycle, each the FMI function of that name (function) minus its version's arguments. */
FmuStatus fmu_set_debug_logging(FmuInstance *fmu, int logging_on, size_t n_categories, const char *const categories[],
                                const char *function);
FmuStatus fmu_enter_initialization(FmuInstance *fmu, double start_time, const char *function);
FmuStatus fmu_exit_initialization(FmuInstance *fmu, const char *function);
FmuStatus fmu_terminate(FmuInstance *fmu, const char *function);
FmuStatus fmu_reset(FmuInstance *fmu);
FmuStatus fmu_do_step(FmuInstance *fmu, double t, double h, const char *function);

/* FMU state (layer/fmu_state.c): an opaque block the front end hands out as its FMUstate. */
FmuStatus fmu_state_get(FmuInstance *fmu, void **state, const char *function);
FmuStatus fmu_state_set(FmuInstance *fmu, const void *state, const char *function);
void fmu_state_free(void **state);
FmuStatus fmu_state_size(FmuInstance *fmu, const void *state, size_t *size, const char *function);
FmuStatus fmu_state_serialize(FmuInstance *fmu, const void *state, unsigned char *bytes, size_t size,
                              const char *function);
FmuStatus fmu_state_deserialize(FmuInstance *fmu, const unsigned char *bytes, size_t size, void **state,
                                const char *function);

/* Writes the checksum of a serialized state (its last bytes, over all before them). */
void fmu_state_seal(unsigned char *bytes, size_t size);

#endif
