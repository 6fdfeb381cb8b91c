/* matching.c: see matching.h. */
#include "kamdtw/matching.h"

#include <math.h>

size_t kamdtw_mdtw_workspace_size(int n)
{
    return (size_t)n * (2 * sizeof(double) + 2 * sizeof(int));
}

/* Eqs. 13/14: the first row starts a path anywhere, looking one sample ahead. */
static double first_row(const double *a, const double *b, int n, int j)
{
    double here = fabs(a[0] - b[j]);
    if (j == n - 1)
        return here + fabs(a[1] - b[j]);
    {
        double x = fabs(a[1] - b[j + 1]), y = fabs(a[1] - b[j]), z = fabs(a[0] - b[j + 1]);
        double best = x < y ? x : y;
        return here + (z < best ? z : best);
    }
}

void kamdtw_mdtw(const double *a, int m, const double *b, int n, void *workspace, KamdtwMatch *match)
{
    double *prev = (double *)workspace, *cur = prev + n, *swap_d;
    int *sprev = (int *)(cur + n), *scur = sprev + n, *swap_s;
    int i, j, end;

    for (j = 0; j < n; j++) {
        prev[j] = first_row(a, b, n, j);
        sprev[j] = j;
    }
    for (i = 1; i < m; i++) {
        const double ai = a[i];
        cur[0] = fabs(ai - b[0]) + prev[0];                          /* eq. 15 */
        scur[0] = sprev[0];
        for (j = 1; j < n; j++) {                                    /* eq. 16 */
            double best = prev[j - 1];
            int s = sprev[j - 1];
            if (cur[j - 1] < best) {
                best = cur[j - 1];
                s = scur[j - 1];
            }
            if (prev[j] < best) {
                best = prev[j];
                s = sprev[j];
            }
            cur[j] = fabs(ai - b[j]) + best;
            scur[j] = s;
        }
        swap_d = prev; prev = cur; cur = swap_d;
        swap_s = sprev; sprev = scur; scur = swap_s;
    }
    end = 0;
    for (j = 1; j < n; j++)
        if (prev[j] < prev[end])
            end = j;
    match->cost = prev[end];
    match->start = sprev[end];
    match->end = end;
}

void kamdtw_mdtw_full(const double *a, int m, const double *b, int n, double *d, KamdtwMatch *match)
{
    int i, j, end;
#define D(i, j) d[(size_t)(i) * (size_t)n + (size_t)(j)]
    for (j = 0; j < n; j++)
        D(0, j) = first_row(a, b, n, j);
    for (i = 1; i < m; i++) {
        D(i, 0) = fabs(a[i] - b[0]) + D(i - 1, 0);
        for (j = 1; j < n; j++) {
            double best = D(i - 1, j - 1);
            if (D(i, j - 1) < best) best = D(i, j - 1);
            if (D(i - 1, j) < best) best = D(i - 1, j);
            D(i, j) = fabs(a[i] - b[j]) + best;
        }
    }
    end = 0;
    for (j = 1; j < n; j++)
        if (D(m - 1, j) < D(m - 1, end))
            end = j;
    match->cost = D(m - 1, end);
    match->end = end;
    /* Eqs. 17/18: follow the smallest predecessor until the first row is reached. */
    i = m - 1;
    j = end;
    while (i > 0) {
        if (j == 0) {
            i--;
            continue;
        }
        {
            double best = D(i - 1, j - 1);
            int bi = i - 1, bj = j - 1;
            if (D(i, j - 1) < best) { best = D(i, j - 1); bi = i; bj = j - 1; }
            if (D(i - 1, j) < best) { bi = i - 1; bj = j; }
            i = bi;
            j = bj;
        }
    }
    match->start = j;
#undef D
}

double kamdtw_dtw(const double *a, int m, const double *b, int n, double *workspace)
{
    double *prev = workspace, *cur = workspace + n, *swap;
    int i, j;
    prev[0] = fabs(a[0] - b[0]);
    for (j = 1; j < n; j++)
        prev[j] = fabs(a[0] - b[j]) + prev[j - 1];
    for (i = 1; i < m; i++) {
        cur[0] = fabs(a[i] - b[0]) + prev[0];
        for (j = 1; j < n; j++) {
            double best = prev[j - 1];
            if (cur[j - 1] < best) best = cur[j - 1];
            if (prev[j] < best) best = prev[j];
            cur[j] = fabs(a[i] - b[j]) + best;
        }
        swap = prev; prev = cur; cur = swap;
    }
    return prev[n - 1];
}
