/* dynamics.c: see dynamics.h. Featherstone's RNEA and CRBA on spatial vectors in the base frame
 * about its origin: each link's rigid-body inertia is moved there once per call (10 numbers),
 * after which going up or down the chain is a plain sum, and the inertia of a subtree is the sum
 * of its links'. Forward dynamics solves M(q) qdd = tau - bias by Cholesky: for the 6-7 joints of
 * an arm that is fewer operations than the articulated-body algorithm's dense 6x6 updates. */
#include "robot/dynamics.h"

#include <float.h>
#include <math.h>
#include <string.h>


/* ---------------------------------------------------------------- 3-vectors and rotations */

static inline void cross3(const double a[3], const double b[3], double out[3])
{
    double r[3] = {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
    memcpy(out, r, sizeof r);
}

static inline void mat_vec(const double R[9], const double x[3], double out[3])   /* R x */
{
    double r[3] = {R[0] * x[0] + R[1] * x[1] + R[2] * x[2], R[3] * x[0] + R[4] * x[1] + R[5] * x[2],
                   R[6] * x[0] + R[7] * x[1] + R[8] * x[2]};
    memcpy(out, r, sizeof r);
}

static inline void mat_t_vec(const double R[9], const double x[3], double out[3]) /* R^T x */
{
    double r[3] = {R[0] * x[0] + R[3] * x[1] + R[6] * x[2], R[1] * x[0] + R[4] * x[1] + R[7] * x[2],
                   R[2] * x[0] + R[5] * x[1] + R[8] * x[2]};
    memcpy(out, r, sizeof r);
}

/* out = A B; out may not alias A or B (3x3, row-major, unrolled: kinematics run it every step). */
static inline void mat_mul_to(const double *A, const double *B, double *out)
{
    out[0] = A[0] * B[0] + A[1] * B[3] + A[2] * B[6];
    out[1] = A[0] * B[1] + A[1] * B[4] + A[2] * B[7];
    out[2] = A[0] * B[2] + A[1] * B[5] + A[2] * B[8];
    out[3] = A[3] * B[0] + A[4] * B[3] + A[5] * B[6];
    out[4] = A[3] * B[1] + A[4] * B[4] + A[5] * B[7];
    out[5] = A[3] * B[2] + A[4] * B[5] + A[5] * B[8];
    out[6] = A[6] * B[0] + A[7] * B[3] + A[8] * B[6];
    out[7] = A[6] * B[1] + A[7] * B[4] + A[8] * B[7];
    out[8] = A[6] * B[2] + A[7] * B[5] + A[8] * B[8];
}

static inline void mat_mul(const double A[9], const double B[9], double out[9])
{
    double r[9];
    mat_mul_to(A, B, r);
    memcpy(out, r, sizeof r);
}

/* Rotation by angle about a unit axis (Rodrigues). */
static inline void axis_angle(const double k[3], double angle, double R[9])
{
    double c = cos(angle), s = sin(angle), v = 1.0 - c;
    R[0] = c + k[0] * k[0] * v;        R[1] = k[0] * k[1] * v - k[2] * s; R[2] = k[0] * k[2] * v + k[1] * s;
    R[3] = k[1] * k[0] * v + k[2] * s; R[4] = c + k[1] * k[1] * v;        R[5] = k[1] * k[2] * v - k[0] * s;
    R[6] = k[2] * k[0] * v - k[1] * s; R[7] = k[2] * k[1] * v + k[0] * s; R[8] = c + k[2] * k[2] * v;
}

/* ---------------------------------------------------------------- spatial algebra
 * A link transform (R, p): child frame in parent frame. Motion vectors m = (w; v) and force
 * vectors f = (n; f) map child <- parent and parent <- child as below. */



static inline void motion_cross_motion(const double v[6], const double m[6], double out[6])  /* v x m */
{
    double a[3], b[3], c[3];
    cross3(v, m, a);
    cross3(v, m + 3, b);
    cross3(v + 3, m, c);
    out[0] = a[0]; out[1] = a[1]; out[2] = a[2];
    out[3] = b[0] + c[0]; out[4] = b[1] + c[1]; out[5] = b[2] + c[2];
}

static inline void motion_cross_force(const double v[6], const double f[6], double out[6])   /* v x* f */
{
    double a[3], b[3], c[3];
    cross3(v, f, a);
    cross3(v + 3, f + 3, b);
    cross3(v, f + 3, c);
    out[0] = a[0] + b[0]; out[1] = a[1] + b[1]; out[2] = a[2] + b[2];
    out[3] = c[0]; out[4] = c[1]; out[5] = c[2];
}

/* I x for a rigid body's spatial inertia about the base origin, I = [Io  [h]x; -[h]x  m 1]:
 * (Io w + h x v; m v - h x w) for x = (w; v), in 24 multiplications. */
static inline void body_times(const RobotInertia *I, const double x[6], double out[6])
{
    const double *w = x, *v = x + 3, *h = I->h, *J = I->I;
    double r[6];
    r[0] = J[0] * w[0] + J[1] * w[1] + J[2] * w[2] + (h[1] * v[2] - h[2] * v[1]);
    r[1] = J[1] * w[0] + J[3] * w[1] + J[4] * w[2] + (h[2] * v[0] - h[0] * v[2]);
    r[2] = J[2] * w[0] + J[4] * w[1] + J[5] * w[2] + (h[0] * v[1] - h[1] * v[0]);
    r[3] = I->m * v[0] - (h[1] * w[2] - h[2] * w[1]);
    r[4] = I->m * v[1] - (h[2] * w[0] - h[0] * w[2]);
    r[5] = I->m * v[2] - (h[0] * w[1] - h[1] * w[0]);
    memcpy(out, r, sizeof r);
}

/* ---------------------------------------------------------------- algorithms */

int robot_normalize(double v[3])
{
    double big = fmax(fabs(v[0]), fmax(fabs(v[1]), fabs(v[2]))), n;
    int e, i;
    if (!(big >= DBL_MIN) || !isfinite(big))
        return 0;
    frexp(big, &e);                         /* an exact power-of-two scaling: no square over- or underflows */
    for (i = 0; i < 3; i++)
        v[i] = ldexp(v[i], -e);
    n = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    for (i = 0; i < 3; i++)
        v[i] /= n;
    return 1;
}

void robot_rpy_matrix(double roll, double pitch, double yaw, double R[9])
{
    double cr = cos(roll), sr = sin(roll), cp = cos(pitch), sp = sin(pitch), cy = cos(yaw), sy = sin(yaw);
    R[0] = cy * cp; R[1] = cy * sp * sr - sy * cr; R[2] = cy * sp * cr + sy * sr;
    R[3] = sy * cp; R[4] = sy * sp * sr + cy * cr; R[5] = sy * sp * cr - cy * sr;
    R[6] = -sp;     R[7] = cp * sr;                R[8] = cp * cr;
}

/* Ic of a body about its centre, as a full 3x3, from xx, xy, xz, yy, yz, zz. */
static void symmetric3(const double v[6], double M[9])
{
    M[0] = v[0]; M[1] = v[1]; M[2] = v[2];
    M[3] = v[1]; M[4] = v[3]; M[5] = v[4];
    M[6] = v[2]; M[7] = v[4]; M[8] = v[5];
}

/* M += m (|d|^2 1 - d d^T): the parallel-axis shift of an inertia by d. */
static void parallel_axis(double m, const double d[3], double M[9])
{
    double dd = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    int i, j;
    for (i = 0; i < 3; i++)
        for (j = 0; j < 3; j++)
            M[3 * i + j] += m * ((i == j ? dd : 0.0) - d[i] * d[j]);
}

/* out = R S R^T for a symmetric S (full 3x3): T = R S, then the upper triangle of T R^T, mirrored. */
static inline void rotate_symmetric(const double *R, const double *S, double *out)
{
    double t[9];
    mat_mul_to(R, S, t);
    out[0] = t[0] * R[0] + t[1] * R[1] + t[2] * R[2];
    out[1] = out[3] = t[0] * R[3] + t[1] * R[4] + t[2] * R[5];
    out[2] = out[6] = t[0] * R[6] + t[1] * R[7] + t[2] * R[8];
    out[4] = t[3] * R[3] + t[4] * R[4] + t[5] * R[5];
    out[5] = out[7] = t[3] * R[6] + t[4] * R[7] + t[5] * R[8];
    out[8] = t[6] * R[6] + t[7] * R[7] + t[8] * R[8];
}

void robot_set_inertias(const RobotModel *model, RobotData *data, const RobotBody *body)
{
    int k, i;
    for (k = 0; k < model->n; k++) {
        data->mass[k] = model->mass[k];
        memcpy(data->com[k], model->com[k], sizeof data->com[k]);
        symmetric3(model->inertia[k], data->Ic[k]);
    }
    if (body != NULL && body->mass > 0.0 && model->n > 0) {
        /* The body's centre and inertia axes in the last link's frame: c = p_tool + R_tool c_b,
         * I = R_tool Ib R_tool^T. */
        const double *Rt = model->tool_R;
        int last = model->n - 1;
        double c[3], Ib[9], Il[9], m1 = data->mass[last], m = m1 + body->mass;
        double merged[3], d1[3], d2[3];
        symmetric3(body->inertia, Ib);
        mat_vec(Rt, body->com, c);
        for (i = 0; i < 3; i++)
            c[i] += model->tool_p[i];
        rotate_symmetric(Rt, Ib, Il);
        /* the link and the body as one rigid body: mass, centre, inertia about that centre */
        for (i = 0; i < 3; i++) {
            merged[i] = (m1 * data->com[last][i] + body->mass * c[i]) / m;
            d1[i] = data->com[last][i] - merged[i];
            d2[i] = c[i] - merged[i];
        }
        parallel_axis(m1, d1, data->Ic[last]);
        for (i = 0; i < 9; i++)
            data->Ic[last][i] += Il[i];
        parallel_axis(body->mass, d2, data->Ic[last]);
        data->mass[last] = m;
        memcpy(data->com[last], merged, sizeof merged);
    }
}

/* Link poses in the base frame, from the ones relative to the parents. */
static void world_poses(const RobotModel *model, RobotData *data)
{
    int k, i;
    double t[3];
    memcpy(data->Rw[0], data->R[0], sizeof data->R[0]);
    memcpy(data->pw[0], data->p[0], sizeof data->p[0]);
    for (k = 1; k < model->n; k++) {
        mat_mul_to(data->Rw[k - 1], data->R[k], data->Rw[k]);
        mat_vec(data->Rw[k - 1], data->p[k], t);
        for (i = 0; i < 3; i++)
            data->pw[k][i] = data->pw[k - 1][i] + t[i];
    }
}

/* R = O R_axis(angle) for a coordinate axis: column `axis` of O stays, columns u and w turn. */
static inline void rotate_columns(const double *O, double *R, const int axis, const int u, const int w, double c,
                                  double s)
{
    int i;
    for (i = 0; i < 3; i++) {
        R[3 * i + axis] = O[3 * i + axis];
        R[3 * i + u] = O[3 * i + u] * c + O[3 * i + w] * s;
        R[3 * i + w] = O[3 * i + w] * c - O[3 * i + u] * s;
    }
}

void robot_kinematics(const RobotModel *model, RobotData *data, const double *q)
{
    int k, i;
    for (k = 0; k < model->n; k++) {
        const double *ax = model->axis[k];
        const int axis = ax[0] == 1.0 && ax[1] == 0.0 && ax[2] == 0.0 ? 0 :
                         ax[0] == 0.0 && ax[1] == 1.0 && ax[2] == 0.0 ? 1 :
                         ax[0] == 0.0 && ax[1] == 0.0 && ax[2] == 1.0 ? 2 : -1;
        data->axis[k] = axis;
        if (model->type[k] == ROBOT_REVOLUTE) {
            const double *O = model->origin_R[k];
            double *R = data->R[k];
            if (axis >= 0) {
                /* about a coordinate axis: O R_axis(q) only mixes the two other columns of O */
                double c = cos(q[k]), sn = sin(q[k]);
                switch (axis) {                 /* constant columns: no index arithmetic */
                case 0: rotate_columns(O, R, 0, 1, 2, c, sn); break;
                case 1: rotate_columns(O, R, 1, 2, 0, c, sn); break;
                default: rotate_columns(O, R, 2, 0, 1, c, sn); break;
                }
            } else {
                double Rj[9];
                axis_angle(ax, q[k], Rj);
                mat_mul_to(O, Rj, R);
            }
            memcpy(data->p[k], model->origin_p[k], sizeof data->p[k]);
        } else {
            double pj[3] = {ax[0] * q[k], ax[1] * q[k], ax[2] * q[k]}, t[3];
            memcpy(data->R[k], model->origin_R[k], sizeof data->R[k]);
            mat_vec(model->origin_R[k], pj, t);
            for (i = 0; i < 3; i++)
                data->p[k][i] = model->origin_p[k][i] + t[i];
        }
    }
    world_poses(model, data);
}


void robot_tcp_pose(const RobotModel *model, const RobotData *data, double R[9], double p[3])
{
    int last = model->n - 1, i;
    double t[3];
    mat_mul(data->Rw[last], model->tool_R, R);
    mat_vec(data->Rw[last], model->tool_p, t);
    for (i = 0; i < 3; i++)
        p[i] = data->pw[last][i] + t[i];
}

void robot_point_force(const RobotData *data, int link, const double f_base[3], const double point[3],
                       double wrench[6])
{
    double f[3], n[3];
    mat_t_vec(data->Rw[link], f_base, f);
    cross3(point, f, n);
    wrench[0] = n[0]; wrench[1] = n[1]; wrench[2] = n[2];
    wrench[3] = f[0]; wrench[4] = f[1]; wrench[5] = f[2];
}

static inline double dot6(const double a[6], const double b[6])
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3] + a[4] * b[4] + a[5] * b[5];
}

