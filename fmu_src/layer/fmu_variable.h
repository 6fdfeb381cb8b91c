/* fmu_variable.h: how a generated variable table describes one scalar variable to the FMI layer. */
#ifndef FMU_VARIABLE_H
#define FMU_VARIABLE_H

#include <stddef.h>

/* FMI 3.0's independent variable, time: this value reference in every FMU, never one of a table's
 * variables (modelDescription/generate.py, TIME_VR). */
#define FMU_TIME_VR 0u

typedef enum { FMU_REAL, FMU_INTEGER, FMU_BOOLEAN, FMU_STRING } FmuType;
typedef enum { FMU_PARAMETER, FMU_CALCULATED_PARAMETER, FMU_INPUT, FMU_OUTPUT, FMU_LOCAL } FmuCausality;
typedef enum { FMU_CONSTANT, FMU_FIXED, FMU_TUNABLE, FMU_DISCRETE, FMU_CONTINUOUS } FmuVariability;

typedef struct {
    unsigned int vr;            /* value reference */
    FmuType type;
    FmuCausality causality;
    FmuVariability variability;
    size_t offset;              /* byte offset of the value in the model's variables struct */
    const char *name;           /* for messages */
    int has_min, has_max;       /* the table's min/max (Real, Integer), enforced on every set */
    double min, max;
    int finite;                 /* a Real that refuses NaN and +-inf on every set (the table's 'finite') */
} FmuVariable;

#endif
