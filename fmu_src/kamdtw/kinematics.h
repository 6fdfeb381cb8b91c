/* kinematics.h: Denavit-Hartenberg forward kinematics and the equivalent lever length of each joint
 * for a contact force of fixed direction (Gordic & Jovanovic 2022, eqs. 1-10). Plain C99, no FMI.
 */
#ifndef KAMDTW_KINEMATICS_H
#define KAMDTW_KINEMATICS_H

#include "kamdtw/prefix.h"

#define KAMDTW_MAX_JOINTS 7

/* Each enum's count (the _S define) is the number of its values: the FMU checks both against the
 * choices of its variable table (kamdtw_detector_fmu.c). */
typedef enum { KAMDTW_DH_STANDARD = 0, KAMDTW_DH_MODIFIED = 1 } KamdtwDhConvention;
#define KAMDTW_DH_CONVENTIONS 2
typedef enum { KAMDTW_REVOLUTE = 0, KAMDTW_PRISMATIC = 1 } KamdtwJointType;
typedef enum { KAMDTW_FORCE_BASE = 0, KAMDTW_FORCE_TOOL = 1 } KamdtwForceFrame;
#define KAMDTW_FORCE_FRAMES 2

/* Rigid transform: p + R x, R row-major. */
typedef struct {
    double R[9];
    double p[3];
} KamdtwPose;

/* The constant kinematic model of an arm (the "model" of the pinocchio idiom). */
typedef struct {
    int n_joints;
    KamdtwDhConvention convention;
    /* Row k of the DH table. Standard: T_k = Rz(theta) Tz(d) Tx(a) Rx(alpha), joint k turns about
     * z_(k-1). Modified (Craig): T_k = Rx(alpha) Tx(a) Rz(theta) Tz(d) with a, alpha = a_(k-1),
     * alpha_(k-1), joint k turns about z_k. Revolute: theta = q + offset; prismatic: theta = offset
     * and d + q. */
    double a[KAMDTW_MAX_JOINTS];
    double alpha[KAMDTW_MAX_JOINTS];
    double d[KAMDTW_MAX_JOINTS];
    double offset[KAMDTW_MAX_JOINTS];
    KamdtwJointType type[KAMDTW_MAX_JOINTS];
    KamdtwPose tool;                       /* last DH frame -> TCP */
} KamdtwChain;

/* The contact force whose lever is measured: a unit direction, constant in the base or tool frame. */
typedef struct {
    KamdtwForceFrame frame;
    double direction[3];
} KamdtwForce;

/* tool = Trans(x, y, z) Rz(yaw) Ry(pitch) Rx(roll). */
void kamdtw_pose_from_xyz_rpy(KamdtwPose *pose, double x, double y, double z,
                              double roll, double pitch, double yaw);

/* Normalizes v in place, at any magnitude; returns 0 (leaving v) if it is not finite or its largest
 * component is zero or subnormal (below DBL_MIN: too few significant bits to give a direction). */
int kamdtw_normalize(double v[3]);

/* Joint axes in the base frame (unit direction and a point on it) and the TCP pose for q. */
void kamdtw_forward(const KamdtwChain *chain, const double *q,
                    double axis_dir[][3], double axis_point[][3], KamdtwPose *tcp);

/* Equivalent lever length of every joint (eq. 10): |z_k . (r_k x f)| for a revolute joint, r_k from
 * the joint axis to the TCP, which is |J_v,k(q)^T f|; |z_k . f| (dimensionless) for a prismatic one.
 * force->direction must be a unit vector. */
void kamdtw_lever_lengths(const KamdtwChain *chain, const KamdtwForce *force, const double *q, double *lever);

/* The same with its sign: J_v,k(q)^T f, the torque at joint k of a unit force f at the TCP (the
 * force along z_k for a prismatic joint). */
void kamdtw_signed_levers(const KamdtwChain *chain, const KamdtwForce *force, const double *q, double *lever);

/* Acceleration of the TCP point in the base frame for joint positions q, velocities qd and
 * accelerations qdd: a = J_v(q) qdd + dJ_v/dt(q, qd) qd (the classical acceleration of the point, not
 * the spatial one). */
void kamdtw_tcp_acceleration(const KamdtwChain *chain, const double *q, const double *qd, const double *qdd,
                             double acceleration[3]);

/* The payload's levers (force.mode 1): s_k = J_v,k(q)^T (down - a / gravity), with down the unit
 * direction of gravity in the base frame, gravity its magnitude and a the TCP point's acceleration
 * (kamdtw_tcp_acceleration): the joint torques of a mass of gravity^-1 kg carried at the TCP, per
 * unit of weight, so that a payload of mass m gives deviations m * gravity * s_k in every motion.
 * At rest they are kamdtw_signed_levers of the direction down. The acceleration goes to
 * acceleration if it is not NULL. */
void kamdtw_payload_levers(const KamdtwChain *chain, const double down[3], double gravity, const double *q,
                           const double *qd, const double *qdd, double *lever, double *acceleration);

/* A carried payload as force.mode WRENCH takes it, per unit of its mass: its centre of mass in the
 * tool frame (m) and its rotational inertia about it, tool-frame axes, divided by its mass (m^2):
 * xx, xy, xz, yy, yz, zz. */
typedef struct {
    double com[3];
    double inertia[6];
} KamdtwPayload;

/* The payload of a stated mass (> 0), centre of mass com (tool frame) and inertia about it (kg m^2:
 * xx, xy, xz, yy, yz, zz, tool frame) as force.mode WRENCH takes it: its inertia per unit mass. */
void kamdtw_payload_per_mass(double mass, const double com[3], const double inertia[6], KamdtwPayload *payload);

/* The tool frame's angular velocity omega and angular acceleration alpha in the base frame:
 * J_w(q) qd and J_w(q) qdd + dJ_w/dt(q, qd) qd. */
void kamdtw_tool_rotation(const KamdtwChain *chain, const double *q, const double *qd, const double *qdd,
                          double omega[3], double alpha[3]);

/* The payload's whole wrench's levers (force.mode 2): s_k = J_k(q)^T [f; n] / gravity, J the
 * geometric Jacobian at the TCP (base frame), f = gravity down - a_c with a_c the centre of mass's
 * acceleration (kamdtw_tcp_acceleration at that point) and n = c x f - (I alpha + omega x I omega)
 * its moment about the TCP, c the TCP -> centre of mass offset and I the inertia per unit mass, both
 * in the base frame: the joint torques per unit of weight of a payload of this shape, so that a
 * payload of mass m gives deviations m * gravity * s_k, as the payload's levers do (which these are
 * where com and inertia are zero). */
void kamdtw_wrench_levers(const KamdtwChain *chain, const KamdtwPayload *payload, const double down[3],
                          double gravity, const double *q, const double *qd, const double *qdd, double *lever);

#endif
