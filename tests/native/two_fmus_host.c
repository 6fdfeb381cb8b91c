/* two_fmus_host.c: one program with both FMUs linked in statically, each compiled with its
 * FMI2_FUNCTION_PREFIX (KaMdtwDetector_, RobotDynamics_), the way a tool embeds source FMUs.
 *
 *   two_fmus_host DETECTOR_RESOURCE_URI ROBOT_RESOURCE_URI STEPS
 *
 * Steps the robot and the detector in turns (the robot's q and tau feed the detector, teach for
 * the first half) and prints every output it reads as "name value" with 17 significant digits,
 * for the test to compare with the same run through fmpy and the FMUs' shared libraries. */
#include <stdio.h>
#include <stdlib.h>

#include "fmi2Functions.h"
#include "KaMdtwDetector_variables.h"
#include "RobotDynamics_variables.h"

typedef struct {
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

#define DECLARE(P)                                                                                        \
    extern fmi2InstantiateTYPE P##fmi2Instantiate; extern fmi2FreeInstanceTYPE P##fmi2FreeInstance;      \
    extern fmi2SetupExperimentTYPE P##fmi2SetupExperiment;                                                \
    extern fmi2EnterInitializationModeTYPE P##fmi2EnterInitializationMode;                                \
    extern fmi2ExitInitializationModeTYPE P##fmi2ExitInitializationMode; extern fmi2DoStepTYPE P##fmi2DoStep; \
    extern fmi2TerminateTYPE P##fmi2Terminate; extern fmi2SetRealTYPE P##fmi2SetReal;                     \
    extern fmi2GetRealTYPE P##fmi2GetReal; extern fmi2SetIntegerTYPE P##fmi2SetInteger;                   \
    extern fmi2GetIntegerTYPE P##fmi2GetInteger; extern fmi2SetBooleanTYPE P##fmi2SetBoolean;
#define API(P)                                                                                            \
    { P##fmi2Instantiate, P##fmi2FreeInstance, P##fmi2SetupExperiment, P##fmi2EnterInitializationMode,    \
      P##fmi2ExitInitializationMode, P##fmi2DoStep, P##fmi2Terminate, P##fmi2SetReal, P##fmi2GetReal,    \
      P##fmi2SetInteger, P##fmi2GetInteger, P##fmi2SetBoolean }

DECLARE(KaMdtwDetector_)
DECLARE(RobotDynamics_)

#define EXPECT(cond) do { if (!(cond)) { fprintf(stderr, "line %d: %s\n", __LINE__, #cond); exit(2); } } while (0)
#define N 6

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    (void)env; (void)category;
    if (status != fmi2OK)
        fprintf(stderr, "%s: %s\n", name, message);
}

static fmi2Component start(const Api *api, const char *name, const char *guid, const char *resources)
{
    static fmi2CallbackFunctions cb = {logger, NULL, NULL, NULL, NULL};
    fmi2Component c = api->instantiate(name, fmi2CoSimulation, guid, resources, &cb, fmi2False, fmi2False);
    EXPECT(c != NULL);
    EXPECT(api->setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) == fmi2OK);
    EXPECT(api->enter_init(c) == fmi2OK);
    return c;
}

/* Prints joint[1..N].name, Reals with 17 significant digits (they read back exactly), or Integers. */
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
            printf("joint[%d].%s %.17g\n", k + 1, name, real[k]);
    }
}

int main(int argc, char **argv)
{
    const Api detector = API(KaMdtwDetector_), robot = API(RobotDynamics_);
    fmi2Component det, rob;
    fmi2ValueReference q_ref[N], q_in[N], tau_in[N], nominal_in[N], q_out[N], tau_out[N], nominal_out[N];
    fmi2ValueReference window_vr = KAMDTWDETECTOR_VR_window, teach_vr = KAMDTWDETECTOR_VR_teach;
    fmi2ValueReference length_vr = KAMDTWDETECTOR_VR_referenceLength;
    fmi2Integer window = 10, length;
    int steps, s, k;
    if (argc < 4) {
        fprintf(stderr, "usage: two_fmus_host DETECTOR_RESOURCE_URI ROBOT_RESOURCE_URI STEPS\n");
        return 64;
    }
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
    det = start(&detector, "detector", KAMDTWDETECTOR_GUID, argv[1]);
    rob = start(&robot, "robot", ROBOTDYNAMICS_GUID, argv[2]);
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
        EXPECT(detector.set_real(det, q_in, N, q) == fmi2OK);
        EXPECT(detector.set_real(det, tau_in, N, tau) == fmi2OK);
        EXPECT(detector.set_real(det, nominal_in, N, nominal) == fmi2OK);
        EXPECT(detector.set_boolean(det, &teach_vr, 1, &teach) == fmi2OK);
        EXPECT(detector.do_step(det, s * 0.008, 0.008, fmi2True) <= fmi2Warning);
    }
    print_joints(&robot, rob, "q", ROBOTDYNAMICS_VR_joint_q, 0);
    print_joints(&robot, rob, "tau", ROBOTDYNAMICS_VR_joint_tau, 0);
    print_joints(&detector, det, "cost", KAMDTWDETECTOR_VR_joint_cost, 0);
    print_joints(&detector, det, "rawCost", KAMDTWDETECTOR_VR_joint_rawCost, 0);
    print_joints(&detector, det, "matchStart", KAMDTWDETECTOR_VR_joint_matchStart, 1);
    print_joints(&detector, det, "matchEnd", KAMDTWDETECTOR_VR_joint_matchEnd, 1);
    EXPECT(detector.get_integer(det, &length_vr, 1, &length) == fmi2OK);
    printf("referenceLength %d\n", length);
    EXPECT(detector.terminate(det) == fmi2OK && robot.terminate(rob) == fmi2OK);
    detector.free_instance(det);
    robot.free_instance(rob);
    return 0;
}
