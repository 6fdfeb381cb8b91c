/* kinematics.c: see kinematics.h. */
#include "kamdtw/kinematics.h"

#include <float.h>
#include <math.h>
#include <string.h>

static void compose(const KamdtwPose *a, const KamdtwPose *b, KamdtwPose *out)
{
    KamdtwPose r;
    int i, j;
    for (i = 0; i < 3; i++) {
        for (j = 0; j < 3; j++)
            r.R[3 * i + j] = a->R[3 * i] * b->R[j] + a->R[3 * i + 1] * b->R[3 + j] + a->R[3 * i + 2] * b->R[6 + j];
        r.p[i] = a->R[3 * i] * b->p[0] + a->R[3 * i + 1] * b->p[1] + a->R[3 * i + 2] * b->p[2] + a->p[i];
    }
    *out = r;
}

void kamdtw_pose_from_xyz_rpy(KamdtwPose *pose, double x, double y, double z,
                              double roll, double pitch, double yaw)
{
    double cr = cos(roll), sr = sin(roll), cp = cos(pitch), sp = sin(pitch), cy = cos(yaw), sy = sin(yaw);
    double R[9] = {cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr,
                   sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr,
                   -sp, cp * sr, cp * cr};
    memcpy(pose->R, R, sizeof R);
    pose->p[0] = x;
    pose->p[1] = y;
    pose->p[2] = z;
}

int kamdtw_normalize(double v[3])
{
    double big = fmax(fabs(v[0]), fmax(fabs(v[1]), fabs(v[2]))), u[3], n;
    int e, i;
    if (!(big >= DBL_MIN) || !isfinite(big))
        return 0;
    /* Scaled by a power of two near the largest component first, so that no square overflows or
     * underflows. Scaling by a power of two is exact: wherever the plain formula neither overflows nor
     * underflows, the result is bit for bit what it gives. */
    frexp(big, &e);
    for (i = 0; i < 3; i++)
        u[i] = ldexp(v[i], -e);
    n = sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
    for (i = 0; i < 3; i++)
        v[i] = u[i] / n;
    return 1;
}

/* Rz(theta) Tz(d) and Rx(alpha) Tx(a): the two halves of every DH row, in both conventions. */
static void z_screw(double theta, double d, KamdtwPose *t)
{
    double c = cos(theta), s = sin(theta);
    double R[9] = {c, -s, 0, s, c, 0, 0, 0, 1};
    memcpy(t->R, R, sizeof R);
    t->p[0] = 0;
    t->p[1] = 0;
    t->p[2] = d;
}

static void x_screw(double alpha, double a, KamdtwPose *t)
{
    double c = cos(alpha), s = sin(alpha);
    double R[9] = {1, 0, 0, 0, c, -s, 0, s, c};
    memcpy(t->R, R, sizeof R);
    t->p[0] = a;
    t->p[1] = 0;
    t->p[2] = 0;
}

static void take_axis(const KamdtwPose *frame, double dir[3], double point[3])
{
    dir[0] = frame->R[2];
    dir[1] = frame->R[5];
    dir[2] = frame->R[8];
    point[0] = frame->p[0];
    point[1] = frame->p[1];
    point[2] = frame->p[2];
}

void kamdtw_forward(const KamdtwChain *chain, const double *q,
                    double axis_dir[][3], double axis_point[][3], KamdtwPose *tcp)
{
    static const KamdtwPose identity = {{1, 0, 0, 0, 1, 0, 0, 0, 1}, {0, 0, 0}};
    KamdtwPose frame = identity, zs, xs;
    int k;
    for (k = 0; k < chain->n_joints; k++) {
        int prismatic = chain->type[k] == KAMDTW_PRISMATIC;
        double theta = chain->offset[k] + (prismatic ? 0.0 : q[k]);
        double d = chain->d[k] + (prismatic ? q[k] : 0.0);
        z_screw(theta, d, &zs);
        x_screw(chain->alpha[k], chain->a[k], &xs);
        if (chain->convention == KAMDTW_DH_STANDARD) {
            take_axis(&frame, axis_dir[k], axis_point[k]);       /* about z_(k-1) */
            compose(&frame, &zs, &frame);
            compose(&frame, &xs, &frame);
        } else {
            compose(&frame, &xs, &frame);
            take_axis(&frame, axis_dir[k], axis_point[k]);       /* about z_k */
            compose(&frame, &zs, &frame);
        }
    }
    compose(&frame, &chain->tool, tcp);
}

