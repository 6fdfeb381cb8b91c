/* despike.c: the running median of three and the motion delay that goes with it (despike.h). */
#include "kamdtw/despike.h"

#include <string.h>

void kamdtw_despike_reset(KamdtwDespike *filter)
{
    memset(filter, 0, sizeof *filter);
}

static double median3(double a, double b, double c)
{
    if (a > b) { double t = a; a = b; b = t; }  /* a <= b */
    if (b > c) b = c;                           /* b = min(b, c) */
    return a > b ? a : b;                       /* the largest of a and min(b, c): the middle */
}

void kamdtw_despike_push(KamdtwDespike *filter, int n, const double *in, double *out)
{
    int k;
    for (k = 0; k < n; k++) {
        double now = in[k];
        double last = filter->fill >= 1 ? filter->before[1][k] : now;
        double earlier = filter->fill >= 2 ? filter->before[0][k] : filter->fill >= 1 ? filter->before[1][k] : now;
        filter->before[0][k] = filter->fill >= 1 ? filter->before[1][k] : now;
        filter->before[1][k] = now;
        out[k] = median3(earlier, last, now);
    }
    if (filter->fill < 2)
        filter->fill++;
}

void kamdtw_motion_delay_reset(KamdtwMotionDelay *delay)
{
    memset(delay, 0, sizeof *delay);
}

/* One joint's value of the sample before: held, or (none held) the sample's own. */
static double delayed(int fill, double held, double now)
{
    return fill >= 1 ? held : now;
}

void kamdtw_motion_delay_push(KamdtwMotionDelay *delay, int n, const double *q, const double *qd, const double *qdd,
                              double *q_out, double *qd_out, double *qdd_out)
{
    int k;
    for (k = 0; k < n; k++) {
        double q_now = q[k], qd_now = qd != NULL ? qd[k] : 0.0, qdd_now = qdd != NULL ? qdd[k] : 0.0;
        double q_before = delayed(delay->fill, delay->q[k], q_now);
        double qd_before = delayed(delay->fill, delay->qd[k], qd_now);
        double qdd_before = delayed(delay->fill, delay->qdd[k], qdd_now);
        delay->q[k] = q_now;
        delay->qd[k] = qd_now;
        delay->qdd[k] = qdd_now;
        if (q_out != NULL) q_out[k] = q_before;
        if (qd_out != NULL) qd_out[k] = qd_before;
        if (qdd_out != NULL) qdd_out[k] = qdd_before;
    }
    delay->fill = 1;
}
