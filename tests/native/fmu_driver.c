/* fmu_driver.c: a minimal FMI 2.0 CS importer in C, for memcheck runs of the FMU binaries.
 *
 *   fmu_driver detector|robot BINARY.so GUID RESOURCE_URI CYCLES STEPS [REFERENCE_OUT]
 *
 * Runs CYCLES instantiate/initialize/step/free cycles, then one long run of STEPS steps (teach and
 * monitor with non-finite samples, FMU state round trips, a reset and a second initialization)
 * and exits 0 if every call returned what was expected. Value references come from the FMUs' own
 * generated headers (their sources/ folders). */
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "KaMdtwDetector_variables.h"
#include "RobotDynamics_variables.h"

static int errors_logged;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    (void)env; (void)name; (void)category; (void)message;
    if (status >= fmi2Error)
        errors_logged++;
}

#define LOAD(name) name##TYPE *name = (name##TYPE *)dlsym(lib, #name)
#define EXPECT(cond) do { if (!(cond)) { fprintf(stderr, "line %d: %s\n", __LINE__, #cond); exit(2); } } while (0)

int main(int argc, char **argv)
{
    void *lib;
    int detector, cycles, steps, c, s, k;
    fmi2CallbackFunctions cb = {logger, NULL, NULL, NULL, NULL};
    if (argc < 7) {
        fprintf(stderr, "usage: fmu_driver detector|robot BINARY GUID RESOURCE_URI CYCLES STEPS [REFERENCE_OUT]\n");
        return 64;
    }
    detector = strcmp(argv[1], "detector") == 0;
    cycles = atoi(argv[5]);
    steps = atoi(argv[6]);
    lib = dlopen(argv[2], RTLD_NOW | RTLD_LOCAL);
    EXPECT(lib != NULL);
    {
        LOAD(fmi2Instantiate); LOAD(fmi2FreeInstance); LOAD(fmi2SetupExperiment); LOAD(fmi2EnterInitializationMode);
        LOAD(fmi2ExitInitializationMode); LOAD(fmi2DoStep); LOAD(fmi2Terminate); LOAD(fmi2Reset);
        LOAD(fmi2SetReal); LOAD(fmi2GetReal); LOAD(fmi2SetInteger); LOAD(fmi2SetBoolean); LOAD(fmi2SetString);
        LOAD(fmi2GetFMUstate); LOAD(fmi2SetFMUstate); LOAD(fmi2FreeFMUstate); LOAD(fmi2SerializedFMUstateSize);
        LOAD(fmi2SerializeFMUstate); LOAD(fmi2DeSerializeFMUstate);
        fmi2ValueReference q_vr[6], tau_vr[6], out_vr[6];
        for (k = 0; k < 6; k++) {
            q_vr[k] = detector ? KAMDTWDETECTOR_VR_joint_q + k : ROBOTDYNAMICS_VR_joint_qRef + k;
            tau_vr[k] = detector ? KAMDTWDETECTOR_VR_joint_tau + k : ROBOTDYNAMICS_VR_joint_qdRef + k;
            out_vr[k] = detector ? KAMDTWDETECTOR_VR_joint_cost + k : ROBOTDYNAMICS_VR_joint_tau + k;
        }
        for (c = 0; c < cycles; c++) {       /* instantiate/free cycles, some with a failed init */
            fmi2Component m = fmi2Instantiate("cycle", fmi2CoSimulation, argv[3], argv[4], &cb, fmi2False, fmi2False);
            fmi2Real out[6];
            EXPECT(m != NULL);
            EXPECT(fmi2SetupExperiment(m, fmi2False, 0, 0, fmi2False, 0) == fmi2OK);
            EXPECT(fmi2EnterInitializationMode(m) == fmi2OK);
            if (c % 10 == 9) {              /* invalid parameters: refused, or initialization fails cleanly */
                fmi2ValueReference vr = detector ? KAMDTWDETECTOR_VR_window : ROBOTDYNAMICS_VR_nJoints;
                fmi2Integer bad = detector ? 1 : 9;
                fmi2ValueReference zero_vr[3];
                fmi2Real zeros[3] = {0.0, 0.0, 0.0};
                for (k = 0; k < 3; k++)
                    zero_vr[k] = detector ? KAMDTWDETECTOR_VR_force_x + k
                                          : ROBOTDYNAMICS_VR_joint_axis_x + 10 * k + 1;   /* joint 2's axis */
                EXPECT(fmi2SetInteger(m, &vr, 1, &bad) == fmi2Error);               /* outside the table's range */
                EXPECT(fmi2SetReal(m, zero_vr, 3, zeros) == fmi2OK);
                EXPECT(fmi2ExitInitializationMode(m) == fmi2Error);                  /* zero direction / axis */
            } else {
                fmi2ValueReference sv = KAMDTWDETECTOR_VR_referenceFile, mv = KAMDTWDETECTOR_VR_matcher;
                fmi2Status expected = fmi2OK;
                if (detector) {
                    fmi2String empty = "";
                    EXPECT(fmi2SetString(m, &sv, 1, &empty) == fmi2OK);
                }
                if (detector && c % 10 == 4) {  /* the AVX-512 strips: where this CPU (as seen) lacks them, a warning */
                    fmi2Integer strips = 3;
                    __builtin_cpu_init();
                    if (!(__builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq")))
                        expected = fmi2Warning;
                    EXPECT(fmi2SetInteger(m, &mv, 1, &strips) == fmi2OK);
                }
                EXPECT(fmi2ExitInitializationMode(m) == expected);
                for (s = 0; s < 3; s++)
                    EXPECT(fmi2DoStep(m, s * 0.008, 0.008, fmi2True) == fmi2OK);
                EXPECT(fmi2GetReal(m, out_vr, 6, out) == fmi2OK);
                EXPECT(fmi2Terminate(m) == fmi2OK);
            }
            fmi2FreeInstance(m);
        }
        {                                   /* the long run */
            fmi2Component m = fmi2Instantiate("long", fmi2CoSimulation, argv[3], argv[4], &cb, fmi2False, fmi2True);
            fmi2FMUstate state = NULL, copy = NULL;
            fmi2Real q[6], tau[6], out[6];
            size_t size;
            fmi2Byte *bytes;
            int round;
            EXPECT(m != NULL);
            for (round = 0; round < 2; round++) {
                EXPECT(fmi2SetupExperiment(m, fmi2False, 0, 0, fmi2False, 0) == fmi2OK);
                EXPECT(fmi2EnterInitializationMode(m) == fmi2OK);
                if (detector) {
                    fmi2ValueReference vr = KAMDTWDETECTOR_VR_window, sv = KAMDTWDETECTOR_VR_referenceOutputFile,
                                       rv = KAMDTWDETECTOR_VR_referenceFile;
                    fmi2Integer window = 20;
                    fmi2String out_file = argc > 7 ? argv[7] : "";
                    EXPECT(fmi2SetInteger(m, &vr, 1, &window) == fmi2OK);
                    if (round == 0)
                        EXPECT(fmi2SetString(m, &sv, 1, &out_file) == fmi2OK);
                    else if (argc > 7)
                        EXPECT(fmi2SetString(m, &rv, 1, &out_file) == fmi2OK);   /* load what round 0 taught */
                    if (round == 1) {           /* the default for a load: the task force's channel too */
                        fmi2ValueReference modes[2] = {KAMDTWDETECTOR_VR_lever_mode, KAMDTWDETECTOR_VR_force_mode};
                        fmi2Integer values[2] = {2, 1};
                        EXPECT(fmi2SetInteger(m, modes, 2, values) == fmi2OK);
                    }
                } else {
                    fmi2ValueReference vr = ROBOTDYNAMICS_VR_noise_torque;
                    fmi2Real noise = 0.05;
                    EXPECT(fmi2SetReal(m, &vr, 1, &noise) == fmi2OK);
                }
                EXPECT(fmi2ExitInitializationMode(m) == fmi2OK);
                for (s = 0; s < steps; s++) {
                    fmi2ValueReference teach_vr = KAMDTWDETECTOR_VR_teach, attach_vr = ROBOTDYNAMICS_VR_payload_attached;
                    fmi2Boolean flag = s < steps / 2;
                    fmi2Status expect = fmi2OK;
                    for (k = 0; k < 6; k++) {
                        q[k] = 0.3 * sin(0.01 * s + k);
                        tau[k] = detector ? 2.0 * cos(0.02 * s * (k + 1)) : 0.003 * cos(0.01 * s + k);
                    }
                    if (detector && s % 97 == 50) {
                        tau[s % 6] = NAN;             /* rejected with a warning */
                        expect = fmi2Warning;
                    }
                    EXPECT(fmi2SetReal(m, q_vr, 6, q) == fmi2OK);
                    EXPECT(fmi2SetReal(m, tau_vr, 6, tau) == fmi2OK);
                    EXPECT(fmi2SetBoolean(m, detector ? &teach_vr : &attach_vr, 1, &flag) == fmi2OK);
                    EXPECT(fmi2DoStep(m, s * 0.008, 0.008, fmi2False) == expect ||
                           (detector && s == steps / 2));         /* end of teach may warn */
                    EXPECT(fmi2GetReal(m, out_vr, 6, out) == fmi2OK);
                    if (s % 50 == 25) {                           /* state round trips */
                        EXPECT(fmi2GetFMUstate(m, &state) == fmi2OK);
                        EXPECT(fmi2SerializedFMUstateSize(m, state, &size) == fmi2OK);
                        bytes = (fmi2Byte *)malloc(size);
                        EXPECT(fmi2SerializeFMUstate(m, state, bytes, size) == fmi2OK);
                        EXPECT(fmi2DeSerializeFMUstate(m, bytes, size, &copy) == fmi2OK);
                        EXPECT(fmi2SetFMUstate(m, copy) == fmi2OK);
                        EXPECT(fmi2DeSerializeFMUstate(m, bytes, size / 2, &copy) == fmi2Error);
                        free(bytes);
                    }
                }
                EXPECT(fmi2Terminate(m) == fmi2OK);
                EXPECT(fmi2Reset(m) == fmi2OK);
            }
            EXPECT(fmi2FreeFMUstate(m, &state) == fmi2OK);
            EXPECT(fmi2FreeFMUstate(m, &copy) == fmi2OK);
            fmi2FreeInstance(m);
        }
    }
    dlclose(lib);
    printf("ok: %d cycles, %d steps, %d errors logged\n", cycles, steps, errors_logged);
    return 0;
}
