/* despike.h: a running median of three samples, joint by joint, for the deviations a controller logs.
 * Plain C99, no FMI, no allocation.
 *
 * A controller's log may hold a glitch of one sample in its target (nominal) current or torque: the
 * deviation jumps for that sample alone. Matched over a window, such a spike stays in the window for
 * its whole length and false-alarms there. The median of a sample and the two before it removes every
 * spike of one sample and passes any change that lasts two samples or more one sample late (a step
 * of a collision: exactly one sample), as a low-pass filter of the same delay cannot. Until three
 * samples are held the first is taken for the ones missing: the first sample passes as it is, the
 * second gives the first again.
 *
 * The median's output so belongs to the sample before the newest (a smooth deviation passes exactly
 * one sample late, the second sample gives the first), and so must the motion the levers are computed
 * from: the motion delay holds the sample before (q, and qd, qdd where the levers take them), the first
 * sample standing in for the one before it as it does for the median. Levers of the newest sample's
 * motion against a deviation one sample older put a payload's task force tens of % off its weight in
 * fast moves (the payload's inertia term changes within a sample).
 *
 * The same median serves the matched channels (deviation.filter median3-channels, detector.h): each
 * joint's scaled deviation or residual and the task force's channel, computed from the sample's own
 * deviations and motion, are filtered one by one instead. A joint's median takes each joint's value
 * from whichever of the three samples is its middle one, so a median of the deviations is a vector of
 * several instants at once; where the deviations change from sample to sample (a payload's inertial
 * torques in a fast move, a servo's ringing) the task force fitted to such a vector leaves residuals
 * of the size of those changes. The channels of each instant are consistent (levers and deviations of
 * one sample), and a glitch of one sample in any deviation is a glitch of one sample in them.
 */
#ifndef KAMDTW_DESPIKE_H
#define KAMDTW_DESPIKE_H

#include "kamdtw/prefix.h"

#include "kamdtw/kinematics.h"

/* a joint's deviation each, or (the matched channels' median) each joint's channel and the task force's */
#define KAMDTW_DESPIKE_MAX (KAMDTW_MAX_JOINTS + 1)

typedef struct {
    int fill;                                   /* samples held, 0..2 */
    double before[2][KAMDTW_DESPIKE_MAX];       /* [0] the sample before the last, [1] the last */
} KamdtwDespike;

typedef struct {
    int fill;                                   /* samples held, 0..1 */
    double q[KAMDTW_MAX_JOINTS], qd[KAMDTW_MAX_JOINTS], qdd[KAMDTW_MAX_JOINTS];   /* the sample before */
} KamdtwMotionDelay;

void kamdtw_despike_reset(KamdtwDespike *filter);

/* Adds the sample in (n values, n <= KAMDTW_DESPIKE_MAX) and writes the median of it and the two before
 * it to out (which may be in). */
void kamdtw_despike_push(KamdtwDespike *filter, int n, const double *in, double *out);

void kamdtw_motion_delay_reset(KamdtwMotionDelay *delay);

/* Adds a sample's motion (n joints; qd, qdd may be NULL: zeros are held) and writes the motion of the
 * sample before it (the first sample's own while none was held) to q_out, qd_out, qdd_out (each may
 * be NULL, and may be its input). */
void kamdtw_motion_delay_push(KamdtwMotionDelay *delay, int n, const double *q, const double *qd, const double *qdd,
                              double *q_out, double *qd_out, double *qdd_out);

#endif
