/* strips.c: see strips.h.
 *
 * Geometry. A strip is KAMDTW_STRIP_ROWS = 32 consecutive rows of d, i0 = 1 + 32t ... i0 + 31, held
 * in four registers of 8 lanes: register k, lane l holds row i0 + 8k + l. In step s that lane
 * computes column s - 8k - l (the row's lag is 8k + l): one anti-diagonal of the strip per step.
 * Neighbours of a cell, all from the previous step: left is the same lane; up is the lane above
 * (lane 7 of register k - 1 for lane 0; for lane 0 of register 0, the row above the strip, column s);
 * diag is what was "up" in the previous step. Cells left of column 0 are +inf, so column 0 takes its
 * only predecessor, up (eq. 15), by the ordinary rule. Cells right of column n - 1 are computed from
 * padding and never read by a cell inside the matrix.
 *
 * Four registers per strip keep four chains of min/min/add in flight: enough to hide their latency,
 * few enough to stay in registers. Joints run one after the other.
 *
 * Workspace (doubles): rows[0] is the first row of d (eqs. 13/14), rows[t + 1] the last row of strip
 * t, each PAD + n + PAD; then, per strip and chunk of CHUNK steps, the registers a strip carries from
 * step to step (left and diag of each of the four), 64 doubles.
 */
#include "kamdtw/strips.h"

#include <math.h>
#include <string.h>

#define PAD KAMDTW_STRIP_PAD
#define HEIGHT KAMDTW_STRIP_ROWS
#define CHUNK KAMDTW_STRIP_CHUNK
#define LANES 8                         /* doubles in a register */
#define REGS (HEIGHT / LANES)
#define SAVED (2 * REGS * LANES)        /* doubles of one checkpoint */

static int strips_count(int m) { return (m - 1 + HEIGHT - 1) / HEIGHT; }
static int chunks_count(int n) { return (n + HEIGHT + LANES + CHUNK - 1) / CHUNK; }   /* steps rounded up */
static size_t row_length(int n) { return (size_t)n + 2 * PAD; }

size_t kamdtw_strips_reference_size(int capacity)
{
    return (size_t)capacity + 2 * PAD;
}

/* rows, checkpoints, then a reversed copy of a DTW's reference section */
static size_t checkpoints_offset(int m, int n) { return (size_t)(strips_count(m) + 1) * row_length(n); }
static size_t scratch_offset(int m, int n)
{
    return checkpoints_offset(m, n) + (size_t)strips_count(m) * (size_t)chunks_count(n) * SAVED;
}

size_t kamdtw_strips_workspace_size(int m, int n)
{
    return sizeof(double) * (scratch_offset(m, n) + row_length(n));
}

/* Eqs. 13/14 (as in matching.c): the first row starts a path anywhere, looking one sample ahead. */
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

typedef struct {
    const double *a;        /* window, m samples */
    const double *r;        /* the reversed reference, offset so that r[-s] is b[s] */
    double *rows;           /* strips_count(m) + 1 rows */
    double *checkpoints;    /* [strip][chunk][left 4 x 8, diag 4 x 8] */
    int m, n;
} Job;

/* Rows of strip t, and so its registers in use and the lag of its last row. */
static int strip_rows(int m, int t)
{
    int rows = m - 1 - HEIGHT * t;
    return rows < HEIGHT ? rows : HEIGHT;
}

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#include <immintrin.h>
#define TARGET __attribute__((target("avx512f,avx512dq")))
#define INLINE static inline __attribute__((always_inline)) TARGET

int kamdtw_strips_supported(void)
{
    static int known = -1;
    if (known < 0) {
        __builtin_cpu_init();
        known = __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq");
    }
    return known;
}

/* Window samples of rows i0 + 8k ... i0 + 8k + 7 (zero past the window's end). */
INLINE __m512d window_lanes(const double *a, int m, int i0)
{
    double lanes[LANES];
    int l;
    for (l = 0; l < LANES; l++)
        lanes[l] = i0 + l < m ? a[i0 + l] : 0.0;
    return _mm512_loadu_pd(lanes);
}

/* One step of register k, in place (a macro, so that registers stay registers). `entering` is the
 * value for lane 0 from above, the lanes above are `higher` as they were before this step. up
 * becomes the next step's diag: callers alternate two registers for them instead of copying.
 * k1, k2: the lanes where left beat diag, where up beat both (eq. 16's order, strictly smaller). */