void kamdtw_signed_levers(const KamdtwChain *chain, const KamdtwForce *force, const double *q, double *lever)
{
    double dir[KAMDTW_MAX_JOINTS][3], point[KAMDTW_MAX_JOINTS][3], f[3];
    KamdtwPose tcp;
    int k, i;

    kamdtw_forward(chain, q, dir, point, &tcp);
    if (force->frame == KAMDTW_FORCE_TOOL) {          /* eq. 7 the other way round: tool -> base */
        for (i = 0; i < 3; i++)
            f[i] = tcp.R[3 * i] * force->direction[0] + tcp.R[3 * i + 1] * force->direction[1] +
                   tcp.R[3 * i + 2] * force->direction[2];
    } else {
        memcpy(f, force->direction, sizeof f);
    }
    for (k = 0; k < chain->n_joints; k++) {
        const double *z = dir[k];
        if (chain->type[k] == KAMDTW_PRISMATIC) {
            lever[k] = z[0] * f[0] + z[1] * f[1] + z[2] * f[2];
        } else {
            /* Eqs. 3-10 in base coordinates: the z component (in the joint frame) of lever x force
             * is z . (r x f); the lever's component along z drops out of it, as eq. 4 drops it. */
            double r[3] = {tcp.p[0] - point[k][0], tcp.p[1] - point[k][1], tcp.p[2] - point[k][2]};
            double m[3] = {r[1] * f[2] - r[2] * f[1], r[2] * f[0] - r[0] * f[2], r[0] * f[1] - r[1] * f[0]};
            lever[k] = z[0] * m[0] + z[1] * m[1] + z[2] * m[2];
        }
    }
}

void kamdtw_lever_lengths(const KamdtwChain *chain, const KamdtwForce *force, const double *q, double *lever)
{
    int k;
    kamdtw_signed_levers(chain, force, q, lever);
    for (k = 0; k < chain->n_joints; k++)
        lever[k] = fabs(lever[k]);
}