/* Base acceleration -g: gravity enters as an upward acceleration of the base (Featherstone). */
static inline void base_motion(const RobotModel *model, double v0[6], double a0[6])
{
    memset(v0, 0, 6 * sizeof(double));
    a0[0] = a0[1] = a0[2] = 0.0;
    a0[3] = -model->gravity[0];
    a0[4] = -model->gravity[1];
    a0[5] = -model->gravity[2];
}


/* Base-frame quantities of the current kinematics, about the base origin: every link's rigid-body
 * inertia and every joint's motion subspace. */
static void base_frame_quantities(const RobotModel *model, RobotData *data)
{
    int k;
    for (k = 0; k < model->n; k++) {
        const double *R = data->Rw[k], *p = data->pw[k];
        RobotInertia *I = &data->Iw[k];
        double c[3], Icw[9], z[3], m = data->mass[k], cc;
        mat_vec(R, data->com[k], c);
        c[0] += p[0];
        c[1] += p[1];
        c[2] += p[2];
        rotate_symmetric(R, data->Ic[k], Icw);
        cc = c[0] * c[0] + c[1] * c[1] + c[2] * c[2];     /* Io = Ic + m (|c|^2 1 - c c^T) */
        I->m = m;
        I->h[0] = m * c[0]; I->h[1] = m * c[1]; I->h[2] = m * c[2];
        I->I[0] = Icw[0] + m * (cc - c[0] * c[0]);
        I->I[1] = Icw[1] - m * c[0] * c[1];
        I->I[2] = Icw[2] - m * c[0] * c[2];
        I->I[3] = Icw[4] + m * (cc - c[1] * c[1]);
        I->I[4] = Icw[5] - m * c[1] * c[2];
        I->I[5] = Icw[8] + m * (cc - c[2] * c[2]);
        if (data->axis[k] >= 0) {                 /* a coordinate axis: a column of R */
            z[0] = R[data->axis[k]];
            z[1] = R[3 + data->axis[k]];
            z[2] = R[6 + data->axis[k]];
        } else {
            mat_vec(R, model->axis[k], z);
        }
        if (model->type[k] == ROBOT_REVOLUTE) {   /* about an axis through p: (z; p x z) at the origin */
            double pz[3];
            cross3(p, z, pz);
            data->Sw[k][0] = z[0]; data->Sw[k][1] = z[1]; data->Sw[k][2] = z[2];
            data->Sw[k][3] = pz[0]; data->Sw[k][4] = pz[1]; data->Sw[k][5] = pz[2];
        } else {
            data->Sw[k][0] = data->Sw[k][1] = data->Sw[k][2] = 0.0;
            data->Sw[k][3] = z[0]; data->Sw[k][4] = z[1]; data->Sw[k][5] = z[2];
        }
    }
}

