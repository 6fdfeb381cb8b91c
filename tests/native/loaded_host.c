/* loaded_host.c: a master that loads both FMUs' shared libraries at run time, as an importer does
 * (LoadLibrary/GetProcAddress on Windows, dlopen/dlsym elsewhere), and runs a fixed co-simulation.
 *
 *   loaded_host DETECTOR_LIBRARY ROBOT_LIBRARY STEPS
 *
 * Steps the robot and the detector in turns (the robot's q and tau feed the detector, teach for
 * the first half; the sequence of two_fmus_host.c, with a bump on the detector's torques in the
 * second half, so that its costs and matches are the signal's, not rounding noise) and prints every output it reads as "name value",
 * Reals as C99 hex floats (%a: exact, whatever the C library's decimal printing), Integers in
 * decimal. Built for win64 and run under Wine, and for linux64, the test compares the two runs. */
#include <stdio.h>
#include <stdlib.h>

#ifdef _WIN32
#include <windows.h>
typedef HMODULE Library;
static Library open_library(const char *path) { return LoadLibraryA(path); }
static void *symbol(Library lib, const char *name) { return (void *)GetProcAddress(lib, name); }
static void close_library(Library lib) { FreeLibrary(lib); }
#else
#include <dlfcn.h>
typedef void *Library;
static Library open_library(const char *path) { return dlopen(path, RTLD_NOW | RTLD_LOCAL); }
static void *symbol(Library lib, const char *name) { return dlsym(lib, name); }
static void close_library(Library lib) { dlclose(lib); }
#endif

#include "fmi2Functions.h"
#include "KaMdtwDetector_variables.h"
#include "RobotDynamics_variables.h"

#define EXPECT(cond) do { if (!(cond)) { fprintf(stderr, "line %d: %s\n", __LINE__, #cond); exit(2); } } while (0)
#define N 6

typedef struct {
    Library lib;
    fmi2InstantiateTYPE *instantiate;
    fmi2FreeInstanceTYPE *free_instance;
    fmi2SetupExperimentTYPE *setup;
    fmi2EnterInitializationModeTYPE *enter_init;
    fmi2ExitInitializationModeTYPE *exit_init;
    fmi2DoStepTYPE *do_step;
    fmi2TerminateTYPE *terminate;
    fmi2SetRealTYPE *set_real;
    fmi2GetRealTYPE *get_real;
    fmi2SetIntegerTYPE *set_integer;
    fmi2GetIntegerTYPE *get_integer;
    fmi2SetBooleanTYPE *set_boolean;
} Api;

static void *must(Library lib, const char *name)
{
    void *f = symbol(lib, name);
    if (f == NULL) {
        fprintf(stderr, "%s is not exported\n", name);
        exit(3);
    }
    return f;
}

/* Object and function pointers convert through void * as every POSIX and Windows ABI allows. */
#define LOAD(api, name) *(void **)&(api).name = must((api).lib, fmi2_##name)
#define fmi2_instantiate "fmi2Instantiate"
#define fmi2_free_instance "fmi2FreeInstance"
#define fmi2_setup "fmi2SetupExperiment"
#define fmi2_enter_init "fmi2EnterInitializationMode"
#define fmi2_exit_init "fmi2ExitInitializationMode"
#define fmi2_do_step "fmi2DoStep"
#define fmi2_terminate "fmi2Terminate"
#define fmi2_set_real "fmi2SetReal"
#define fmi2_get_real "fmi2GetReal"
#define fmi2_set_integer "fmi2SetInteger"
#define fmi2_get_integer "fmi2GetInteger"
#define fmi2_set_boolean "fmi2SetBoolean"

static Api load(const char *path)
{
    Api api;
    api.lib = open_library(path);
    if (api.lib == NULL) {
        fprintf(stderr, "cannot load %s\n", path);
        exit(3);
    }
    LOAD(api, instantiate); LOAD(api, free_instance); LOAD(api, setup); LOAD(api, enter_init);
    LOAD(api, exit_init); LOAD(api, do_step); LOAD(api, terminate); LOAD(api, set_real); LOAD(api, get_real);
    LOAD(api, set_integer); LOAD(api, get_integer); LOAD(api, set_boolean);
    return api;
}

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    (void)env; (void)category;
    if (status != fmi2OK)
        fprintf(stderr, "%s: %s\n", name, message);
}

/* A plain FMU needs no resources: fmuResourceLocation is NULL. */
static fmi2Component start(const Api *api, const char *name, const char *guid)
{
    static fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = api->instantiate(name, fmi2CoSimulation, guid, NULL, &cb, fmi2False, fmi2False);
    EXPECT(c != NULL);
    EXPECT(api->setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) == fmi2OK);
    EXPECT(api->enter_init(c) == fmi2OK);
    return c;
}

