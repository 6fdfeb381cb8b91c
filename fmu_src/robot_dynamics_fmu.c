/* robot_dynamics_fmu.c: the RobotDynamics FMU, a thin adapter between its variables
 * (modelDescription/RobotDynamics.toml) and the FMI-free simulator (robot/). */
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "layer/fmu_layer.h"
#include "RobotDynamics_variables.h"
#include "robot/simulator.h"

#if ROBOTDYNAMICS_MAX_JOINTS != ROBOT_MAX_JOINTS
#error "variable table and robot library disagree on the number of joints"
#endif

typedef RobotDynamicsVariables Vars;

/* An instance's data: the simulator, and the unknown collision.link last warned about (0: none). It
 * holds no pointers: its snapshot (the FMU state) is the struct itself. */
typedef struct {
    RobotSim sim;
    int warned_link;
} RobotFmu;

static void matrix_rpy(const double R[9], double *roll, double *pitch, double *yaw)
{
    *pitch = atan2(-R[6], sqrt(R[0] * R[0] + R[3] * R[3]));
    *yaw = atan2(R[3], R[0]);
    *roll = atan2(R[7], R[8]);
}

static void payload_of(const Vars *v, RobotBody *body)
{
    body->mass = v->payload_mass;
    body->com[0] = v->payload_com_x;
    body->com[1] = v->payload_com_y;
    body->com[2] = v->payload_com_z;
    body->inertia[0] = v->payload_inertia_xx;
    body->inertia[1] = v->payload_inertia_xy;
    body->inertia[2] = v->payload_inertia_xz;
    body->inertia[3] = v->payload_inertia_yy;
    body->inertia[4] = v->payload_inertia_yz;
    body->inertia[5] = v->payload_inertia_zz;
}

static int make_config(FmuInstance *fmu, const Vars *v, RobotSimConfig *c)
{
    int k, n = v->nJoints;
    memset(c, 0, sizeof *c);
    if (n < 1 || n > ROBOT_MAX_JOINTS) {
        fmu_log(fmu, FMU_ERROR, NULL, "nJoints = %d: must be 1..%d", n, ROBOT_MAX_JOINTS);
        return 0;
    }
    c->model.n = n;
    for (k = 0; k < n; k++) {
        double *ax = c->model.axis[k];
        if (v->joint_type[k] != 0 && v->joint_type[k] != 1) {
            fmu_log(fmu, FMU_ERROR, NULL, "joint[%d].type = %d: must be 0 (revolute) or 1 (prismatic)", k + 1,
                    v->joint_type[k]);
            return 0;
        }
        robot_rpy_matrix(v->joint_origin_roll[k], v->joint_origin_pitch[k], v->joint_origin_yaw[k], c->model.origin_R[k]);
        c->model.origin_p[k][0] = v->joint_origin_x[k];
        c->model.origin_p[k][1] = v->joint_origin_y[k];
        c->model.origin_p[k][2] = v->joint_origin_z[k];
        ax[0] = v->joint_axis_x[k];
        ax[1] = v->joint_axis_y[k];
        ax[2] = v->joint_axis_z[k];
        if (ax[0] == 0.0 && ax[1] == 0.0 && ax[2] == 0.0) {
            fmu_log(fmu, FMU_ERROR, NULL, "joint[%d].axis = (0, 0, 0): the joint axis must not be zero", k + 1);
            return 0;
        }
        if (!robot_normalize(ax)) {
            fmu_log(fmu, FMU_ERROR, NULL, "joint[%d].axis = (%g, %g, %g): too small to normalize; its largest "
                    "component must be at least %g in magnitude (a normal double)", k + 1, ax[0], ax[1], ax[2], DBL_MIN);
            return 0;
        }
        c->model.type[k] = v->joint_type[k] ? ROBOT_PRISMATIC : ROBOT_REVOLUTE;
        c->model.mass[k] = v->link_mass[k];
        c->model.com[k][0] = v->link_com_x[k];
        c->model.com[k][1] = v->link_com_y[k];
        c->model.com[k][2] = v->link_com_z[k];
        c->model.inertia[k][0] = v->link_inertia_xx[k];
        c->model.inertia[k][1] = v->link_inertia_xy[k];
        c->model.inertia[k][2] = v->link_inertia_xz[k];
        c->model.inertia[k][3] = v->link_inertia_yy[k];
        c->model.inertia[k][4] = v->link_inertia_yz[k];
        c->model.inertia[k][5] = v->link_inertia_zz[k];
        c->model.armature[k] = v->joint_armature[k];
        c->viscous[k] = v->joint_viscous[k];
        c->coulomb[k] = v->joint_coulomb[k];
        c->gear[k] = v->joint_gear[k];
        c->torque_constant[k] = v->joint_torqueConstant[k];
        c->rated_current[k] = v->joint_ratedCurrent[k];
        c->kp[k] = v->joint_kp[k];
        c->kd[k] = v->joint_kd[k];
        c->ki[k] = v->joint_ki[k];
        c->servo_inertia[k] = v->joint_servoInertia[k];
    }
    robot_rpy_matrix(v->tool_roll, v->tool_pitch, v->tool_yaw, c->model.tool_R);
    c->model.tool_p[0] = v->tool_x;
    c->model.tool_p[1] = v->tool_y;
    c->model.tool_p[2] = v->tool_z;
    c->model.gravity[0] = v->gravity_x;
    c->model.gravity[1] = v->gravity_y;
    c->model.gravity[2] = v->gravity_z;
    payload_of(v, &c->payload);
    if (c->payload.mass < 0.0) {
        fmu_log(fmu, FMU_ERROR, NULL, "payload.mass = %g: must be >= 0", c->payload.mass);
        return 0;
    }
    c->servo_mode = v->servo_mode;
    c->coulomb_velocity = v->friction_coulombVelocity;
    c->step = v->stepSize;
    c->noise_std = v->noise_torque;
    c->seed = (uint64_t)(int64_t)v->noise_seed;
    if (c->noise_std < 0.0) {
        fmu_log(fmu, FMU_ERROR, NULL, "noise.torque = %g: must be >= 0", c->noise_std);
        return 0;
    }
    return 1;
}

