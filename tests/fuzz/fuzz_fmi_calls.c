/* libFuzzer target: arbitrary sequences of FMI 2.0 calls and values on one FMU (linked in), picked
 * by the input bytes. Value references come from the FMU's own variable table, with some unknown
 * ones mixed in. Whatever the order and values, every call must return a status and leave the
 * instance usable or in error: never a crash, an invalid access or a leak. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "layer/fmu_internal.h"           /* fmu_state_seal: forged states with a valid checksum */
#include "fuzz_support.h"

static double take_double(Bytes *b)
{
    static const double special[] = {0.0, 1.0, -1.0, 1e-300, 1e300, 0.5, 100.0, -0.001};
    unsigned kind = take(b);
    if (kind < 200)
        return special[kind % 8] * (1 + (int)take(b)) / 16.0;
    if (kind < 230) {                         /* raw bits: NaN, Inf, denormals */
        double v;
        uint8_t raw[8];
        size_t i;
        for (i = 0; i < 8; i++)
            raw[i] = (uint8_t)take(b);
        memcpy(&v, raw, sizeof v);
        return v;
    }
    return kind % 2 ? (double)(1.0 / 0.0) : (double)(0.0 / 0.0) * 0.0 + (kind & 4 ? -1e308 : 1e308);
}

static fmi2ValueReference pick_vr(Bytes *b, FmuType *type)
{
    unsigned i = take(b) | (take(b) << 8);
    if (i % 17 == 16) {
        *type = (FmuType)(take(b) % 4);
        return 100000u + i;                   /* unknown */
    }
    i %= (unsigned)FMU_MODEL.n_variables;
    *type = FMU_MODEL.variables[i].type;
    return FMU_MODEL.variables[i].vr;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    Bytes b = {data, size, 0};
    fmi2CallbackFunctions cb = {logger, NULL, NULL, NULL, NULL};
    fmi2Component c = NULL;
    fmi2FMUstate state = NULL;
    double t = 0.0;
    int ops = 0;
    while (b.at < b.size && ops++ < 400) {
        unsigned op = take(&b) % 16;
        FmuType type;
        fmi2ValueReference vr;
        if (c == NULL) {
            c = fmi2Instantiate("fuzz", fmi2CoSimulation, op == 15 ? "{bad}" : FMU_MODEL.guid, "file:///tmp/fuzz%20dir/",
                                &cb, fmi2False, (fmi2Boolean)(op & 1));
            if (c == NULL)
                continue;
        }
        switch (op) {
        case 0: fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0); break;
        case 1: fmi2EnterInitializationMode(c); break;
        case 2: fmi2ExitInitializationMode(c); break;
        case 3: case 4: {
            double h = (take(&b) % 32) * 0.001;
            fmi2DoStep(c, t, h, fmi2False);
            t += h;
            break;
        }
        case 5: case 6: {                     /* set a value of the variable's type (or a wrong one) */
            vr = pick_vr(&b, &type);
            if (take(&b) % 8 == 0)
                type = (FmuType)((type + 1) % 4);
            if (type == FMU_REAL) { fmi2Real v = take_double(&b); fmi2SetReal(c, &vr, 1, &v); }
            else if (type == FMU_INTEGER) { fmi2Integer v = (fmi2Integer)(take(&b) | (take(&b) << 8)) - 1000; fmi2SetInteger(c, &vr, 1, &v); }
            else if (type == FMU_BOOLEAN) { fmi2Boolean v = (fmi2Boolean)(take(&b) % 3); fmi2SetBoolean(c, &vr, 1, &v); }
            else {
                char s[24];
                unsigned i, n = take(&b) % sizeof s;
                for (i = 0; i < n; i++)
                    s[i] = (char)(take(&b) % 94 + 32);
                s[n] = '\0';
                { fmi2String v = s; fmi2SetString(c, &vr, 1, &v); }
            }
            break;
        }
        case 7: {                             /* get a handful of values */
            fmi2Real r; fmi2Integer i; fmi2Boolean bo; fmi2String s;
            vr = pick_vr(&b, &type);
            fmi2GetReal(c, &vr, 1, &r);
            fmi2GetInteger(c, &vr, 1, &i);
            fmi2GetBoolean(c, &vr, 1, &bo);
            fmi2GetString(c, &vr, 1, &s);
            fmi2GetReal(c, NULL, 1, &r);      /* NULL arrays */
            break;
        }
        case 8: fmi2GetFMUstate(c, &state); break;
        case 9: if (state) fmi2SetFMUstate(c, state); break;
        case 10: {
            size_t n = 0;
            if (state && fmi2SerializedFMUstateSize(c, state, &n) == fmi2OK && n > 0) {
                fmi2Byte *bytes = (fmi2Byte *)malloc(n);
                fmi2FMUstate copy = NULL;
                fmi2SerializeFMUstate(c, state, bytes, n);
                if (n > 8) {                                      /* sometimes corrupt it */
                    fmi2Byte flip = (fmi2Byte)take(&b);           /* in this order: inputs mean one thing */
                    size_t at = take(&b) % n;
                    bytes[at] ^= flip;
                    if ((flip & 1) == 0)      /* resealed: a forged state, for the checks beyond the checksum */
                        fmu_state_seal((unsigned char *)bytes, n);
                }
                fmi2DeSerializeFMUstate(c, bytes, n - (take(&b) % 2), &copy);
                if (copy) {
                    fmi2SetFMUstate(c, copy);
                    fmi2FreeFMUstate(c, &copy);
                }
                free(bytes);
            }
            break;
        }
        case 11: fmi2Terminate(c); break;
        case 12: fmi2Reset(c); t = 0.0; break;
        case 13: fmi2SetDebugLogging(c, (fmi2Boolean)(take(&b) & 1), 0, NULL); break;
        case 14: fmi2FreeFMUstate(c, &state); break;
        default: fmi2FreeInstance(c); c = NULL; break;
        }
    }
    fmi2FreeFMUstate(c, &state);
    fmi2FreeInstance(c);
    return 0;
}
