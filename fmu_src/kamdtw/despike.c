/* despike.c: the running median of three (despike.h). */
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