static void read_inputs(const Vars *v, RobotSimInputs *in)
{
    int k;
    memset(in, 0, sizeof *in);
    for (k = 0; k < v->nJoints; k++) {
        in->q_ref[k] = v->joint_qRef[k];
        in->qd_ref[k] = v->joint_qdRef[k];
        in->qdd_ref[k] = v->joint_qddRef[k];
    }
    in->payload_attached = v->payload_attached;
    in->force_tool[0] = v->force_tool_x;
    in->force_tool[1] = v->force_tool_y;
    in->force_tool[2] = v->force_tool_z;
    in->force_base[0] = v->force_base_x;
    in->force_base[1] = v->force_base_y;
    in->force_base[2] = v->force_base_z;
    in->collision_link = v->collision_link;
    in->collision_force[0] = v->collision_force_x;
    in->collision_force[1] = v->collision_force_y;
    in->collision_force[2] = v->collision_force_z;
    in->collision_point[0] = v->collision_point_x;
    in->collision_point[1] = v->collision_point_y;
    in->collision_point[2] = v->collision_point_z;
}

static void write_outputs(Vars *v, const RobotSim *sim)
{
    int k;
    for (k = 0; k < v->nJoints; k++) {
        v->joint_q[k] = sim->q[k];
        v->joint_qd[k] = sim->qd[k];
        v->joint_qdd[k] = sim->qdd[k];
        v->joint_tau[k] = sim->tau_measured[k];
        v->joint_current[k] = sim->current_percent[k];
        v->joint_tauNominal[k] = sim->tau_nominal[k];
    }
    v->tcp_x = sim->tcp_p[0];
    v->tcp_y = sim->tcp_p[1];
    v->tcp_z = sim->tcp_p[2];
    matrix_rpy(sim->tcp_R, &v->tcp_roll, &v->tcp_pitch, &v->tcp_yaw);
}

/* "t = 0.5", or "at initialization" for t == NULL: where a message happened (formatted only then). */
static const char *when(const double *t, char out[64])
{
    if (t == NULL)
        return "at initialization";
    snprintf(out, 64, "t = %g", *t);
    return out;
}

