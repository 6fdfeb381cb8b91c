/* simulator.h: a joint-servoed serial arm, as an industrial controller runs it (plain C99, no FMI).
 *
 * Per joint, the servo tracks a position reference with model feedforward (the NOMINAL model: no
 * payload, no contact) plus PID feedback. The arm responds with its TRUE dynamics (payload when
 * attached, contact and collision forces), integrated by semi-implicit Euler at a fixed internal
 * step. Reported per joint: motion, motor torque at the joint (with optional measurement noise),
 * motor current in % of rated, and the nominal model's torque for the measured motion.
 */
#ifndef ROBOT_SIMULATOR_H
#define ROBOT_SIMULATOR_H

#include <stddef.h>
#include <stdint.h>
#include "robot/dynamics.h"

#ifdef FMI2_FUNCTION_PREFIX     /* as in dynamics.h */
#define robot_sim_advance ROBOT_PASTE(FMI2_FUNCTION_PREFIX, robot_sim_advance)
#define robot_sim_check ROBOT_PASTE(FMI2_FUNCTION_PREFIX, robot_sim_check)
#define robot_sim_evaluate ROBOT_PASTE(FMI2_FUNCTION_PREFIX, robot_sim_evaluate)
#define robot_sim_friction ROBOT_PASTE(FMI2_FUNCTION_PREFIX, robot_sim_friction)
#define robot_sim_init ROBOT_PASTE(FMI2_FUNCTION_PREFIX, robot_sim_init)
#define robot_sim_initial_outputs ROBOT_PASTE(FMI2_FUNCTION_PREFIX, robot_sim_initial_outputs)
#define robot_sim_steps ROBOT_PASTE(FMI2_FUNCTION_PREFIX, robot_sim_steps)
#endif

enum { ROBOT_SERVO_JOINT = 0, ROBOT_SERVO_INERTIA_SCALED = 1 };

typedef struct {
    RobotModel model;
    RobotBody payload;                       /* attached at the TCP while the input says so */
    double viscous[ROBOT_MAX_JOINTS];        /* friction: viscous qd + coulomb tanh(qd / coulomb_velocity) */
    double coulomb[ROBOT_MAX_JOINTS];
    double coulomb_velocity;
    double gear[ROBOT_MAX_JOINTS];           /* current = motor torque / (torque_constant gear) */
    double torque_constant[ROBOT_MAX_JOINTS];
    double rated_current[ROBOT_MAX_JOINTS];
    double kp[ROBOT_MAX_JOINTS], kd[ROBOT_MAX_JOINTS], ki[ROBOT_MAX_JOINTS];
    /* ROBOT_SERVO_JOINT: each joint's PID torque acts on its own (decentralized, gains for a fixed
     * inertia: a pose where the arm's inertia is far from the design one can destabilize it).
     * ROBOT_SERVO_INERTIA_SCALED: the PID torques are taken as accelerations of the design inertias
     * servo_inertia and turned into torques by the nominal mass matrix at the reference, so every
     * joint keeps its designed bandwidth in every pose (computed-torque control). */
    int servo_mode;
    double servo_inertia[ROBOT_MAX_JOINTS];
    double step;                             /* longest internal integration step, s */
    double noise_std;                        /* measurement noise on the torque, N m */
    uint64_t seed;
} RobotSimConfig;

typedef struct {
    double q_ref[ROBOT_MAX_JOINTS], qd_ref[ROBOT_MAX_JOINTS], qdd_ref[ROBOT_MAX_JOINTS];
    int payload_attached;
    double force_tool[3];                    /* N at the TCP, tool frame */
    double force_base[3];                    /* N at the TCP, base frame */
    int collision_link;                      /* 1..n, 0 = none */
    double collision_force[3];               /* N, base frame */
    double collision_point[3];               /* m, in the link's frame */
} RobotSimInputs;