#define CELLS(window, r, s, lag, higher, left, diag, up, k1, k2)                                               \
    do {                                                                                                       \
        __m512d cost_ = _mm512_castsi512_pd(_mm512_and_si512(                                                  \
            _mm512_castpd_si512(_mm512_sub_pd(window, _mm512_loadu_pd((r) - (s) + (lag)))), magnitude));      \
        __m512d best_ = _mm512_min_pd(left, diag);         /* (left < diag) ? left : diag */                   \
        k1 = _mm512_cmp_pd_mask(left, diag, _CMP_LT_OQ);                                                       \
        up = _mm512_castsi512_pd(_mm512_alignr_epi64(_mm512_castpd_si512(left), _mm512_castpd_si512(higher), 7)); \
        k2 = _mm512_cmp_pd_mask(up, best_, _CMP_LT_OQ);                                                        \
        best_ = _mm512_min_pd(up, best_);                   /* (up < best) ? up : best */                      \
        left = _mm512_add_pd(cost_, best_);                                                                    \
    } while (0)

/* One step of the strip's K registers, the lowest first so that each reads the one above it as it
 * was before the step; then the last row's new cell into the collector. */
#define STRIP_STEP(s, diag, up)                                                                                \
    do {                                                                                                       \
        int k_;                                                                                                \
        _Pragma("GCC unroll 4")                                                                                \
        for (k_ = K - 1; k_ >= 0; k_--) {                                                                      \
            __m512d higher_ = k_ > 0 ? left[k_ > 0 ? k_ - 1 : 0] : _mm512_set1_pd(above[s]);                  \
            CELLS(window[k_], r, s, LANES * k_, higher_, left[k_], diag[k_], up[k_], k1, k2);                 \
        }                                                                                                      \
        collect = _mm512_permutex2var_pd(collect, pick, left[K - 1]);                                          \
    } while (0)

/* The cost pass of strip t with its K registers (a constant after inlining). Steps run in blocks of
 * 8, rounded up past the end: the extra cells are computed from padding and their last-row values
 * stored into the padding of the strip's last row. */
INLINE void strip_pass(const Job *job, const int K, int t)
{
    const int n = job->n, i0 = 1 + HEIGHT * t, lag = strip_rows(job->m, t) - 1, steps = n + lag;
    const size_t len = row_length(n);
    /* collect = (collect[1..7], last row's lane): lanes shift down, the newest enters lane 7 */
    const __m512i pick = _mm512_set_epi64(8 + lag % LANES, 7, 6, 5, 4, 3, 2, 1);
    const __m512i magnitude = _mm512_set1_epi64(0x7fffffffffffffffLL);
    const double *r = job->r, *above = job->rows + (size_t)t * len + PAD;
    double *below = job->rows + (size_t)(t + 1) * len + PAD - lag;      /* step s holds column s - lag */
    double *saved = job->checkpoints + (size_t)t * chunks_count(n) * SAVED;
    __m512d window[REGS], left[REGS], diag[REGS], up[REGS], collect = _mm512_set1_pd(INFINITY);
    __mmask8 k1, k2;
    int k, s0, s;
    (void)k1; (void)k2;                                   /* the pass needs costs only */
#pragma GCC unroll 4   /* every k-loop unrolled: the arrays become registers */
    for (k = 0; k < K; k++) {
        window[k] = window_lanes(job->a, job->m, i0 + LANES * k);
        left[k] = diag[k] = up[k] = _mm512_set1_pd(INFINITY);
    }
    for (s0 = 0; s0 < steps; s0 += CHUNK) {
        const int s1 = s0 + CHUNK < steps ? s0 + CHUNK : steps;
#pragma GCC unroll 4
        for (k = 0; k < K; k++) {
            _mm512_storeu_pd(saved + (size_t)(s0 / CHUNK) * SAVED + LANES * k, left[k]);
            _mm512_storeu_pd(saved + (size_t)(s0 / CHUNK) * SAVED + LANES * (REGS + k), diag[k]);
        }
        for (s = s0; s < s1; s += LANES) {   /* diag and up trade registers from step to step */
            STRIP_STEP(s, diag, up);
            STRIP_STEP(s + 1, up, diag);
            STRIP_STEP(s + 2, diag, up);
            STRIP_STEP(s + 3, up, diag);
            STRIP_STEP(s + 4, diag, up);
            STRIP_STEP(s + 5, up, diag);
            STRIP_STEP(s + 6, diag, up);
            STRIP_STEP(s + 7, up, diag);
            _mm512_storeu_pd(below + s, collect);
        }
    }
}