/* Whether every output of the evaluated state is finite; if not, an error naming the first one. */
static int outputs_finite(FmuInstance *fmu, const RobotSim *sim, const double *t)
{
    static const char *names[] = {"q", "qd", "qdd", "tau", "current", "tauNominal"};
    char at[64];
    int k, i;
    for (k = 0; k < sim->config.model.n; k++) {
        const double values[] = {sim->q[k], sim->qd[k], sim->qdd[k], sim->tau_measured[k], sim->current_percent[k],
                                 sim->tau_nominal[k]};
        for (i = 0; i < 6; i++)
            if (!isfinite(values[i])) {
                fmu_log(fmu, FMU_ERROR, NULL, "%s: joint[%d].%s = %g is not finite: a singular mass matrix (zero "
                        "masses, inertias and armature?) or gains so high that the torque overflows", when(t, at), k + 1,
                        names[i], values[i]);
                return 0;
            }
    }
    for (i = 0; i < 12; i++)
        if (!isfinite(i < 9 ? sim->tcp_R[i] : sim->tcp_p[i - 9])) {
            fmu_log(fmu, FMU_ERROR, NULL, "%s: the TCP pose is not finite", when(t, at));
            return 0;
        }
    return 1;
}

static FmuStatus initialize(FmuInstance *fmu)
{
    Vars *v = (Vars *)fmu->variables;
    RobotSimConfig config;
    RobotSimInputs in;
    RobotFmu *data;
    RobotSim *sim;
    char err[512];
    if (!make_config(fmu, v, &config))        /* its Reals are finite: the variable table says so */
        return FMU_ERROR;
    data = (RobotFmu *)calloc(1, sizeof *data);
    if (data == NULL) {
        fmu_log(fmu, FMU_ERROR, NULL, "out of memory");
        return FMU_ERROR;
    }
    fmu->data = data;
    sim = &data->sim;
    if (robot_sim_init(sim, &config, v->joint_q0, err, sizeof err) != 0) {
        fmu_log(fmu, FMU_ERROR, NULL, "%s", err);
        return FMU_ERROR;
    }
    read_inputs(v, &in);
    robot_sim_initial_outputs(sim, &in);
    if (!outputs_finite(fmu, sim, NULL))
        return FMU_ERROR;
    write_outputs(v, sim);
    return FMU_OK;
}

/* The error for a joint that diverged (simulator.h): where, how fast, and the likely cause. */
static void report_divergence(FmuInstance *fmu, const RobotSim *sim, const RobotSimDivergence *d, double t)
{
    const RobotSimConfig *c = &sim->config;
    const char *unit = c->model.type[d->joint] == ROBOT_PRISMATIC ? "m/s" : "rad/s";
    char all[ROBOT_MAX_JOINTS * 16] = "";
    int k;
    for (k = 0; k < c->model.n; k++)
        snprintf(all + strlen(all), sizeof all - strlen(all), "%s%.3g", k ? ", " : "", sim->qd[k]);
    fmu_log(fmu, FMU_ERROR, NULL, "t = %g: joint[%d] diverged at t = %.9g s: qd = %g %s is %s %g %s (the larger of %g and "
            "%g times the velocity its reference commands; qd of all joints: %s). The servo is likely unstable, its "
            "gains too high for stepSize = %g s (joint[%d].kp = %g, kd = %g, ki = %g, or a coupled joint's), or a "
            "force or reference drives the arm beyond what it can follow", t, d->joint + 1, d->time, d->qd, unit,
            isfinite(d->qd) ? "beyond the limit of" : "not finite; the limit is", d->limit, unit,
            ROBOT_SIM_SPEED_FLOOR, ROBOT_SIM_SPEED_FACTOR, all, c->step, d->joint + 1, c->kp[d->joint],
            c->kd[d->joint], c->ki[d->joint]);
}