static void cross(const double a[3], const double b[3], double out[3])
{
    double r[3] = {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
    memcpy(out, r, sizeof r);
}

/* Column k of J_v at the point p: z_k x (p - p_k) for a revolute joint, z_k for a prismatic one. */
static void velocity_column(const KamdtwChain *chain, int k, const double dir[][3], const double point[][3],
                            const double p[3], double col[3])
{
    if (chain->type[k] == KAMDTW_PRISMATIC) {
        memcpy(col, dir[k], 3 * sizeof(double));
    } else {
        double r[3] = {p[0] - point[k][0], p[1] - point[k][1], p[2] - point[k][2]};
        cross(dir[k], r, col);
    }
}

/* The TCP point's acceleration from the joint axes of kamdtw_forward. Axis k (its direction z_k and
 * its point p_k) is fixed to the body that joints 1..k-1 move, in both DH conventions, so it turns
 * with w_k = sum_(j<k, revolute) z_j qd_j and p_k moves with v_k = sum_(j<k) J_v,j(p_k) qd_j:
 * d/dt z_k x (c - p_k) = (w_k x z_k) x (c - p_k) + z_k x (v_c - v_k), and d/dt z_k = w_k x z_k. */
static void acceleration_from_axes(const KamdtwChain *chain, const double dir[][3], const double point[][3],
                                   const double c[3], const double *qd, const double *qdd, double a[3])
{
    double v_c[3] = {0, 0, 0}, w[3] = {0, 0, 0}, col[3];
    int n = chain->n_joints, k, j, i;
    for (k = 0; k < n; k++) {
        velocity_column(chain, k, dir, point, c, col);
        for (i = 0; i < 3; i++)
            v_c[i] += col[i] * qd[k];
    }
    a[0] = a[1] = a[2] = 0.0;
    for (k = 0; k < n; k++) {
        double z_dot[3], jdot[3];
        velocity_column(chain, k, dir, point, c, col);
        cross(w, dir[k], z_dot);
        if (chain->type[k] == KAMDTW_PRISMATIC) {
            memcpy(jdot, z_dot, sizeof jdot);
        } else {
            double r[3] = {c[0] - point[k][0], c[1] - point[k][1], c[2] - point[k][2]}, v_k[3] = {0, 0, 0};
            double rel[3], t1[3], t2[3];
            for (j = 0; j < k; j++) {
                double cj[3];
                velocity_column(chain, j, dir, point, point[k], cj);
                for (i = 0; i < 3; i++)
                    v_k[i] += cj[i] * qd[j];
            }
            for (i = 0; i < 3; i++)
                rel[i] = v_c[i] - v_k[i];
            cross(z_dot, r, t1);
            cross(dir[k], rel, t2);
            for (i = 0; i < 3; i++)
                jdot[i] = t1[i] + t2[i];
        }
        for (i = 0; i < 3; i++)
            a[i] += col[i] * qdd[k] + jdot[i] * qd[k];
        if (chain->type[k] == KAMDTW_REVOLUTE)
            for (i = 0; i < 3; i++)
                w[i] += dir[k][i] * qd[k];
    }
}

void kamdtw_tcp_acceleration(const KamdtwChain *chain, const double *q, const double *qd, const double *qdd,
                             double acceleration[3])
{
    double dir[KAMDTW_MAX_JOINTS][3], point[KAMDTW_MAX_JOINTS][3];
    KamdtwPose tcp;
    kamdtw_forward(chain, q, dir, point, &tcp);
    acceleration_from_axes(chain, (const double(*)[3])dir, (const double(*)[3])point, tcp.p, qd, qdd, acceleration);
}

void kamdtw_payload_levers(const KamdtwChain *chain, const double down[3], double gravity, const double *q,
                           const double *qd, const double *qdd, double *lever, double *acceleration)
{
    double dir[KAMDTW_MAX_JOINTS][3], point[KAMDTW_MAX_JOINTS][3], a[3], f[3], col[3];
    KamdtwPose tcp;
    int k, i;
    kamdtw_forward(chain, q, dir, point, &tcp);
    acceleration_from_axes(chain, (const double(*)[3])dir, (const double(*)[3])point, tcp.p, qd, qdd, a);
    for (i = 0; i < 3; i++)
        f[i] = down[i] - a[i] / gravity;      /* (g - a) / |g|: not a unit vector, its length matters */
    for (k = 0; k < chain->n_joints; k++) {
        velocity_column(chain, k, (const double(*)[3])dir, (const double(*)[3])point, tcp.p, col);
        lever[k] = col[0] * f[0] + col[1] * f[1] + col[2] * f[2];
    }
    if (acceleration != NULL)
        memcpy(acceleration, a, sizeof a);
}

/* The tool frame's angular velocity and acceleration from the joint axes: w = sum z_k qd_k and
 * alpha = sum z_k qdd_k + (w_k x z_k) qd_k over the revolute joints, w_k the angular velocity of the
 * body axis k is fixed to (joints 1..k-1): d/dt z_k = w_k x z_k, the rotation part of dJ/dt. */
static void rotation_from_axes(const KamdtwChain *chain, const double dir[][3], const double *qd, const double *qdd,
                               double omega[3], double alpha[3])
{
    int k, i;
    omega[0] = omega[1] = omega[2] = 0.0;
    alpha[0] = alpha[1] = alpha[2] = 0.0;
    for (k = 0; k < chain->n_joints; k++) {
        double z_dot[3];
        if (chain->type[k] != KAMDTW_REVOLUTE)
            continue;
        cross(omega, dir[k], z_dot);
        for (i = 0; i < 3; i++) {
            alpha[i] += dir[k][i] * qdd[k] + z_dot[i] * qd[k];
            omega[i] += dir[k][i] * qd[k];
        }
    }
}

void kamdtw_tool_rotation(const KamdtwChain *chain, const double *q, const double *qd, const double *qdd,
                          double omega[3], double alpha[3])
{
    double dir[KAMDTW_MAX_JOINTS][3], point[KAMDTW_MAX_JOINTS][3];
    KamdtwPose tcp;
    kamdtw_forward(chain, q, dir, point, &tcp);
    rotation_from_axes(chain, (const double(*)[3])dir, qd, qdd, omega, alpha);
}

/* out = S v for the symmetric S given as xx, xy, xz, yy, yz, zz. */
static void symmetric_times(const double s[6], const double v[3], double out[3])
{
    double r[3] = {s[0] * v[0] + s[1] * v[1] + s[2] * v[2], s[1] * v[0] + s[3] * v[1] + s[4] * v[2],
                   s[2] * v[0] + s[4] * v[1] + s[5] * v[2]};
    memcpy(out, r, sizeof r);
}

static void rotate(const double R[9], const double v[3], double out[3])
{
    double r[3] = {R[0] * v[0] + R[1] * v[1] + R[2] * v[2], R[3] * v[0] + R[4] * v[1] + R[5] * v[2],
                   R[6] * v[0] + R[7] * v[1] + R[8] * v[2]};
    memcpy(out, r, sizeof r);
}

static void rotate_back(const double R[9], const double v[3], double out[3])     /* R^T v */
{
    double r[3] = {R[0] * v[0] + R[3] * v[1] + R[6] * v[2], R[1] * v[0] + R[4] * v[1] + R[7] * v[2],
                   R[2] * v[0] + R[5] * v[1] + R[8] * v[2]};
    memcpy(out, r, sizeof r);
}

void kamdtw_wrench_levers(const KamdtwChain *chain, const KamdtwPayload *payload, const double down[3],
                          double gravity, const double *q, const double *qd, const double *qdd, double *lever)
{
    double dir[KAMDTW_MAX_JOINTS][3], point[KAMDTW_MAX_JOINTS][3], r[3], c[3], a[3], f[3], n[3], col[3];
    double omega[3], alpha[3], w_tool[3], a_tool[3], iw[3], ia[3], gyro[3], euler[3], euler_base[3];
    KamdtwPose tcp;
    int k, i;
    kamdtw_forward(chain, q, dir, point, &tcp);
    rotate(tcp.R, payload->com, r);                          /* tool point -> centre of mass, base frame */
    for (i = 0; i < 3; i++)
        c[i] = tcp.p[i] + r[i];
    acceleration_from_axes(chain, (const double(*)[3])dir, (const double(*)[3])point, c, qd, qdd, a);
    rotation_from_axes(chain, (const double(*)[3])dir, qd, qdd, omega, alpha);
    /* I alpha + w x I w in the tool frame, where the inertia is constant, then back in the base frame */
    rotate_back(tcp.R, omega, w_tool);
    rotate_back(tcp.R, alpha, a_tool);
    symmetric_times(payload->inertia, w_tool, iw);
    symmetric_times(payload->inertia, a_tool, ia);
    cross(w_tool, iw, gyro);
    for (i = 0; i < 3; i++)
        euler[i] = ia[i] + gyro[i];
    rotate(tcp.R, euler, euler_base);
    for (i = 0; i < 3; i++)
        f[i] = gravity * down[i] - a[i];                     /* per unit mass: g - a_c */
    cross(r, f, n);
    for (i = 0; i < 3; i++)
        n[i] -= euler_base[i];
    for (k = 0; k < chain->n_joints; k++) {
        velocity_column(chain, k, (const double(*)[3])dir, (const double(*)[3])point, tcp.p, col);
        lever[k] = col[0] * f[0] + col[1] * f[1] + col[2] * f[2];
        if (chain->type[k] == KAMDTW_REVOLUTE)
            lever[k] += dir[k][0] * n[0] + dir[k][1] * n[1] + dir[k][2] * n[2];
        lever[k] /= gravity;                                 /* per unit of weight, as the payload's levers */
    }
}

void kamdtw_payload_per_mass(double mass, const double com[3], const double inertia[6], KamdtwPayload *payload)
{
    int i;
    memcpy(payload->com, com, sizeof payload->com);
    for (i = 0; i < 6; i++)
        payload->inertia[i] = inertia[i] / mass;
}