static TARGET void cost_pass(const Job *job)
{
    int t;
    for (t = 0; t < strips_count(job->m); t++) {
        switch ((strip_rows(job->m, t) + LANES - 1) / LANES) {
        case 1: strip_pass(job, 1, t); break;
        case 2: strip_pass(job, 2, t); break;
        case 3: strip_pass(job, 3, t); break;
        default: strip_pass(job, 4, t); break;
        }
    }
}

/* Steps c * CHUNK ... last of strip t again, from its checkpoint, keeping each cell's choices: bit
 * l of k1[step][k] (left beat diag) and k2[step][k] (up beat both) for lane l of register k.
 * Registers 0 ... top run (a register needs only those above it); lanes below the strip's last row
 * compute padding. */
static TARGET void chunk_choices(const Job *job, int t, int c, int top, int last, unsigned char (*k1)[REGS],
                                 unsigned char (*k2)[REGS])
{
    const int n = job->n, i0 = 1 + HEIGHT * t, s1 = last + 1;
    const __m512i magnitude = _mm512_set1_epi64(0x7fffffffffffffffLL);
    const double *saved = job->checkpoints + ((size_t)t * chunks_count(n) + c) * SAVED;
    const double *r = job->r, *above = job->rows + (size_t)t * row_length(n) + PAD;
    __m512d window[REGS], left[REGS], diag[REGS], up[REGS];
    int k, s;
    for (k = 0; k <= top; k++) {
        window[k] = window_lanes(job->a, job->m, i0 + LANES * k);
        left[k] = _mm512_loadu_pd(saved + LANES * k);
        diag[k] = _mm512_loadu_pd(saved + LANES * (REGS + k));
    }
    for (s = c * CHUNK; s < s1; s++) {
        for (k = top; k >= 0; k--) {
            __m512d higher = k > 0 ? left[k - 1] : _mm512_set1_pd(above[s]);
            __mmask8 left_won, up_won;
            CELLS(window[k], r, s, LANES * k, higher, left[k], diag[k], up[k], left_won, up_won);
            k1[s - c * CHUNK][k] = (unsigned char)left_won;
            k2[s - c * CHUNK][k] = (unsigned char)up_won;
            diag[k] = up[k];
        }
    }
}

/* Eqs. 13/14 for the columns j < n - 1 that have 8 neighbours j + 1 to the right, 8 at a time,
 * with first_row's operations; returns the first column left to the caller. */
static TARGET int first_row_lanes(const double *a, const double *b, int n, double *row)
{
    const __m512i magnitude = _mm512_set1_epi64(0x7fffffffffffffffLL);
    const __m512d a0 = _mm512_set1_pd(a[0]), a1 = _mm512_set1_pd(a[1]);
    int j;
#define ABS_DIFF(x, y) _mm512_castsi512_pd(_mm512_and_si512(_mm512_castpd_si512(_mm512_sub_pd(x, y)), magnitude))
    for (j = 0; j + LANES < n; j += LANES) {
        __m512d here = _mm512_loadu_pd(b + j), next = _mm512_loadu_pd(b + j + 1);
        __m512d x = ABS_DIFF(a1, next), y = ABS_DIFF(a1, here), z = ABS_DIFF(a0, next);
        __m512d best = _mm512_min_pd(z, _mm512_min_pd(x, y));           /* x < y ? x : y, then z < best */
        _mm512_storeu_pd(row + j, _mm512_add_pd(ABS_DIFF(a0, here), best));
    }
#undef ABS_DIFF
    return j;
}

/* The smallest column holding the row's minimum (the tie rule of matching.h): the minimum, then
 * the first column equal to it. */
