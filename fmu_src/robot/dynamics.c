/* dynamics.c: see dynamics.h. Featherstone's RNEA and ABA on 6x6 spatial quantities, written for
 * clarity first; every routine works in link-local frames. */
#include "robot/dynamics.h"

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

/* out = A B; out may not alias A or B (3x3, row-major, unrolled: it is the hot spot of ABA). */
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

/* out = A B^T, out not aliasing A or B. */
static inline void mat_mul_t_to(const double *A, const double *B, double *out)
{
    int i, j;
    for (i = 0; i < 3; i++)
        for (j = 0; j < 3; j++)
            out[3 * i + j] = A[3 * i] * B[3 * j] + A[3 * i + 1] * B[3 * j + 1] + A[3 * i + 2] * B[3 * j + 2];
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

static inline void motion_to_child(const double R[9], const double p[3], const double m[6], double out[6])
{
    double t[3], r[6];
    /* at the child origin the linear part is v + w x p; then both parts are rotated into the child */
    t[0] = m[3] + (m[1] * p[2] - m[2] * p[1]);
    t[1] = m[4] + (m[2] * p[0] - m[0] * p[2]);
    t[2] = m[5] + (m[0] * p[1] - m[1] * p[0]);
    mat_t_vec(R, m, r);
    mat_t_vec(R, t, r + 3);
    memcpy(out, r, sizeof r);
}

static inline void force_to_parent(const double R[9], const double p[3], const double f[6], double out[6])
{
    double n[3], lin[3], pxf[3];
    mat_vec(R, f + 3, lin);
    mat_vec(R, f, n);
    cross3(p, lin, pxf);
    out[0] = n[0] + pxf[0];
    out[1] = n[1] + pxf[1];
    out[2] = n[2] + pxf[2];
    out[3] = lin[0];
    out[4] = lin[1];
    out[5] = lin[2];
}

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

static inline void mat6_vec(const double M[36], const double x[6], double out[6])
{
    double r[6];
    int i, j;
    for (i = 0; i < 6; i++) {
        double s = 0.0;
        for (j = 0; j < 6; j++)
            s += M[6 * i + j] * x[j];
        r[i] = s;
    }
    memcpy(out, r, sizeof r);
}

/* Spatial inertia at the frame origin of a body (mass m, com c, inertia Ic about c). */
static void spatial_inertia(double m, const double c[3], const double Ic[6], double I[36])
{
    double cx[9] = {0, -c[2], c[1], c[2], 0, -c[0], -c[1], c[0], 0};
    double cc = c[0] * c[0] + c[1] * c[1] + c[2] * c[2];
    double Io[9] = {Ic[0], Ic[1], Ic[2], Ic[1], Ic[3], Ic[4], Ic[2], Ic[4], Ic[5]};
    int i, j;
    for (i = 0; i < 3; i++)
        for (j = 0; j < 3; j++)
            Io[3 * i + j] += m * ((i == j ? cc : 0.0) - c[i] * c[j]);
    memset(I, 0, 36 * sizeof(double));
    for (i = 0; i < 3; i++)
        for (j = 0; j < 3; j++) {
            I[6 * i + j] = Io[3 * i + j];
            I[6 * i + j + 3] = m * cx[3 * i + j];          /* H = Io w + m c x v */
            I[6 * (i + 3) + j] = -m * cx[3 * i + j];       /* L = m v - m c x w */
        }
    I[21] = I[28] = I[35] = m;
}

/* ---------------------------------------------------------------- algorithms */

void robot_rpy_matrix(double roll, double pitch, double yaw, double R[9])
{
    double cr = cos(roll), sr = sin(roll), cp = cos(pitch), sp = sin(pitch), cy = cos(yaw), sy = sin(yaw);
    R[0] = cy * cp; R[1] = cy * sp * sr - sy * cr; R[2] = cy * sp * cr + sy * sr;
    R[3] = sy * cp; R[4] = sy * sp * sr + cy * cr; R[5] = sy * sp * cr - cy * sr;
    R[6] = -sp;     R[7] = cp * sr;                R[8] = cp * cr;
}

void robot_set_inertias(const RobotModel *model, RobotData *data, const RobotBody *body)
{
    int k;
    for (k = 0; k < model->n; k++)
        spatial_inertia(model->mass[k], model->com[k], model->inertia[k], data->I[k]);
    if (body != NULL && body->mass > 0.0 && model->n > 0) {
        /* The body's centre and inertia axes in the last link's frame: c = p_tool + R_tool c_b,
         * I = R_tool Ib R_tool^T; spatial inertias at one origin add. */
        const double *Rt = model->tool_R;
        double c[3], Ib[9] = {body->inertia[0], body->inertia[1], body->inertia[2], body->inertia[1],
                              body->inertia[3], body->inertia[4], body->inertia[2], body->inertia[4],
                              body->inertia[5]};
        double tmp[9], RtT[9], Il[9], Ic[6], Ibody[36];
        int i, j;
        mat_vec(Rt, body->com, c);
        for (i = 0; i < 3; i++)
            c[i] += model->tool_p[i];
        for (i = 0; i < 3; i++)
            for (j = 0; j < 3; j++)
                RtT[3 * i + j] = Rt[3 * j + i];
        mat_mul(Rt, Ib, tmp);
        mat_mul(tmp, RtT, Il);
        Ic[0] = Il[0]; Ic[1] = Il[1]; Ic[2] = Il[2]; Ic[3] = Il[4]; Ic[4] = Il[5]; Ic[5] = Il[8];
        spatial_inertia(body->mass, c, Ic, Ibody);
        for (i = 0; i < 36; i++)
            data->I[model->n - 1][i] += Ibody[i];
    }
}

void robot_kinematics(const RobotModel *model, RobotData *data, const double *q)
{
    int k, i;
    for (k = 0; k < model->n; k++) {
        const double *ax = model->axis[k];
        if (model->type[k] == ROBOT_REVOLUTE) {
            double Rj[9];
            axis_angle(ax, q[k], Rj);
            mat_mul_to(model->origin_R[k], Rj, data->R[k]);
            memcpy(data->p[k], model->origin_p[k], sizeof data->p[k]);
        } else {
            double pj[3] = {ax[0] * q[k], ax[1] * q[k], ax[2] * q[k]}, t[3];
            memcpy(data->R[k], model->origin_R[k], sizeof data->R[k]);
            mat_vec(model->origin_R[k], pj, t);
            for (i = 0; i < 3; i++)
                data->p[k][i] = model->origin_p[k][i] + t[i];
        }
        memset(data->S[k], 0, sizeof data->S[k]);
        for (i = 0; i < 3; i++)
            data->S[k][(model->type[k] == ROBOT_REVOLUTE ? 0 : 3) + i] = ax[i];
    }
}

void robot_world_poses(const RobotModel *model, RobotData *data)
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

void robot_rnea(const RobotModel *model, RobotData *data, const double *q, const double *qd,
                const double *qdd, const double (*fext)[6], double *tau)
{
    double v0[6], a0[6], tmp[6], h[6];
    int k, i;
    robot_kinematics(model, data, q);
    base_motion(model, v0, a0);
    for (k = 0; k < model->n; k++) {
        const double *vp = k ? data->v[k - 1] : v0, *ap = k ? data->a[k - 1] : a0;
        motion_to_child(data->R[k], data->p[k], vp, data->v[k]);
        motion_to_child(data->R[k], data->p[k], ap, data->a[k]);
        for (i = 0; i < 6; i++) {
            data->v[k][i] += data->S[k][i] * qd[k];
            data->a[k][i] += data->S[k][i] * qdd[k];
        }
        motion_cross_motion(data->v[k], data->S[k], tmp);
        for (i = 0; i < 6; i++)
            data->a[k][i] += tmp[i] * qd[k];
        mat6_vec(data->I[k], data->a[k], data->f[k]);
        mat6_vec(data->I[k], data->v[k], h);
        motion_cross_force(data->v[k], h, tmp);
        for (i = 0; i < 6; i++)
            data->f[k][i] += tmp[i] - (fext ? fext[k][i] : 0.0);
    }
    for (k = model->n - 1; k >= 0; k--) {
        tau[k] = dot6(data->S[k], data->f[k]) + model->armature[k] * qdd[k];
        if (k > 0) {
            force_to_parent(data->R[k], data->p[k], data->f[k], tmp);
            for (i = 0; i < 6; i++)
                data->f[k - 1][i] += tmp[i];
        }
    }
}

void robot_aba(const RobotModel *model, RobotData *data, const double *q, const double *qd,
               const double *tau, const double (*fext)[6], double *qdd)
{
    robot_kinematics(model, data, q);
    robot_aba_at_kinematics(model, data, qd, tau, fext, qdd);
}

/* out = R S R^T for a symmetric S: only the upper triangle is computed. */
static inline void rotate_symmetric(const double *R, const double *S, double *out)
{
    double t[9];
    int i, j;
    mat_mul_to(R, S, t);
    for (i = 0; i < 3; i++)
        for (j = i; j < 3; j++)
            out[3 * i + j] = out[3 * j + i] = t[3 * i] * R[3 * j] + t[3 * i + 1] * R[3 * j + 1] + t[3 * i + 2] * R[3 * j + 2];
}

/* parent += X^T Ia X for the link transform (R, p), X the motion transform child <- parent, with
 * Ia = IA - U U^T / D (the articulated inertia less the joint's own direction), done blockwise:
 * for Ia = [A B; B^T C], rotate every block into the parent's axes (R . R^T), then shift the
 * origin by p: A += px B^T - B px - px C px, B += px C (px the cross-product matrix of p). */
static inline void add_inertia_to_parent(const double R[9], const double p[3], const double IA[36], const double U[6],
                                  double inv_d, double out[36])
{
    double A[9], B[9], C[9], t[9], px[9] = {0, -p[2], p[1], p[2], 0, -p[0], -p[1], p[0], 0};
    double pxC[9], Bpx[9];
    int i, j;
    for (i = 0; i < 3; i++) {
        double ui = U[i] * inv_d, wi = U[i + 3] * inv_d;
        for (j = 0; j < 3; j++) {
            A[3 * i + j] = IA[6 * i + j] - ui * U[j];
            t[3 * i + j] = IA[6 * i + j + 3] - ui * U[j + 3];
            C[3 * i + j] = IA[6 * (i + 3) + j + 3] - wi * U[j + 3];
        }
    }
    mat_mul_to(R, t, pxC);
    mat_mul_t_to(pxC, R, B);               /* B = R B R^T */
    memcpy(t, A, sizeof t);
    rotate_symmetric(R, t, A);
    memcpy(t, C, sizeof t);
    rotate_symmetric(R, t, C);
    mat_mul_to(px, C, pxC);
    mat_mul_to(B, px, Bpx);
    for (i = 0; i < 3; i++)
        for (j = i; j < 3; j++) {
            /* px B^T = -(B px)^T since px^T = -px; (px C px) is symmetric: its (i, j) entry is
             * pxC row i times px column j */
            double pcp = pxC[3 * i] * px[j] + pxC[3 * i + 1] * px[3 + j] + pxC[3 * i + 2] * px[6 + j];
            double a = A[3 * i + j] - Bpx[3 * j + i] - Bpx[3 * i + j] - pcp;
            out[6 * i + j] += a;
            if (j != i)
                out[6 * j + i] += a;
            out[6 * (i + 3) + j + 3] += C[3 * i + j];
            if (j != i)
                out[6 * (j + 3) + i + 3] += C[3 * i + j];
        }
    for (i = 0; i < 3; i++)
        for (j = 0; j < 3; j++) {
            double b = B[3 * i + j] + pxC[3 * i + j];
            out[6 * i + j + 3] += b;
            out[6 * (j + 3) + i] += b;
        }
}

void robot_aba_at_kinematics(const RobotModel *model, RobotData *data, const double *qd, const double *tau,
                             const double (*fext)[6], double *qdd)
{
    double v0[6], a0[6], tmp[6], h[6], pa[6];
    int k, i;
    base_motion(model, v0, a0);
    for (k = 0; k < model->n; k++) {
        const double *vp = k ? data->v[k - 1] : v0;
        motion_to_child(data->R[k], data->p[k], vp, data->v[k]);
        for (i = 0; i < 6; i++)
            data->v[k][i] += data->S[k][i] * qd[k];
        motion_cross_motion(data->v[k], data->S[k], data->c[k]);
        for (i = 0; i < 6; i++)
            data->c[k][i] *= qd[k];
        memcpy(data->IA[k], data->I[k], sizeof data->IA[k]);
        mat6_vec(data->I[k], data->v[k], h);
        motion_cross_force(data->v[k], h, data->pA[k]);
        for (i = 0; i < 6; i++)
            data->pA[k][i] -= fext ? fext[k][i] : 0.0;
    }
    for (k = model->n - 1; k >= 0; k--) {
        {   /* U = IA S, S non-zero in three entries only (the axis, angular or linear part) */
            int off = model->type[k] == ROBOT_REVOLUTE ? 0 : 3;
            const double *ax = model->axis[k];
            for (i = 0; i < 6; i++) {
                const double *row = data->IA[k] + 6 * i + off;
                data->U[k][i] = row[0] * ax[0] + row[1] * ax[1] + row[2] * ax[2];
            }
        }
        data->D[k] = dot6(data->S[k], data->U[k]) + model->armature[k];
        data->u[k] = tau[k] - dot6(data->S[k], data->pA[k]);
        if (k == 0)
            continue;
        {
            /* pa = pA + Ia c + U u / D with Ia = IA - U U^T / D, without forming Ia */
            double inv_d = 1.0 / data->D[k], uc;
            mat6_vec(data->IA[k], data->c[k], tmp);
            uc = (data->u[k] - dot6(data->U[k], data->c[k])) * inv_d;
            for (i = 0; i < 6; i++)
                pa[i] = data->pA[k][i] + tmp[i] + data->U[k][i] * uc;
            add_inertia_to_parent(data->R[k], data->p[k], data->IA[k], data->U[k], inv_d, data->IA[k - 1]);
        }
        force_to_parent(data->R[k], data->p[k], pa, tmp);
        for (i = 0; i < 6; i++)
            data->pA[k - 1][i] += tmp[i];
    }
    for (k = 0; k < model->n; k++) {
        const double *ap = k ? data->a[k - 1] : a0;
        motion_to_child(data->R[k], data->p[k], ap, data->a[k]);
        for (i = 0; i < 6; i++)
            data->a[k][i] += data->c[k][i];
        qdd[k] = (data->u[k] - dot6(data->U[k], data->a[k])) / data->D[k];
        for (i = 0; i < 6; i++)
            data->a[k][i] += data->S[k][i] * qdd[k];
    }
}