typedef struct {
    RobotSimConfig config;
    RobotData data;                          /* true model */
    RobotData nominal;                       /* nominal model (never carries the payload) */
    int payload_on;
    double time;
    double q[ROBOT_MAX_JOINTS], qd[ROBOT_MAX_JOINTS], qdd[ROBOT_MAX_JOINTS], integral[ROBOT_MAX_JOINTS];
    double feedforward[ROBOT_MAX_JOINTS];
    double servo_gain[ROBOT_MAX_JOINTS * ROBOT_MAX_JOINTS];   /* ROBOT_SERVO_INERTIA_SCALED: M_nom(q_ref) / servo_inertia */
    RobotSimInputs previous;                 /* inputs of the previous communication point */
    int started;                             /* a communication point has been (previous is one) */
    double previous_feedforward[ROBOT_MAX_JOINTS];
    double tau_motor[ROBOT_MAX_JOINTS];      /* servo output, joint side, N m */
    double tau_measured[ROBOT_MAX_JOINTS];   /* tau_motor + noise */
    double current_percent[ROBOT_MAX_JOINTS];
    double tau_nominal[ROBOT_MAX_JOINTS];
    double tcp_R[9], tcp_p[3];
    double fext[ROBOT_MAX_JOINTS][6];
    uint64_t rng;
} RobotSim;

/* 0 for a usable configuration, or -1 with a message in err saying what is wrong with it. */
int robot_sim_check(const RobotSimConfig *config, char *err, size_t err_size);

/* Starts at rest at q0. Returns 0, or -1 with a message in err for an unusable configuration. */
int robot_sim_init(RobotSim *sim, const RobotSimConfig *config, const double *q0, char *err, size_t err_size);

/* Most internal steps one robot_sim_advance takes (a step this long is refused, not run for hours). */
#define ROBOT_SIM_MAX_STEPS 10000000

/* Internal steps for a communication step h, or -1 if more than ROBOT_SIM_MAX_STEPS (or h is NaN). */
int robot_sim_steps(const RobotSimConfig *config, double h);

/* Divergence. A joint diverges when, after an internal step, its velocity is not finite or beyond
 *     max(ROBOT_SIM_SPEED_FLOOR, ROBOT_SIM_SPEED_FACTOR * commanded)    (rad/s; m/s if prismatic),
 * commanded being the fastest velocity the reference asks of it in that communication step: |qdRef|
 * at either end, or the interpolated |qRef change| / h. No servoed arm moves a joint at 100 rad/s
 * (about 950 rpm) on its own; a simulation that does has gone unstable (gains too high for the
 * internal step, typically) and is stopped at that internal step instead of growing to overflow. */
#define ROBOT_SIM_SPEED_FLOOR 100.0
#define ROBOT_SIM_SPEED_FACTOR 10.0

typedef struct {
    int joint;                               /* 0-based */
    double time;                             /* at the end of the internal step where it diverged */
    double qd, limit;                        /* its velocity then, and the limit it broke */
} RobotSimDivergence;

/* Integrates the duration h (> 0, robot_sim_steps(h) > 0) in equal internal steps <= config.step, then evaluates the
 * outputs at the reached state. The new inputs hold for the end of the interval: the joint
 * references are interpolated linearly from the previous communication point's (as a controller's
 * fine interpolation does), the forces and the payload switch at its start. Returns 0, or -1 when a
 * joint diverges (see above): *divergence says where, and the state is left at that internal step,
 * its outputs not evaluated. */
int robot_sim_advance(RobotSim *sim, const RobotSimInputs *in, double h, RobotSimDivergence *divergence);

/* Outputs at the current state for the inputs (also called by robot_sim_advance); also makes
 * them the inputs the next robot_sim_advance interpolates from. */
void robot_sim_evaluate(RobotSim *sim, const RobotSimInputs *in, int with_noise);

/* Outputs at the initial state for the inputs seen at initialization. These are no communication
 * point: the first robot_sim_advance holds its own references over its step instead of ramping from
 * them, so that a master that sets its inputs only after initialization gets the same first step
 * as one that sets them before. */
void robot_sim_initial_outputs(RobotSim *sim, const RobotSimInputs *in);

/* Friction torque of joint k at velocity qd. */
double robot_sim_friction(const RobotSimConfig *config, int k, double qd);

#endif
