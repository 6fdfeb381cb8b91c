/* matching.c: see matching.h. */
#include "kamdtw/matching.h"

#include <math.h>
#if defined(__SSE2__) && !defined(KAMDTW_SCALAR_LANES)
#include <emmintrin.h>
#define KAMDTW_SSE2_LANES 1
#endif

size_t kamdtw_mdtw_workspace_size(int n)
{
    return (size_t)n * (2 * sizeof(double) + 2 * sizeof(int));
}

size_t kamdtw_mdtw_lanes_workspace_size(int n)
{
    return (size_t)n * KAMDTW_LANES * 4 * sizeof(double);
}

double kamdtw_mdtw_first_row(const double *a, const double *b, int n, int j)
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

double kamdtw_mdtw_line_bound(const double *a, int m, const double *b, int n, int j0, int j1)
{
    double cost = kamdtw_mdtw_first_row(a, b, n, j0);
    int i, j = j0;
    for (i = 1; i < m; i++) {
        /* the line's column in row i; row 0 has no step to the right (its cells are eqs. 13/14) */
        const int column = j0 + (int)((long long)(j1 - j0) * i / (m - 1));
        if (column > j)
            j++;                                     /* diagonal, else down */
        cost = fabs(a[i] - b[j]) + cost;
        while (j < column) {                         /* to the right, along row i */
            j++;
            cost = fabs(a[i] - b[j]) + cost;
        }
    }
    return cost;
}

void kamdtw_mdtw(const double *a, int m, const double *b, int n, void *workspace, KamdtwMatch *match)
{
    double *prev = (double *)workspace, *cur = prev + n, *swap_d;
    int *sprev = (int *)(cur + n), *scur = sprev + n, *swap_s;
    int i, j, end;

    for (j = 0; j < n; j++) {
        prev[j] = kamdtw_mdtw_first_row(a, b, n, j);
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

/* One cell of eq. 16 in every lane: the predecessor by the order and strictness of matching.h,
 * its path start carried along. SSE2 (every x86-64) does two lanes an instruction with the scalar
 * operations' exact semantics (ordered <, IEEE add, fabs as the sign bit cleared). */
static inline void lane_cells(int width, const double *restrict ai, const double *restrict bj,
                              const double *restrict pd, const double *restrict pu, const double *restrict pl,
                              const double *restrict sd, const double *restrict su, const double *restrict sl,
                              double *restrict pc, double *restrict sc)
{
    int k;
#if KAMDTW_SSE2_LANES
    const __m128d sign = _mm_set1_pd(-0.0);
    for (k = 0; k < width; k += 2) {
        __m128d best = _mm_loadu_pd(pd + k), start = _mm_loadu_pd(sd + k);
        __m128d left = _mm_loadu_pd(pl + k), up = _mm_loadu_pd(pu + k);
        __m128d cost = _mm_andnot_pd(sign, _mm_sub_pd(_mm_loadu_pd(ai + k), _mm_loadu_pd(bj + k)));
        __m128d take = _mm_cmplt_pd(left, best);
        start = _mm_or_pd(_mm_and_pd(take, _mm_loadu_pd(sl + k)), _mm_andnot_pd(take, start));
        best = _mm_or_pd(_mm_and_pd(take, left), _mm_andnot_pd(take, best));
        take = _mm_cmplt_pd(up, best);
        start = _mm_or_pd(_mm_and_pd(take, _mm_loadu_pd(su + k)), _mm_andnot_pd(take, start));
        best = _mm_or_pd(_mm_and_pd(take, up), _mm_andnot_pd(take, best));
        _mm_storeu_pd(pc + k, _mm_add_pd(cost, best));
        _mm_storeu_pd(sc + k, start);
    }
#else
    for (k = 0; k < width; k++) {
        double best = pd[k], start = sd[k];
        if (pl[k] < best) { best = pl[k]; start = sl[k]; }
        if (pu[k] < best) { best = pu[k]; start = su[k]; }
        pc[k] = fabs(ai[k] - bj[k]) + best;
        sc[k] = start;
    }
#endif
}

void kamdtw_mdtw_lanes(const double *a, int m, const double *b, int n, int lanes, void *workspace,
                       KamdtwMatch *match)
{
    enum { L = KAMDTW_LANES };
    double *prev = (double *)workspace, *cur = prev + (size_t)n * L, *sprev = cur + (size_t)n * L,
           *scur = sprev + (size_t)n * L, *swap;
    const int width = (lanes + 1) & ~1;      /* the lanes in use, rounded up to an SSE2 pair */
    int i, j, k;

    for (j = 0; j < n; j++) {                                  /* eqs. 13/14, every lane */
        const double *a0 = a, *a1 = a + L, *bj = b + (size_t)j * L;
        const double *bn = j + 1 < n ? bj + L : bj;
        for (k = 0; k < L; k++) {
            double here = fabs(a0[k] - bj[k]);
            double x = fabs(a1[k] - bn[k]), y = fabs(a1[k] - bj[k]), z = fabs(a0[k] - bn[k]);
            double best = x < y ? x : y;
            best = z < best ? z : best;
            prev[(size_t)j * L + k] = j + 1 < n ? here + best : here + y;
            sprev[(size_t)j * L + k] = (double)j;
        }
    }
    for (i = 1; i < m; i++) {
        const double *ai = a + (size_t)i * L;
        for (k = 0; k < width; k++) {                          /* eq. 15 */
            cur[k] = fabs(ai[k] - b[k]) + prev[k];
            scur[k] = sprev[k];
        }
        for (j = 1; j < n; j++) {                              /* eq. 16: lanes are independent */
            /* restrict: the lanes of one cell never overlap those of its neighbours */
            const double *restrict bj = b + (size_t)j * L;
            const double *restrict pd = prev + (size_t)(j - 1) * L, *restrict pu = prev + (size_t)j * L;
            const double *restrict pl = cur + (size_t)(j - 1) * L;
            const double *restrict sd = sprev + (size_t)(j - 1) * L, *restrict su = sprev + (size_t)j * L;
            const double *restrict sl = scur + (size_t)(j - 1) * L;
            double *restrict pc = cur + (size_t)j * L, *restrict sc = scur + (size_t)j * L;
            lane_cells(width, ai, bj, pd, pu, pl, sd, su, sl, pc, sc);
        }
        swap = prev; prev = cur; cur = swap;
        swap = sprev; sprev = scur; scur = swap;
    }
    for (k = 0; k < lanes; k++) {
        int end = 0;
        for (j = 1; j < n; j++)
            if (prev[(size_t)j * L + k] < prev[(size_t)end * L + k])
                end = j;
        match[k].cost = prev[(size_t)end * L + k];
        match[k].start = (int)sprev[(size_t)end * L + k];
        match[k].end = end;
    }
}

void kamdtw_mdtw_full(const double *a, int m, const double *b, int n, double *d, KamdtwMatch *match)
{
    int i, j, end;
#define D(i, j) d[(size_t)(i) * (size_t)n + (size_t)(j)]
    for (j = 0; j < n; j++)
        D(0, j) = kamdtw_mdtw_first_row(a, b, n, j);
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