/* A link-frame wrench (about the link origin) in the base frame about the base origin. */
static void wrench_to_base(const RobotData *data, int k, const double w[6], double out[6])
{
    double f[3], n[3], pf[3];
    mat_vec(data->Rw[k], w + 3, f);
    mat_vec(data->Rw[k], w, n);
    cross3(data->pw[k], f, pf);
    out[0] = n[0] + pf[0]; out[1] = n[1] + pf[1]; out[2] = n[2] + pf[2];
    out[3] = f[0]; out[4] = f[1]; out[5] = f[2];
}

/* The RNEA's two passes at the current base-frame quantities; qdd NULL means zero (the bias). */
static void rnea_passes(const RobotModel *model, RobotData *data, const double *qd, const double *qdd,
                        const double (*fext)[6], double *tau)
{
    double v[6], a[6], tmp[6], h[6], fw[6];
    int k, i;
    base_motion(model, v, a);
    for (k = 0; k < model->n; k++) {
        const double *S = data->Sw[k];
        for (i = 0; i < 6; i++)
            v[i] += S[i] * qd[k];
        if (qdd)
            for (i = 0; i < 6; i++)
                a[i] += S[i] * qdd[k];
        motion_cross_motion(v, S, tmp);
        for (i = 0; i < 6; i++)
            a[i] += tmp[i] * qd[k];
        memcpy(data->v[k], v, sizeof v);
        memcpy(data->a[k], a, sizeof a);
        body_times(&data->Iw[k], a, data->f[k]);
        body_times(&data->Iw[k], v, h);
        motion_cross_force(v, h, tmp);
        for (i = 0; i < 6; i++)
            data->f[k][i] += tmp[i];
        if (fext) {
            wrench_to_base(data, k, fext[k], fw);
            for (i = 0; i < 6; i++)
                data->f[k][i] -= fw[i];
        }
    }
    for (k = model->n - 1; k >= 0; k--) {
        tau[k] = dot6(data->Sw[k], data->f[k]) + (qdd ? model->armature[k] * qdd[k] : 0.0);
        if (k > 0)
            for (i = 0; i < 6; i++)                 /* one frame for all links: forces just add */
                data->f[k - 1][i] += data->f[k][i];
    }
}