static TARGET int first_minimum_lanes(const double *row, int n)
{
    __m512d least = _mm512_set1_pd(INFINITY);
    double value = INFINITY;
    int j;
    for (j = 0; j + LANES <= n; j += LANES)
        least = _mm512_min_pd(least, _mm512_loadu_pd(row + j));
    value = _mm512_reduce_min_pd(least);
    for (; j < n; j++)
        value = row[j] < value ? row[j] : value;
    for (j = 0; j + LANES <= n; j += LANES) {
        __mmask8 equal = _mm512_cmp_pd_mask(_mm512_loadu_pd(row + j), _mm512_set1_pd(value), _CMP_EQ_OQ);
        if (equal)
            return j + __builtin_ctz(equal);
    }
    while (row[j] != value)
        j++;
    return j;
}

#else

int kamdtw_strips_supported(void)
{
    return 0;
}

static int first_row_lanes(const double *a, const double *b, int n, double *row)
{
    (void)a; (void)b; (void)n; (void)row;
    return 0;
}

static int first_minimum_lanes(const double *row, int n)
{
    (void)row; (void)n;
    return 0;
}

static void cost_pass(const Job *job)
{
    (void)job;
}

static void chunk_choices(const Job *job, int t, int c, int top, int last, unsigned char (*k1)[REGS],
                          unsigned char (*k2)[REGS])
{
    (void)job; (void)t; (void)c; (void)top; (void)last; (void)k1; (void)k2;
}

#endif

/* Eqs. 17/18 from the last-row minimum back to the first row, as kamdtw_mdtw_full does, with each
 * cell's choice recomputed chunk by chunk, up to the step where the path enters the chunk.
 * Returns the column where the path leaves the first row. */
static int path_start(const Job *job, int end)
{
    unsigned char k1[CHUNK][REGS], k2[CHUNK][REGS];
    int i = job->m - 1, j = end, strip = -1, chunk = -1;
    while (i > 0) {
        int t, row, s, bit, k;
        if (j == 0) {
            i--;
            continue;
        }
        t = (i - 1) / HEIGHT;
        row = (i - 1) % HEIGHT;            /* its lag */
        s = j + row;
        k = row / LANES;
        if (t != strip || s / CHUNK != chunk) {
            /* from here the path only climbs and goes left within the strip: k and s never grow */
            strip = t;
            chunk = s / CHUNK;
            chunk_choices(job, strip, chunk, k, s, k1, k2);
        }
        bit = 1 << (row % LANES);
        if (k2[s % CHUNK][k] & bit)
            i--;                       /* up */
        else if (k1[s % CHUNK][k] & bit)
            j--;                       /* left */
        else {
            i--;                       /* diagonal */
            j--;
        }
    }
    return j;
}

static Job make_job(const double *a, int m, const double *reversed, int capacity, int n, void *workspace)
{
    Job job;
    job.a = a;
    job.r = reversed + PAD + capacity - 1;
    job.rows = (double *)workspace;
    job.checkpoints = job.rows + checkpoints_offset(m, n);
    job.m = m;
    job.n = n;
    return job;
}

void kamdtw_mdtw_strips(const double *const *a, int m, const double *const *b, const double *const *reversed,
                        int capacity, int n, int count, void *workspace, KamdtwMatch *match)
{
    int k, j;
    for (k = 0; k < count; k++) {             /* one joint after the other, in one workspace */
        Job job = make_job(a[k], m, reversed[k], capacity, n, workspace);
        const double *last = job.rows + (size_t)strips_count(m) * row_length(n) + PAD;
        for (j = first_row_lanes(a[k], b[k], n, job.rows + PAD); j < n; j++)
            job.rows[PAD + j] = first_row(a[k], b[k], n, j);
        cost_pass(&job);
        match[k].end = first_minimum_lanes(last, n);
        match[k].cost = last[match[k].end];
        match[k].start = path_start(&job, match[k].end);
    }
}

double kamdtw_dtw_strips(const double *a, int m, const double *b, int n, void *workspace)
{
    double *reversed = (double *)workspace + scratch_offset(m, n);
    Job job = make_job(a, m, reversed, n, n, workspace);
    int j;
    for (j = 0; j < n; j++)
        kamdtw_strips_reference_put(reversed, n, j, b[j]);
    job.rows[PAD] = fabs(a[0] - b[0]);       /* the first row of kamdtw_dtw: a path starts at (0, 0) */
    for (j = 1; j < n; j++)
        job.rows[PAD + j] = fabs(a[0] - b[j]) + job.rows[PAD + j - 1];
    cost_pass(&job);
    return job.rows[(size_t)strips_count(m) * row_length(n) + PAD + n - 1];
}