static FmuStatus do_step(FmuInstance *fmu, double t, double h)
{
    Vars *v = (Vars *)fmu->variables;
    RobotFmu *data = (RobotFmu *)fmu->data;
    RobotSim *sim = &data->sim;
    RobotSimInputs in;
    RobotBody payload;
    FmuStatus status = FMU_OK;

    read_inputs(v, &in);
    if (in.collision_link < 0 || in.collision_link > v->nJoints) {
        if (in.collision_link != data->warned_link) {      /* once per unknown link, not every step */
            fmu_log(fmu, FMU_WARNING, NULL, "t = %g: collision.link = %d is not a link (0..%d); no collision force "
                    "is applied while it is set", t, in.collision_link, v->nJoints);
            data->warned_link = in.collision_link;
            status = FMU_WARNING;
        }
        in.collision_link = 0;
    }
    payload_of(v, &payload);
    if (!(payload.mass >= 0.0) || !isfinite(payload.mass)) {
        fmu_log(fmu, FMU_ERROR, NULL, "payload.mass = %g: must be a number >= 0", payload.mass);
        return FMU_ERROR;
    }
    if (memcmp(&payload, &sim->config.payload, sizeof payload) != 0) {  /* tunable: re-read each step */
        sim->config.payload = payload;
        sim->payload_on = -1;                                           /* forces the inertias anew */
    }
    if (h > 0.0 && robot_sim_steps(&sim->config, h) < 0) {
        fmu_log(fmu, FMU_ERROR, NULL, "t = %g: a communication step of %g s needs more than %d internal steps of %g s",
                t, h, ROBOT_SIM_MAX_STEPS, sim->config.step);
        return FMU_ERROR;
    }
    if (h > 0.0) {
        RobotSimDivergence d;
        if (robot_sim_advance(sim, &in, h, &d) != 0) {
            report_divergence(fmu, sim, &d, t);
            return FMU_ERROR;
        }
    } else {
        robot_sim_evaluate(sim, &in, 0);
    }
    if (!outputs_finite(fmu, sim, &t))
        return FMU_ERROR;
    write_outputs(v, sim);
    return status;
}

static void release(FmuInstance *fmu)
{
    free(fmu->data);
}

static size_t state_size(const FmuInstance *fmu) { (void)fmu; return sizeof(RobotFmu); }

static void state_save(const FmuInstance *fmu, unsigned char *out) { memcpy(out, fmu->data, sizeof(RobotFmu)); }

/* Whether n values are all finite. */
static int all_finite(const double *values, size_t n)
{
    size_t i;
    for (i = 0; i < n; i++)
        if (!isfinite(values[i]))
            return 0;
    return 1;
}

#define SAME(field) (memcmp(&a->field, &b->field, sizeof a->field) == 0)

/* Whether two configurations are the same, field by field (padding aside), the payload apart: it
 * is tunable, the latest step's. */
static int same_config_but_payload(const RobotSimConfig *a, const RobotSimConfig *b)
{
    return SAME(model.n) && SAME(model.origin_R) && SAME(model.origin_p) && SAME(model.axis) && SAME(model.type) &&
           SAME(model.mass) && SAME(model.com) && SAME(model.inertia) && SAME(model.armature) && SAME(model.tool_R) &&
           SAME(model.tool_p) && SAME(model.gravity) && SAME(viscous) && SAME(coulomb) && SAME(coulomb_velocity) &&
           SAME(gear) && SAME(torque_constant) && SAME(rated_current) && SAME(kp) && SAME(kd) && SAME(ki) &&
           SAME(servo_mode) && SAME(servo_inertia) && SAME(step) && SAME(noise_std) && SAME(seed);
}

#undef SAME

/* What in a restored simulator is not what a run leaves, or NULL: a run holds the outputs of finite
 * inputs (a step that is not finite stops it with an error, and no state is taken of that). */
