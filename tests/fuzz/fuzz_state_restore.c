/* libFuzzer target: forged FMU states with a right checksum, on one FMU (linked in). Each input
 * builds a genuine state of an initialized instance that has run (the detector taught and ready,
 * its window wrapped around, in a configuration the input picks), rewrites values of it as the
 * input says (NaN, infinities, huge or negative numbers, odd integers, copied or flipped bytes,
 * mostly in the model's part), seals the checksum again so that the bytes pass it, and restores
 * the state. A state is refused with a message, or restores to an instance that steps like one that
 * ran: whatever the bytes, never a crash, an invalid access or a leak; after an fmi2OK step every
 * output is finite; and every state the instance then takes of itself restores again. */
#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "layer/fmu_internal.h"           /* fmu_state_seal, and the model's state size */
#include "fuzz_support.h"

static const FmuVariable *variable(const char *name)
{
    size_t i;
    for (i = 0; i < FMU_MODEL.n_variables; i++)
        if (strcmp(FMU_MODEL.variables[i].name, name) == 0)
            return &FMU_MODEL.variables[i];
    return NULL;
}

/* Sets a Real, Integer or Boolean input or parameter by name, if the model has one. */
static void set(fmi2Component c, const char *name, double value)
{
    const FmuVariable *v = variable(name);
    fmi2Real r = value;
    fmi2Integer i = (fmi2Integer)value;
    fmi2Boolean bo = value != 0.0;
    if (v == NULL || (v->causality != FMU_INPUT && v->causality != FMU_PARAMETER))
        return;
    if (v->type == FMU_REAL)
        fmi2SetReal(c, &v->vr, 1, &r);
    else if (v->type == FMU_INTEGER)
        fmi2SetInteger(c, &v->vr, 1, &i);
    else if (v->type == FMU_BOOLEAN)
        fmi2SetBoolean(c, &v->vr, 1, &bo);
}

/* The inputs of step s: smooth joint motions and torques (the detector's, the robot's references). */
static void set_inputs(fmi2Component c, int s, int teach)
{
    char name[48];
    int k;
    for (k = 1; k <= 7; k++) {
        double phase = 0.05 * s + 0.9 * k;
        snprintf(name, sizeof name, "joint[%d].q", k);
        set(c, name, 0.4 * sin(phase));
        snprintf(name, sizeof name, "joint[%d].tau", k);
        set(c, name, 3.0 * cos(1.3 * phase) + 0.1 * k);
        snprintf(name, sizeof name, "joint[%d].qRef", k);
        set(c, name, 0.1 * sin(phase));
    }
    set(c, "teach", teach);
}

/* An instance that has run: the detector with a window of 4, taught 10 samples and stepped on until
 * its window wrapped, in the matcher, lever mode and force mode that `variant` picks; the robot
 * stepped 6 times. */
static fmi2Component run_instance(fmi2CallbackFunctions *cb, unsigned variant)
{
    fmi2Component c = fmi2Instantiate("fuzz", fmi2CoSimulation, FMU_MODEL.guid, "file:///tmp/fuzz%20dir/", cb,
                                      fmi2False, fmi2False);
    int s;
    if (c == NULL)
        return NULL;
    fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
    fmi2EnterInitializationMode(c);
    set(c, "window", 4);
    set(c, "referenceCapacity", 16);
    set(c, "matcher", variant % 5);
    set(c, "lever.mode", variant / 5 % 3);
    set(c, "lever.min", 0.02);
    set(c, "force.mode", variant / 15 % 2);
    set(c, "velocity.sampleTime", 0.008);
    if (fmi2ExitInitializationMode(c) > fmi2Warning) {
        fmi2FreeInstance(c);
        return NULL;
    }
    for (s = 0; s < (variable("teach") != NULL ? 17 : 6); s++) {
        set_inputs(c, s, s < 10);
        fmi2DoStep(c, 0.008 * s, 0.008, fmi2False);
    }
    return c;
}

/* The serialized form of the instance's state now (malloc'ed, *size bytes), or NULL. */
static fmi2Byte *serialized(fmi2Component c, size_t *size)
{
    fmi2FMUstate state = NULL;
    fmi2Byte *bytes = NULL;
    *size = 0;
    if (fmi2GetFMUstate(c, &state) == fmi2OK && fmi2SerializedFMUstateSize(c, state, size) == fmi2OK &&
        (bytes = (fmi2Byte *)malloc(*size)) != NULL && fmi2SerializeFMUstate(c, state, bytes, *size) != fmi2OK) {
        free(bytes);
        bytes = NULL;
    }
    fmi2FreeFMUstate(c, &state);
    return bytes;
}

/* Restores serialized bytes; the status of fmi2SetFMUstate (fmi2Error if they do not deserialize). */
static fmi2Status restore(fmi2Component c, const fmi2Byte *bytes, size_t size)
{
    fmi2FMUstate state = NULL;
    fmi2Status status = fmi2DeSerializeFMUstate(c, bytes, size, &state);
    if (status == fmi2OK)
        status = fmi2SetFMUstate(c, state);
    fmi2FreeFMUstate(c, &state);
    return status;
}

/* What a forger writes: values no run gives, and the edges of the ones it does. */
static const double SPECIAL_DOUBLES[] = {NAN, -NAN, INFINITY, -INFINITY, 1e301, -1e301, 1e300, -1e300, DBL_MAX,
                                        -DBL_MAX, 5e-324, 0.0, -0.0, -1.0, 1.0, 0.5, 2.0, 1e-300, 3e300, -0.02};
