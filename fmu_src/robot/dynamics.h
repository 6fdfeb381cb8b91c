/* dynamics.h: rigid-body dynamics of a serial arm described URDF-style (plain C99, no FMI).
 *
 * Joint k connects link k-1 (link 0 is the fixed base) to link k. Its origin is the pose of the
 * joint frame in link k-1's frame; link k's frame is the joint frame moved by q_k about (revolute)
 * or along (prismatic) the unit axis. Link k's mass, centre of mass and inertia about the centre
 * of mass are given in link k's frame. Spatial vectors are (angular; linear), in link frames, as in
 * Featherstone's algorithms. RNEA and ABA work in the base frame about its origin (as pinocchio
 * does), where moving up the chain needs no transform; link-frame wrenches are converted on entry.
 *
 * The constant model (RobotModel) and the mutable workspace (RobotData) are kept apart.
 */
#ifndef ROBOT_DYNAMICS_H
#define ROBOT_DYNAMICS_H

/* Compiled into an FMU for static linking (FMI2_FUNCTION_PREFIX), each FMU has its own copy. */
#ifdef FMI2_FUNCTION_PREFIX
#define ROBOT_PASTE_(a, b) a##b
#define ROBOT_PASTE(a, b) ROBOT_PASTE_(a, b)
#define robot_forward_dynamics ROBOT_PASTE(FMI2_FUNCTION_PREFIX, robot_forward_dynamics)
#define robot_forward_dynamics_at_kinematics ROBOT_PASTE(FMI2_FUNCTION_PREFIX, robot_forward_dynamics_at_kinematics)
#define robot_kinematics ROBOT_PASTE(FMI2_FUNCTION_PREFIX, robot_kinematics)
#define robot_mass_matrix ROBOT_PASTE(FMI2_FUNCTION_PREFIX, robot_mass_matrix)
#define robot_normalize ROBOT_PASTE(FMI2_FUNCTION_PREFIX, robot_normalize)
#define robot_point_force ROBOT_PASTE(FMI2_FUNCTION_PREFIX, robot_point_force)
#define robot_rnea ROBOT_PASTE(FMI2_FUNCTION_PREFIX, robot_rnea)
#define robot_rpy_matrix ROBOT_PASTE(FMI2_FUNCTION_PREFIX, robot_rpy_matrix)
#define robot_set_inertias ROBOT_PASTE(FMI2_FUNCTION_PREFIX, robot_set_inertias)
#define robot_tcp_pose ROBOT_PASTE(FMI2_FUNCTION_PREFIX, robot_tcp_pose)
#endif

#define ROBOT_MAX_JOINTS 7

typedef enum { ROBOT_REVOLUTE = 0, ROBOT_PRISMATIC = 1 } RobotJointType;

typedef struct {
    int n;
    double origin_R[ROBOT_MAX_JOINTS][9];   /* joint frame in the parent link frame, row-major */
    double origin_p[ROBOT_MAX_JOINTS][3];
    double axis[ROBOT_MAX_JOINTS][3];       /* unit axis in the joint frame */
    RobotJointType type[ROBOT_MAX_JOINTS];
    double mass[ROBOT_MAX_JOINTS];
    double com[ROBOT_MAX_JOINTS][3];
    double inertia[ROBOT_MAX_JOINTS][6];    /* xx, xy, xz, yy, yz, zz about the centre of mass */
    double armature[ROBOT_MAX_JOINTS];      /* reflected rotor inertia, added to the mass matrix diagonal */
    double tool_R[9], tool_p[3];            /* TCP in the last link frame */
    double gravity[3];                      /* base frame, e.g. (0, 0, -9.81) */
} RobotModel;

/* A rigid body attached to the last link at the TCP: mass, centre of mass (tool frame), inertia
 * about that centre (tool frame). */
typedef struct {
    double mass;
    double com[3];
    double inertia[6];
} RobotBody;

/* A rigid body's spatial inertia about the base origin, in the base frame: mass, first moment
 * h = m c, rotational inertia about the origin (xx, xy, xz, yy, yz, zz). Sums of them are the
 * inertias of several bodies. */
typedef struct {
    double m, h[3], I[6];
} RobotInertia;

typedef struct {
    double R[ROBOT_MAX_JOINTS][9], p[ROBOT_MAX_JOINTS][3];   /* link k in link k-1 for the current q */
    double Rw[ROBOT_MAX_JOINTS][9], pw[ROBOT_MAX_JOINTS][3]; /* link k in the base frame */
    int axis[ROBOT_MAX_JOINTS];                              /* 0, 1, 2: the joint axis is that unit vector; -1: other */
    double mass[ROBOT_MAX_JOINTS], com[ROBOT_MAX_JOINTS][3], Ic[ROBOT_MAX_JOINTS][9];   /* each link as a rigid body (local) */
    RobotInertia Iw[ROBOT_MAX_JOINTS];                        /* each link's, base frame, about its origin */
    double Sw[ROBOT_MAX_JOINTS][6];                           /* motion subspace, base frame, about its origin */
    double v[ROBOT_MAX_JOINTS][6], a[ROBOT_MAX_JOINTS][6], f[ROBOT_MAX_JOINTS][6];
} RobotData;

/* Normalizes v in place, at any magnitude (bit for bit the plain formula where that works); returns 0
 * (leaving v) if it is not finite or its largest component is zero or subnormal. */
int robot_normalize(double v[3]);

/* R = Rz(yaw) Ry(pitch) Rx(roll), row-major (URDF's rpy). */
void robot_rpy_matrix(double roll, double pitch, double yaw, double R[9]);

/* Sets the links' rigid bodies: their own, with body (if not NULL) merged into the last link. */
void robot_set_inertias(const RobotModel *model, RobotData *data, const RobotBody *body);

/* Link poses for q: relative to their parents (data->R/p) and in the base frame (data->Rw/pw). */
void robot_kinematics(const RobotModel *model, RobotData *data, const double *q);

/* TCP pose in the base frame, after robot_kinematics. */
void robot_tcp_pose(const RobotModel *model, const RobotData *data, double R[9], double p[3]);

/* Inverse dynamics (RNEA): tau = M(q) qdd + C(q, qd) qd + g(q) + armature qdd - sum J_k^T fext_k.
 * fext: n spatial forces (torque; force) on each link, about its origin, in its frame, or NULL.
 * Calls robot_kinematics. */
void robot_rnea(const RobotModel *model, RobotData *data, const double *q, const double *qd,
                const double *qdd, const double (*fext)[6], double *tau);

/* Forward dynamics: the qdd for which robot_rnea gives tau (CRBA and a Cholesky solve; the
 * data's v, a, f are then those of the bias, at qdd = 0). Calls robot_kinematics. */
void robot_forward_dynamics(const RobotModel *model, RobotData *data, const double *q, const double *qd,
                            const double *tau, const double (*fext)[6], double *qdd);

/* robot_forward_dynamics for a data whose kinematics are already those of q (after robot_kinematics). */
void robot_forward_dynamics_at_kinematics(const RobotModel *model, RobotData *data, const double *qd,
                                          const double *tau, const double (*fext)[6], double *qdd);

/* The joint-space inertia matrix M(q) (n x n, row-major), armature included. Calls robot_kinematics. */
void robot_mass_matrix(const RobotModel *model, RobotData *data, const double *q, double *M);

/* The spatial force (about link k's origin, in its frame) of a force f_base (base frame) acting at
 * point (link k frame), after robot_kinematics. */
void robot_point_force(const RobotData *data, int link, const double f_base[3], const double point[3],
                       double wrench[6]);

#endif
