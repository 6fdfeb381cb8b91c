/* simulator.c: see simulator.h. */
#include "robot/simulator.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

/* splitmix64 to seed, xorshift64* to draw: small, fast, and the same on every platform. */
static uint64_t splitmix64(uint64_t x)
{
    x += 0x9E3779B97F4A7C15ull;
    x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
    x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
    return x ^ (x >> 31);
}

static double uniform01(uint64_t *state)
{
    uint64_t x = *state;
    x ^= x >> 12;
    x ^= x << 25;
    x ^= x >> 27;
    *state = x;
    return ((double)((x * 0x2545F4914F6CDD1Dull) >> 11) + 0.5) / 9007199254740992.0;   /* (0, 1) */
}

static double normal(uint64_t *state)
{
    double u1 = uniform01(state), u2 = uniform01(state);
    return sqrt(-2.0 * log(u1)) * cos(6.283185307179586 * u2);
}

double robot_sim_friction(const RobotSimConfig *c, int k, double qd)
{
    return c->viscous[k] * qd + c->coulomb[k] * tanh(qd / c->coulomb_velocity);
}

int robot_sim_check(const RobotSimConfig *config, char *err, size_t err_size)
{
    int k, n = config->model.n;
    if (n < 1 || n > ROBOT_MAX_JOINTS) {
        snprintf(err, err_size, "nJoints = %d: must be 1..%d", n, ROBOT_MAX_JOINTS);
        return -1;
    }
    if (!(config->step > 0.0) || !isfinite(config->step)) {
        snprintf(err, err_size, "stepSize = %g: must be > 0", config->step);
        return -1;
    }
    if (!(config->coulomb_velocity > 0.0)) {
        snprintf(err, err_size, "friction.coulombVelocity = %g: must be > 0", config->coulomb_velocity);
        return -1;
    }
    for (k = 0; k < n; k++) {
        if (!(config->gear[k] > 0.0) || !(config->torque_constant[k] > 0.0) || !(config->rated_current[k] > 0.0)) {
            snprintf(err, err_size, "joint[%d]: gear, torqueConstant and ratedCurrent must be > 0", k + 1);
            return -1;
        }
        if (config->model.mass[k] < 0.0 || config->model.armature[k] < 0.0) {
            snprintf(err, err_size, "joint[%d]: link mass and armature must be >= 0", k + 1);
            return -1;
        }
        if (config->servo_mode == ROBOT_SERVO_INERTIA_SCALED &&
            !(config->servo_inertia[k] > 0.0 && isfinite(config->servo_inertia[k]))) {
            snprintf(err, err_size, "joint[%d].servoInertia = %.17g: must be > 0 with servo.mode = 1", k + 1,
                     config->servo_inertia[k]);
            return -1;
        }
    }
    return 0;
}

int robot_sim_init(RobotSim *sim, const RobotSimConfig *config, const double *q0, char *err, size_t err_size)
{
    int k, n = config->model.n;
    memset(sim, 0, sizeof *sim);
    if (robot_sim_check(config, err, err_size) != 0)
        return -1;
    sim->config = *config;
    sim->rng = splitmix64(config->seed);
    robot_set_inertias(&sim->config.model, &sim->data, NULL);
    robot_set_inertias(&sim->config.model, &sim->nominal, NULL);
    for (k = 0; k < n; k++)
        sim->q[k] = q0[k];
    return 0;
}

static void set_payload(RobotSim *sim, int attached)
{
    attached = attached ? 1 : 0;
    if (attached != sim->payload_on) {
        robot_set_inertias(&sim->config.model, &sim->data, attached ? &sim->config.payload : NULL);
        sim->payload_on = attached;
    }
}

static int has_forces(const RobotSimInputs *in, int n)
{
    int i;
    for (i = 0; i < 3; i++)
        if (in->force_tool[i] != 0.0 || in->force_base[i] != 0.0)
            return 1;
    return in->collision_link >= 1 && in->collision_link <= n;
}