static const char *sim_state_fault(const RobotSim *sim)
{
    const RobotSimInputs *p = &sim->previous;
    const int n = sim->config.model.n;
    const double *joint_values[] = {sim->q, sim->qd, sim->qdd, sim->integral, sim->feedforward,
                                    sim->previous_feedforward, sim->tau_motor, sim->tau_measured,
                                    sim->current_percent, sim->tau_nominal, p->q_ref, p->qd_ref, p->qdd_ref};
    const char *faults[] = {"q is not finite", "qd is not finite", "qdd is not finite",
                            "the servo's integral is not finite", "the feedforward is not finite",
                            "the previous feedforward is not finite", "the motor torque is not finite",
                            "tau is not finite", "current is not finite", "tauNominal is not finite",
                            "the previous qRef is not finite", "the previous qdRef is not finite",
                            "the previous qddRef is not finite"};
    size_t i;
    for (i = 0; i < sizeof joint_values / sizeof joint_values[0]; i++)
        if (!all_finite(joint_values[i], ROBOT_MAX_JOINTS))
            return faults[i];
    if (!all_finite(sim->servo_gain, ROBOT_MAX_JOINTS * ROBOT_MAX_JOINTS))
        return "the servo gains are not finite";
    if (!all_finite(sim->tcp_R, 9) || !all_finite(sim->tcp_p, 3))
        return "the TCP pose is not finite";
    if (!all_finite(&sim->fext[0][0], ROBOT_MAX_JOINTS * 6))
        return "the external forces are not finite";
    if (!all_finite(p->force_tool, 3) || !all_finite(p->force_base, 3) || !all_finite(p->collision_force, 3) ||
        !all_finite(p->collision_point, 3))
        return "the previous forces are not finite";
    if ((p->payload_attached != 0 && p->payload_attached != 1) || p->collision_link < 0 || p->collision_link > n)
        return "the previous payload.attached or collision.link is out of range";  /* a link beyond the arm is 0 */
    if (!isfinite(sim->time))
        return "the time is not finite";
    if ((sim->started != 0 && sim->started != 1) || sim->payload_on < -1 || sim->payload_on > 1)
        return "its step flags are out of range";
    if (!(sim->config.payload.mass >= 0.0) || !isfinite(sim->config.payload.mass) ||
        !all_finite(sim->config.payload.com, 3) || !all_finite(sim->config.payload.inertia, 6))
        return "the payload's mass, centre or inertia is not finite (or the mass negative)";
    return NULL;
}

static FmuStatus state_restore(FmuInstance *fmu, const unsigned char *in, size_t size)
{
    RobotFmu *data = (RobotFmu *)malloc(sizeof *data);
    const Vars *v = (const Vars *)fmu->variables;
    RobotSimConfig want;
    RobotSim *sim;
    const char *fault;
    char err[512];
    fmu->data = data;
    if (data == NULL || size != sizeof *data) {
        fmu_log(fmu, FMU_ERROR, NULL, "%s: %s", fmu_names.set_state, data ? "robot state has the wrong size" : "out of memory");
        return FMU_ERROR;
    }
    memcpy(data, in, sizeof *data);
    sim = &data->sim;
    /* the state's parameters meet what initialize asks of them (the layer has checked their ranges and
     * that its Reals are finite, as on every set), and configure the state's simulator */
    if (!make_config(fmu, v, &want))
        return FMU_ERROR;
    if (robot_sim_check(&want, err, sizeof err) != 0) {
        fmu_log(fmu, FMU_ERROR, NULL, "%s: %s", fmu_names.set_state, err);
        return FMU_ERROR;
    }
    if (!same_config_but_payload(&sim->config, &want)) {
        fmu_log(fmu, FMU_ERROR, NULL, "%s: the state's robot is not the one its parameters configure "
                "(corrupt state)", fmu_names.set_state);
        return FMU_ERROR;
    }
    fault = sim_state_fault(sim);
    if (fault != NULL) {
        fmu_log(fmu, FMU_ERROR, NULL, "%s: the robot state is corrupt: %s", fmu_names.set_state, fault);
        return FMU_ERROR;
    }
    /* the links' inertias are derived from the configuration (and the payload, while attached): made
     * anew, not taken from the bytes; the kinematics are recomputed before each use */
    memset(&sim->data, 0, sizeof sim->data);
    memset(&sim->nominal, 0, sizeof sim->nominal);
    robot_set_inertias(&sim->config.model, &sim->nominal, NULL);
    robot_set_inertias(&sim->config.model, &sim->data, sim->payload_on == 1 ? &sim->config.payload : NULL);
    return FMU_OK;
}

static void set_start_values(void *variables) { RobotDynamics_set_start_values((Vars *)variables); }

const FmuModel FMU_MODEL = {
    ROBOTDYNAMICS_MODEL_IDENTIFIER,
    ROBOTDYNAMICS_GUID,
    RobotDynamics_variables,
    ROBOTDYNAMICS_N_VARIABLES,
    sizeof(RobotDynamicsVariables),
    set_start_values,
    initialize,
    do_step,
    NULL,
    release,
    state_size,
    state_save,
    state_restore,
};