static const int SPECIAL_INTS[] = {-1, 0, 1, 2, 3, 4, 5, 7, 8, 9, 10, 11, 15, 16, 17, 100, 1 << 20, INT32_MAX,
                                   INT32_MIN, -2};

/* Rewrites part of the state: a mutation is 5 bytes (what, where, offset low and high, a value). */
static void mutate(Bytes *b, unsigned char *bytes, size_t size, size_t model_at)
{
    unsigned what = take(b) % 5, where = take(b) % 8, offset = take(b), value;
    size_t base = where == 0 ? 0 : model_at, span = size - 4 - base, at;   /* mostly the model's part */
    offset |= take(b) << 8;
    value = take(b);
    if (span < 8)
        return;
    at = offset % span;
    switch (what) {
    case 0:                                   /* a byte flipped */
        bytes[base + at] ^= (unsigned char)(value | 1);
        break;
    case 1: {                                 /* a double, where the struct's doubles lie */
        double v = SPECIAL_DOUBLES[value % (sizeof SPECIAL_DOUBLES / sizeof SPECIAL_DOUBLES[0])];
        at = (at & ~(size_t)7) + 8 <= span ? at & ~(size_t)7 : span - 8;
        memcpy(bytes + base + at, &v, sizeof v);
        break;
    }
    case 2: {                                 /* an int, where the struct's ints lie */
        int v = SPECIAL_INTS[value % (sizeof SPECIAL_INTS / sizeof SPECIAL_INTS[0])];
        at &= ~(size_t)3;
        memcpy(bytes + base + at, &v, sizeof v);
        break;
    }
    case 3: {                                 /* an int made one more or less: indices just out of range */
        int v;
        at &= ~(size_t)3;
        memcpy(&v, bytes + base + at, sizeof v);
        v = (value & 1) ? (v == INT32_MAX ? v : v + 1) : (v == INT32_MIN ? v : v - 1);
        memcpy(bytes + base + at, &v, sizeof v);
        break;
    }
    default: {                                /* 8 bytes copied from elsewhere in the part */
        size_t from = ((size_t)value * 8) % span;
        at = at + 8 <= span ? at : span - 8;
        from = from + 8 <= span ? from : span - 8;
        memmove(bytes + base + at, bytes + base + from, 8);
        break;
    }
    }
}

/* After a step that returned fmi2OK, every output it writes is finite: all but those of joints
 * beyond nJoints (a fixed force direction's task force may be infinite: no channel matches it). */
static void check_outputs(fmi2Component c)
{
    const FmuVariable *joints = variable("nJoints");
    fmi2Integer n_joints = 7;
    size_t i;
    if (joints != NULL)
        fmi2GetInteger(c, &joints->vr, 1, &n_joints);
    for (i = 0; i < FMU_MODEL.n_variables; i++) {
        const FmuVariable *v = &FMU_MODEL.variables[i];
        fmi2Real r;
        int joint = 0;
        if (v->type != FMU_REAL || v->causality != FMU_OUTPUT || strcmp(v->name, "force.estimate") == 0 ||
            (sscanf(v->name, "joint[%d]", &joint) == 1 && joint > n_joints))
            continue;
        if (fmi2GetReal(c, &v->vr, 1, &r) != fmi2OK || !isfinite(r)) {
            fprintf(stderr, "output %s = %g after an fmi2OK step from a restored state\n", v->name, r);
            __builtin_trap();
        }
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    Bytes b = {data, size, 0};
    fmi2CallbackFunctions cb = {logger, NULL, NULL, NULL, NULL};
    fmi2Component c = run_instance(&cb, take(&b) % 30);
    unsigned char *bytes;
    size_t n, model_at, m, mutations;
    int s;
    if (c == NULL)
        return 0;
    bytes = (unsigned char *)serialized(c, &n);
    if (bytes == NULL || FMU_MODEL.state_size == NULL || ((FmuInstance *)c)->data == NULL) {
        free(bytes);
        fmi2FreeInstance(c);
        return 0;
    }
    model_at = n - 4 - FMU_MODEL.state_size((FmuInstance *)c);
    mutations = take(&b) % 12;
    for (m = 0; m < mutations; m++)
        mutate(&b, bytes, n, model_at);
    fmu_state_seal(bytes, n);                 /* a forger's checksum: the bytes pass it */
    if (restore(c, (const fmi2Byte *)bytes, n) <= fmi2Warning) {
        for (s = 0; s < 4; s++) {             /* accepted: it steps like an instance that ran */
            unsigned teach = take(&b);
            fmi2Status status;
            set_inputs(c, 17 + s, teach % 4 == 0);
            if (teach & 8)
                set(c, "teachAppend", 1);
            status = fmi2DoStep(c, 0.008 * (17 + s), 0.008, fmi2False);
            if (status == fmi2OK)
                check_outputs(c);
            if (status > fmi2Warning)
                break;
            if (s == 1) {                     /* and what it takes of itself restores */
                size_t again_size;
                fmi2Byte *again = serialized(c, &again_size);
                if (again == NULL || restore(c, again, again_size) != fmi2OK) {
                    fprintf(stderr, "a state the instance took of itself after a forged one does not restore\n");
                    __builtin_trap();
                }
                free(again);
            }
        }
    }
    free(bytes);
    fmi2FreeInstance(c);
    return 0;
}