/* External wrenches on the links for the current kinematics. */
static void external_forces(RobotSim *sim, const RobotSimInputs *in)
{
    const RobotModel *m = &sim->config.model;
    int n = m->n, i;
    double f[3], w[6];
    memset(sim->fext, 0, sizeof sim->fext);
    robot_tcp_pose(m, &sim->data, sim->tcp_R, sim->tcp_p);
    for (i = 0; i < 3; i++)
        f[i] = in->force_base[i] + sim->tcp_R[3 * i] * in->force_tool[0] + sim->tcp_R[3 * i + 1] * in->force_tool[1] +
               sim->tcp_R[3 * i + 2] * in->force_tool[2];
    robot_point_force(&sim->data, n - 1, f, m->tool_p, w);
    for (i = 0; i < 6; i++)
        sim->fext[n - 1][i] += w[i];
    if (in->collision_link >= 1 && in->collision_link <= n) {
        robot_point_force(&sim->data, in->collision_link - 1, in->collision_force, in->collision_point, w);
        for (i = 0; i < 6; i++)
            sim->fext[in->collision_link - 1][i] += w[i];
    }
}

/* Servo torque and the true acceleration at the current state. */
static void dynamics(RobotSim *sim, const RobotSimInputs *in)
{
    const RobotSimConfig *c = &sim->config;
    double net[ROBOT_MAX_JOINTS];
    int k, n = c->model.n, forces = has_forces(in, n);
    robot_kinematics(&c->model, &sim->data, sim->q);
    if (forces)
        external_forces(sim, in);
    for (k = 0; k < n; k++) {
        double e = in->q_ref[k] - sim->q[k], ed = in->qd_ref[k] - sim->qd[k];
        sim->tau_motor[k] = c->kp[k] * e + c->kd[k] * ed + c->ki[k] * sim->integral[k];
    }
    if (c->servo_mode == ROBOT_SERVO_INERTIA_SCALED) {
        double pid[ROBOT_MAX_JOINTS];
        int j;
        memcpy(pid, sim->tau_motor, sizeof pid);
        for (k = 0; k < n; k++) {
            double sum = 0.0;
            for (j = 0; j < n; j++)
                sum += sim->servo_gain[k * n + j] * pid[j];
            sim->tau_motor[k] = sum;
        }
    }
    for (k = 0; k < n; k++) {
        sim->tau_motor[k] += sim->feedforward[k];
        net[k] = sim->tau_motor[k] - robot_sim_friction(c, k, sim->qd[k]);
    }
    robot_forward_dynamics_at_kinematics(&c->model, &sim->data, sim->qd, net, forces ? (const double (*)[6])sim->fext : NULL,
                            sim->qdd);
}

/* Feedforward of the nominal model along the reference, held over a communication step. */
static void feedforward(RobotSim *sim, const RobotSimInputs *in)
{
    const RobotSimConfig *c = &sim->config;
    int k;
    robot_rnea(&c->model, &sim->nominal, in->q_ref, in->qd_ref, in->qdd_ref, NULL, sim->feedforward);
    for (k = 0; k < c->model.n; k++)
        sim->feedforward[k] += robot_sim_friction(c, k, in->qd_ref[k]);
    if (c->servo_mode == ROBOT_SERVO_INERTIA_SCALED) {
        /* Held over the communication step, like the feedforward it goes with. */
        int n = c->model.n, j;
        robot_mass_matrix(&c->model, &sim->nominal, in->q_ref, sim->servo_gain);
        for (k = 0; k < n; k++)
            for (j = 0; j < n; j++)
                sim->servo_gain[k * n + j] /= c->servo_inertia[j];
    }
}

/* The outputs at the current state; feedforward_known: sim->feedforward is already that of `in`. */
static void evaluate(RobotSim *sim, const RobotSimInputs *in, int with_noise, int feedforward_known)
{
    const RobotSimConfig *c = &sim->config;
    int k, n = c->model.n;
    set_payload(sim, in->payload_attached);
    if (!feedforward_known)
        feedforward(sim, in);
    memcpy(sim->previous_feedforward, sim->feedforward, sizeof sim->feedforward);
    dynamics(sim, in);
    robot_tcp_pose(&c->model, &sim->data, sim->tcp_R, sim->tcp_p);   /* dynamics() did the kinematics */
    /* What the nominal model predicts for the measured motion: the detector's tauNominal. */
    robot_rnea(&c->model, &sim->nominal, sim->q, sim->qd, sim->qdd, NULL, sim->tau_nominal);
    sim->previous = *in;
    sim->started = 1;
    for (k = 0; k < n; k++) {
        double noise = with_noise && c->noise_std > 0.0 ? c->noise_std * normal(&sim->rng) : 0.0;
        sim->tau_nominal[k] += robot_sim_friction(c, k, sim->qd[k]);
        sim->tau_measured[k] = sim->tau_motor[k] + noise;
        sim->current_percent[k] =
            100.0 * sim->tau_measured[k] / (c->torque_constant[k] * c->gear[k]) / c->rated_current[k];
    }
}