void robot_rnea(const RobotModel *model, RobotData *data, const double *q, const double *qd,
                const double *qdd, const double (*fext)[6], double *tau)
{
    robot_kinematics(model, data, q);
    base_frame_quantities(model, data);
    rnea_passes(model, data, qd, qdd, fext, tau);
}

void robot_forward_dynamics(const RobotModel *model, RobotData *data, const double *q, const double *qd,
                            const double *tau, const double (*fext)[6], double *qdd)
{
    robot_kinematics(model, data, q);
    robot_forward_dynamics_at_kinematics(model, data, qd, tau, fext, qdd);
}

/* The joint-space inertia matrix (CRBA): in one frame, the inertia of the subtree below joint j is
 * the sum of its links', and M_ij = S_i . (I_subtree(j) S_j) for i <= j; plus the armature. */
static void mass_matrix(const RobotModel *model, RobotData *data, double *M)
{
    const int n = model->n;
    RobotInertia sub = data->Iw[n - 1];
    double F[6];
    int i, j;
    for (j = n - 1; j >= 0; j--) {
        if (j < n - 1) {
            const RobotInertia *I = &data->Iw[j];
            sub.m += I->m;
            for (i = 0; i < 3; i++)
                sub.h[i] += I->h[i];
            for (i = 0; i < 6; i++)
                sub.I[i] += I->I[i];
        }
        body_times(&sub, data->Sw[j], F);
        for (i = 0; i <= j; i++)
            M[i * n + j] = M[j * n + i] = dot6(data->Sw[i], F);
        M[j * n + j] += model->armature[j];
    }
}

