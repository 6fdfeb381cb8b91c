/* motion_filter.h: joint velocities and accelerations estimated from sampled joint positions, for the
 * payload's levers (force.mode 1) where a master gives no qd, qdd. Plain C99, no FMI, no allocation.
 *
 * The estimate is the causal least-squares quadratic through the last N samples (a Savitzky-Golay
 * filter evaluated at the newest sample), at a fixed sample time h. N = 3 is the quadratic through
 * three samples: qd = (3 q0 - 4 q1 + q2) / 2h, qdd = (q0 - 2 q1 + q2) / h^2. It is exact for every
 * quadratic motion (constant acceleration): no delay there. Where the acceleration changes, qdd is
 * that of about (N - 1) / 2 samples earlier (for a cubic exactly so), qd lags by less; a longer N
 * averages out noise on q (the noise gain of qdd falls as N^-2.5) for more delay. Until N samples
 * are held it fits the ones it has: one sample gives qd = qdd = 0, two a difference and qdd = 0.
 */
#ifndef KAMDTW_MOTION_FILTER_H
#define KAMDTW_MOTION_FILTER_H

#include "kamdtw/prefix.h"

#include "kamdtw/kinematics.h"

#define KAMDTW_FILTER_MIN_WINDOW 3
#define KAMDTW_FILTER_MAX_WINDOW 16

typedef struct {
    int window;                 /* N, KAMDTW_FILTER_MIN_WINDOW..KAMDTW_FILTER_MAX_WINDOW */
    double sample_time;         /* h > 0, s */
    int fill, head;             /* samples held; slot of the newest */
    double q[KAMDTW_FILTER_MAX_WINDOW][KAMDTW_MAX_JOINTS];
} KamdtwMotionFilter;

/* An empty filter; window and sample time are not checked here (the caller does). */
void kamdtw_motion_filter_init(KamdtwMotionFilter *filter, int window, double sample_time);
void kamdtw_motion_filter_reset(KamdtwMotionFilter *filter);

/* Adds the sample q (n joints) and estimates qd and qdd at it. */
void kamdtw_motion_filter_push(KamdtwMotionFilter *filter, int n, const double *q, double *qd, double *qdd);

#endif
