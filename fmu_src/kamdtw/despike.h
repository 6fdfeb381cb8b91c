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
 */
#ifndef KAMDTW_DESPIKE_H
#define KAMDTW_DESPIKE_H

#include "kamdtw/prefix.h"

#include "kamdtw/kinematics.h"

typedef struct {
    int fill;                                   /* samples held, 0..2 */
    double before[2][KAMDTW_MAX_JOINTS];        /* [0] the sample before the last, [1] the last */
} KamdtwDespike;

void kamdtw_despike_reset(KamdtwDespike *filter);

/* Adds the sample in (n joints) and writes the median of it and the two before it to out (which may
 * be in). */
void kamdtw_despike_push(KamdtwDespike *filter, int n, const double *in, double *out);

#endif
