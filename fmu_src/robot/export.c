/* export.c: a flat C API over the robot dynamics for foreign callers (the harness's ctypes binding,
 * used by tests against pinocchio and by benchmarks). Not part of the FMUs.
 *
 * A model travels as one array of doubles: per joint 21 values (origin x y z roll pitch yaw,
 * axis x y z, type, mass, com x y z, inertia xx xy xz yy yz zz, armature), then the tool
 * (x y z roll pitch yaw) and gravity (x y z). A body (payload) is 10 values: mass, com, inertia. */
#include <math.h>
#include <string.h>

#include "robot/dynamics.h"

#if defined(_WIN32)
#define ROBOT_API __declspec(dllexport)
#else
#define ROBOT_API __attribute__((visibility("default")))
#endif

#define PER_JOINT 21

static int unpack(int n, const double *v, RobotModel *m)
{
    int k, i;
    if (n < 1 || n > ROBOT_MAX_JOINTS)
        return -1;
    memset(m, 0, sizeof *m);
    m->n = n;
    for (k = 0; k < n; k++, v += PER_JOINT) {
        for (i = 0; i < 3; i++) {
            m->origin_p[k][i] = v[i];
            m->axis[k][i] = v[6 + i];
            m->com[k][i] = v[11 + i];
        }
        robot_rpy_matrix(v[3], v[4], v[5], m->origin_R[k]);
        m->type[k] = v[9] != 0.0 ? ROBOT_PRISMATIC : ROBOT_REVOLUTE;
        m->mass[k] = v[10];
        for (i = 0; i < 6; i++)
            m->inertia[k][i] = v[14 + i];
        m->armature[k] = v[20];
    }
    for (i = 0; i < 3; i++) {
        m->tool_p[i] = v[i];
        m->gravity[i] = v[6 + i];
    }
    robot_rpy_matrix(v[3], v[4], v[5], m->tool_R);
    return 0;
}

static void body_of(const double *b, RobotBody *body)
{
    int i;
    body->mass = b[0];
    for (i = 0; i < 3; i++)
        body->com[i] = b[1 + i];
    for (i = 0; i < 6; i++)
        body->inertia[i] = b[4 + i];
}

/* The model and, if given, the body at the TCP, into data's inertias. */
static int prepare(int n, const double *model_values, const double *body_values, RobotModel *model, RobotData *data)
{
    RobotBody body;
    if (unpack(n, model_values, model) != 0)
        return -1;
    if (body_values)
        body_of(body_values, &body);
    robot_set_inertias(model, data, body_values ? &body : NULL);
    return 0;
}

ROBOT_API int robot_api_rnea(int n, const double *model_values, const double *body_values, const double *q,
                             const double *qd, const double *qdd, const double *fext, double *tau)
{
    RobotModel model;
    RobotData data;
    if (prepare(n, model_values, body_values, &model, &data) != 0)
        return -1;
    robot_rnea(&model, &data, q, qd, qdd, (const double (*)[6])fext, tau);
    return 0;
}

ROBOT_API int robot_api_forward_dynamics(int n, const double *model_values, const double *body_values, const double *q,
                            const double *qd, const double *tau, const double *fext, double *qdd)
{
    RobotModel model;
    RobotData data;
    if (prepare(n, model_values, body_values, &model, &data) != 0)
        return -1;
    robot_forward_dynamics(&model, &data, q, qd, tau, (const double (*)[6])fext, qdd);
    return 0;
}

ROBOT_API int robot_api_tcp_pose(int n, const double *model_values, const double *q, double *R, double *p)
{
    RobotModel model;
    RobotData data;
    if (unpack(n, model_values, &model) != 0)
        return -1;
    robot_kinematics(&model, &data, q);
    robot_tcp_pose(&model, &data, R, p);
    return 0;
}