/* Solves M x = b in place of b for a symmetric positive-definite M (Cholesky, M overwritten by L in
 * its lower triangle; the diagonal's reciprocals kept aside, so that one division serves a column).
 * Inlined with n a constant by cholesky_solve. */
static inline void cholesky_solve_n(const int n, double *M, double *b)
{
    double inv[ROBOT_MAX_JOINTS];
    int i, j, k;
    for (j = 0; j < n; j++) {
        double d = M[j * n + j];
        for (k = 0; k < j; k++)
            d -= M[j * n + k] * M[j * n + k];
        inv[j] = 1.0 / sqrt(d);
        for (i = j + 1; i < n; i++) {
            double x = M[i * n + j];
            for (k = 0; k < j; k++)
                x -= M[i * n + k] * M[j * n + k];
            M[i * n + j] = x * inv[j];
        }
    }
    for (i = 0; i < n; i++) {                    /* L y = b */
        for (k = 0; k < i; k++)
            b[i] -= M[i * n + k] * b[k];
        b[i] *= inv[i];
    }
    for (i = n - 1; i >= 0; i--) {               /* L^T x = y */
        for (k = i + 1; k < n; k++)
            b[i] -= M[k * n + i] * b[k];
        b[i] *= inv[i];
    }
}

static void cholesky_solve(int n, double *M, double *b)
{
    switch (n) {                                 /* the usual arms: loops of known length */
    case 6: cholesky_solve_n(6, M, b); break;
    case 7: cholesky_solve_n(7, M, b); break;
    default: cholesky_solve_n(n, M, b); break;
    }
}

void robot_mass_matrix(const RobotModel *model, RobotData *data, const double *q, double *M)
{
    robot_kinematics(model, data, q);
    base_frame_quantities(model, data);
    mass_matrix(model, data, M);
}

void robot_forward_dynamics_at_kinematics(const RobotModel *model, RobotData *data, const double *qd,
                                          const double *tau, const double (*fext)[6], double *qdd)
{
    double bias[ROBOT_MAX_JOINTS], M[ROBOT_MAX_JOINTS * ROBOT_MAX_JOINTS];
    int k;
    base_frame_quantities(model, data);
    rnea_passes(model, data, qd, NULL, fext, bias);      /* C(q, qd) qd + g(q) - J^T fext */
    mass_matrix(model, data, M);
    for (k = 0; k < model->n; k++)
        qdd[k] = tau[k] - bias[k];
    cholesky_solve(model->n, M, qdd);
}
