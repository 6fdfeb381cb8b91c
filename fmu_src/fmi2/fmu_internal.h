/* fmu_internal.h: what the files of the FMI layer share among themselves (not for models).
 *
 *   fmu_layer.c         lifecycle and dispatch: instantiate, the state machine, get/set, logging
 *   fmu_start_values.c  the packaged start values (resources/startValues.txt)
 *   fmu_state.c         FMU state: get/set/free, serialize/deserialize
 */
#ifndef FMU_INTERNAL_H
#define FMU_INTERNAL_H

#include "fmi2/fmu_layer.h"

#define fmu_check_state FMU_SYMBOL(fmu_check_state)
#define fmu_in_range FMU_SYMBOL(fmu_in_range)
#define fmu_free_strings FMU_SYMBOL(fmu_free_strings)
#define fmu_release_model FMU_SYMBOL(fmu_release_model)
#define fmu_apply_start_values FMU_SYMBOL(fmu_apply_start_values)
#define fmu_state_seal FMU_SYMBOL(fmu_state_seal)

/* Bit masks of FmuState for fmu_check_state. */
#define S_INST (1u << FMU_STATE_INSTANTIATED)
#define S_INIT (1u << FMU_STATE_INITIALIZATION)
#define S_STEP (1u << FMU_STATE_STEP_COMPLETE)
#define S_TERM (1u << FMU_STATE_TERMINATED)
#define S_ERR (1u << FMU_STATE_ERROR)

static inline FmuInstance *fmu_instance(fmi2Component c) { return (FmuInstance *)c; }

/* Where a variable's value lives in the instance's variables struct. */
static inline void *fmu_slot(const FmuInstance *fmu, const FmuVariable *v)
{
    return (char *)fmu->variables + v->offset;
}

/* 1 if fmu is not NULL and its state is one of allowed (S_* bits); else logs why, 0. */
int fmu_check_state(FmuInstance *fmu, const char *function, unsigned allowed);

/* 1 if value lies within v's min/max from the table, and is finite where the table says so; else
 * logs it (naming function), 0. */
int fmu_in_range(FmuInstance *fmu, const FmuVariable *v, double value, const char *function);

/* Frees every String variable (they read as "" afterwards). */
void fmu_free_strings(FmuInstance *fmu);

/* The model's release hook; fmu->data is NULL afterwards. */
void fmu_release_model(FmuInstance *fmu);

/* Applies resources/startValues.txt: a packaged variant's must be there, a plain FMU may have one.
 * Returns 0, or -1 after logging why. */
int fmu_apply_start_values(FmuInstance *fmu);

/* Writes the checksum of a serialized state (its last bytes, over all before them). */
void fmu_state_seal(unsigned char *bytes, size_t size);

#endif