void robot_sim_evaluate(RobotSim *sim, const RobotSimInputs *in, int with_noise)
{
    evaluate(sim, in, with_noise, 0);
}

void robot_sim_initial_outputs(RobotSim *sim, const RobotSimInputs *in)
{
    evaluate(sim, in, 0, 0);
    sim->started = 0;
}

int robot_sim_steps(const RobotSimConfig *config, double h)
{
    double steps = ceil(h / config->step - 1e-9);
    if (!(steps <= ROBOT_SIM_MAX_STEPS))
        return -1;
    return steps < 1.0 ? 1 : (int)steps;
}

/* The speed limit of each joint over a communication step (simulator.h, divergence). */
static void speed_limits(const RobotSim *sim, const RobotSimInputs *in, double h, double *limit)
{
    int k;
    for (k = 0; k < sim->config.model.n; k++) {
        double commanded = fmax(fmax(fabs(in->qd_ref[k]), fabs(sim->previous.qd_ref[k])),
                                fabs(in->q_ref[k] - sim->previous.q_ref[k]) / h);
        limit[k] = fmax(ROBOT_SIM_SPEED_FLOOR, ROBOT_SIM_SPEED_FACTOR * commanded);
    }
}

int robot_sim_advance(RobotSim *sim, const RobotSimInputs *in, double h, RobotSimDivergence *divergence)
{
    const RobotSimConfig *c = &sim->config;
    int k, s, n = c->model.n, steps = robot_sim_steps(c, h);
    RobotSimInputs now = *in;
    double dt, ff_start[ROBOT_MAX_JOINTS], ff_end[ROBOT_MAX_JOINTS], limit[ROBOT_MAX_JOINTS];
    if (steps < 1)
        steps = 1;
    dt = h / steps;
    set_payload(sim, in->payload_attached);
    if (!sim->started) {                    /* the first step holds its references (robot_sim_initial_outputs) */
        sim->previous = *in;
        feedforward(sim, in);
        memcpy(sim->previous_feedforward, sim->feedforward, sizeof sim->feedforward);
        sim->started = 1;
    }
    speed_limits(sim, in, h, limit);
    /* The model feedforward is computed at the communication points, like the references it
     * follows, and interpolated with them. */
    memcpy(ff_start, sim->previous_feedforward, sizeof ff_start);
    feedforward(sim, in);
    memcpy(ff_end, sim->feedforward, sizeof ff_end);
    for (s = 0; s < steps; s++) {
        double alpha = (double)(s + 1) / steps;
        for (k = 0; k < n; k++) {
            now.q_ref[k] = sim->previous.q_ref[k] + alpha * (in->q_ref[k] - sim->previous.q_ref[k]);
            now.qd_ref[k] = sim->previous.qd_ref[k] + alpha * (in->qd_ref[k] - sim->previous.qd_ref[k]);
            sim->feedforward[k] = ff_start[k] + alpha * (ff_end[k] - ff_start[k]);
        }
        dynamics(sim, &now);
        for (k = 0; k < n; k++) {           /* semi-implicit (symplectic) Euler */
            sim->integral[k] += dt * (now.q_ref[k] - sim->q[k]);
            sim->qd[k] += dt * sim->qdd[k];
            sim->q[k] += dt * sim->qd[k];
        }
        for (k = 0; k < n && fabs(sim->qd[k]) <= limit[k]; k++)    /* false for NaN too */
            ;
        if (k < n) {
            divergence->joint = k;
            divergence->time = sim->time + (s + 1) * dt;
            divergence->qd = sim->qd[k];
            divergence->limit = limit[k];
            sim->time = divergence->time;
            return -1;
        }
    }
    sim->time += h;
    memcpy(sim->feedforward, ff_end, sizeof ff_end);   /* that of `in`, as evaluate() would compute it again */
    evaluate(sim, in, 1, 1);
    return 0;
}