static void print_joints(const Api *api, fmi2Component c, const char *name, fmi2ValueReference first, int integer)
{
    fmi2ValueReference vr[N];
    fmi2Real real[N];
    fmi2Integer whole[N];
    int k;
    for (k = 0; k < N; k++)
        vr[k] = first + (fmi2ValueReference)k;
    EXPECT(integer ? api->get_integer(c, vr, N, whole) == fmi2OK : api->get_real(c, vr, N, real) == fmi2OK);
    for (k = 0; k < N; k++) {
        if (integer)
            printf("joint[%d].%s %d\n", k + 1, name, whole[k]);
        else
            printf("joint[%d].%s %a\n", k + 1, name, real[k]);
    }
}

int main(int argc, char **argv)
{
    Api detector, robot;
    fmi2Component det, rob;
    fmi2ValueReference q_ref[N], q_in[N], tau_in[N], nominal_in[N], q_out[N], tau_out[N], nominal_out[N];
    fmi2ValueReference window_vr = KAMDTWDETECTOR_VR_window, teach_vr = KAMDTWDETECTOR_VR_teach;
    fmi2ValueReference length_vr = KAMDTWDETECTOR_VR_referenceLength;
    fmi2Integer window = 10, length;
    int steps, s, k;
    if (argc < 4) {
        fprintf(stderr, "usage: loaded_host DETECTOR_LIBRARY ROBOT_LIBRARY STEPS\n");
        return 64;
    }
    detector = load(argv[1]);
    robot = load(argv[2]);
    steps = atoi(argv[3]);
    for (k = 0; k < N; k++) {
        q_ref[k] = ROBOTDYNAMICS_VR_joint_qRef + k;
        q_out[k] = ROBOTDYNAMICS_VR_joint_q + k;
        tau_out[k] = ROBOTDYNAMICS_VR_joint_tau + k;
        nominal_out[k] = ROBOTDYNAMICS_VR_joint_tauNominal + k;
        q_in[k] = KAMDTWDETECTOR_VR_joint_q + k;
        tau_in[k] = KAMDTWDETECTOR_VR_joint_tau + k;
        nominal_in[k] = KAMDTWDETECTOR_VR_joint_tauNominal + k;
    }
    det = start(&detector, "detector", KAMDTWDETECTOR_GUID);
    rob = start(&robot, "robot", ROBOTDYNAMICS_GUID);
    EXPECT(detector.set_integer(det, &window_vr, 1, &window) == fmi2OK);
    EXPECT(detector.exit_init(det) == fmi2OK);
    EXPECT(robot.exit_init(rob) == fmi2OK);
    for (s = 0; s < steps; s++) {
        fmi2Real ref[N], q[N], tau[N], nominal[N];
        fmi2Boolean teach = s < steps / 2;
        for (k = 0; k < N; k++)
            ref[k] = 0.3 * (k + 1) / N * (1.0 - (double)((s % 40) - 20) * ((s % 40) - 20) / 400.0);
        EXPECT(robot.set_real(rob, q_ref, N, ref) == fmi2OK);
        EXPECT(robot.do_step(rob, s * 0.008, 0.008, fmi2True) == fmi2OK);
        EXPECT(robot.get_real(rob, q_out, N, q) == fmi2OK);
        EXPECT(robot.get_real(rob, tau_out, N, tau) == fmi2OK);
        EXPECT(robot.get_real(rob, nominal_out, N, nominal) == fmi2OK);
        if (s >= steps - 6)
            for (k = 0; k < N; k++)
                tau[k] += 0.2 * (k + 1);
        EXPECT(detector.set_real(det, q_in, N, q) == fmi2OK);
        EXPECT(detector.set_real(det, tau_in, N, tau) == fmi2OK);
        EXPECT(detector.set_real(det, nominal_in, N, nominal) == fmi2OK);
        EXPECT(detector.set_boolean(det, &teach_vr, 1, &teach) == fmi2OK);
        EXPECT(detector.do_step(det, s * 0.008, 0.008, fmi2True) <= fmi2Warning);
    }
    print_joints(&robot, rob, "q", ROBOTDYNAMICS_VR_joint_q, 0);
    print_joints(&robot, rob, "tau", ROBOTDYNAMICS_VR_joint_tau, 0);
    print_joints(&robot, rob, "tauNominal", ROBOTDYNAMICS_VR_joint_tauNominal, 0);
    print_joints(&detector, det, "cost", KAMDTWDETECTOR_VR_joint_cost, 0);
    print_joints(&detector, det, "rawCost", KAMDTWDETECTOR_VR_joint_rawCost, 0);
    print_joints(&detector, det, "matchStart", KAMDTWDETECTOR_VR_joint_matchStart, 1);
    print_joints(&detector, det, "matchEnd", KAMDTWDETECTOR_VR_joint_matchEnd, 1);
    EXPECT(detector.get_integer(det, &length_vr, 1, &length) == fmi2OK);
    printf("referenceLength %d\n", length);
    EXPECT(detector.terminate(det) == fmi2OK && robot.terminate(rob) == fmi2OK);
    detector.free_instance(det);
    robot.free_instance(rob);
    close_library(detector.lib);
    close_library(robot.lib);
    return 0;
}
