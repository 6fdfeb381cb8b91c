/* strips.c: see strips.h.
 *
 * Geometry. A strip is KAMDTW_STRIP_ROWS = 64 consecutive rows of d, i0 = 1 + 64t ... i0 + 63, held
 * in R = 8 registers of 8 lanes, interleaved: row i0 + r is lane r / R of register r % R. Row r lags
 * r columns: in step s it computes column s - r, so each step is one anti-diagonal of the strip.
 * Neighbours of a cell, from earlier steps: left is the same lane one step earlier; up is row r - 1
 * one step earlier, which is the same lane of the register before (the last register, one lane
 * lower, for register 0; the row above the strip, column s, for row 0); diag is row r - 1 two steps
 * earlier. Interleaving makes "up" a register of its own for 7 registers of 8: only register 0
 * needs a shift of lanes per step. Cells left of column 0 are +inf, so column 0 takes its only
 * predecessor, up (eq. 15), by the ordinary rule. Cells right of column n - 1 are computed from
 * padding and never read by a cell inside the matrix.
 *
 * Why 8 registers: a cell waits for its left and upper neighbours through min, min, add (about 12
 * cycles); 8 independent registers a step keep the two vector ports busy meanwhile, with 5 vector
 * operations per 8 cells (subtract, magnitude, two minima, add) and 2 per step besides.
 *
 * The reference a register k needs in step s, b[x], b[x - R], ... b[x - 7R] with x = s - k, is one
 * vector load from the reference stored in R phases (x mod R), each reversed (reference_put).
 *
 * Workspace (doubles): rows[0] is the first row of d (eqs. 13/14), rows[t + 1] the last row of strip
 * t, each PAD + n + PAD; then, per strip and chunk of CHUNK steps, what a strip carries from step to
 * step (SAVED doubles); then room for a DTW's reference section in the phase layout.
 */
#include "kamdtw/strips.h"

#include <math.h>
#include <string.h>

#define PAD KAMDTW_STRIP_PAD
#define HEIGHT KAMDTW_STRIP_ROWS
#define CHUNK KAMDTW_STRIP_CHUNK
#define LANES 8                         /* doubles in a register */
#define REGS (HEIGHT / LANES)           /* registers of a strip, and phases of a stored reference */
#define SAVED ((2 * REGS + 2) * LANES)  /* a checkpoint: each register's last two steps, and register 0's up */
#define PHASE_PAD 16                    /* doubles around each phase of a stored reference */

static int strips_count(int m) { return (m - 1 + HEIGHT - 1) / HEIGHT; }
static int chunks_count(int n) { return (n + HEIGHT + LANES + CHUNK - 1) / CHUNK; }   /* steps rounded up */
static size_t row_length(int n) { return (size_t)n + 2 * PAD; }

static int phase_capacity(int capacity) { return (capacity + REGS - 1) / REGS; }
static size_t phase_length(int capacity) { return (size_t)phase_capacity(capacity) + 2 * PHASE_PAD; }

size_t kamdtw_strips_reference_size(int capacity)
{
    return REGS * phase_length(capacity);
}

/* Sample j of phase j % R (R = REGS), at index PHASE_PAD + C - 1 - j / R of that phase (C = its
 * capacity): reading 8 doubles from phase x % R at PHASE_PAD + C - 1 - x / R gives b[x], b[x - R],
 * ... b[x - 7R]. */
void kamdtw_strips_reference_put(double *stored, int capacity, int j, double value)
{
    stored[(size_t)(j % REGS) * phase_length(capacity) + PHASE_PAD + phase_capacity(capacity) - 1 - j / REGS] = value;
}

/* rows, checkpoints, then a DTW's reference section in the phase layout */
static size_t checkpoints_offset(int m, int n) { return (size_t)(strips_count(m) + 1) * row_length(n); }
static size_t scratch_offset(int m, int n)
{
    return checkpoints_offset(m, n) + (size_t)strips_count(m) * (size_t)chunks_count(n) * SAVED;
}

size_t kamdtw_strips_workspace_size(int m, int n)
{
    return sizeof(double) * (scratch_offset(m, n) + kamdtw_strips_reference_size(n));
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
    const double *phase[REGS]; /* the stored reference's phases, at PHASE_PAD + C - 1: phase[x % R] - x / R */
    double *rows;           /* strips_count(m) + 1 rows */
    double *checkpoints;    /* [strip][chunk][SAVED] */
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

/* Window samples of the rows of register k of the strip at i0: i0 + k, i0 + k + R, ... (zero past
 * the window's end). */
INLINE __m512d window_lanes(const double *a, int m, int i0, int k)
{
    double lanes[LANES];
    int l;
    for (l = 0; l < LANES; l++)
        lanes[l] = i0 + k + REGS * l < m ? a[i0 + k + REGS * l] : 0.0;
    return _mm512_loadu_pd(lanes);
}

/* b[x], b[x - R], ... b[x - 7R] (x >= -R: floor division) */
INLINE __m512d reference_lanes(const Job *job, int x)
{
    const int phase = (x + REGS) % REGS, y = (x + REGS) / REGS - 1;
    return _mm512_loadu_pd(job->phase[phase] - y);
}

/* One cell vector, in place (a macro, so that registers stay registers): the new left from left,
 * diag and up; k1, k2: the lanes where left beat diag, where up beat both (eq. 16's order,
 * strictly smaller). */
#define CELLS(window, ref, left_in, diag, up, left_out, k1, k2)                                                 \
    do {                                                                                                       \
        __m512d cost_ = _mm512_castsi512_pd(                                                                   \
            _mm512_and_si512(_mm512_castpd_si512(_mm512_sub_pd(window, ref)), magnitude));                     \
        __m512d best_ = _mm512_min_pd(left_in, diag);      /* (left < diag) ? left : diag */                   \
        k1 = _mm512_cmp_pd_mask(left_in, diag, _CMP_LT_OQ);                                                    \
        k2 = _mm512_cmp_pd_mask(up, best_, _CMP_LT_OQ);                                                        \
        best_ = _mm512_min_pd(up, best_);                   /* (up < best) ? up : best */                      \
        left_out = _mm512_add_pd(cost_, best_);                                                                \
    } while (0)

/* Register 0's up in step s: the last register one step earlier, one lane lower, the row above in
 * lane 0. */
#define UP0(last, above_s)                                                                                     \
    _mm512_castsi512_pd(_mm512_alignr_epi64(_mm512_castpd_si512(last), _mm512_castpd_si512(_mm512_set1_pd(above_s)), 7))

/* Step s = s0 + i of the pass (i a constant 0..7; s0 a multiple of 8): p = i & 1 holds step s in
 * L[k][p] and U[p] (overwriting step s - 2), 1 - p holds step s - 1. Registers run from the last to
 * 0, so that each reads the one before it as it was. Register k's reference, x = s - k, is read
 * from memory (R loads a step are cheaper than keeping R vectors in registers). */
#define PASS_STEP(i)                                                                                           \
    do {                                                                                                       \
        enum { p_ = (i) & 1, q_ = 1 - ((i) & 1) };                                                             \
        const int s_ = s0 + (i);                                                                               \
        int k_;                                                                                                \
        U[p_] = UP0(L[REGS - 1][q_], above[s_]);                                                               \
        _Pragma("GCC unroll 8")                                                                                \
        for (k_ = REGS - 1; k_ >= 1; k_--)                                                                     \
            CELLS(_mm512_loadu_pd(windows + LANES * k_), reference_lanes(job, s_ - k_), L[k_][q_], L[k_ - 1][p_], \
                  L[k_ - 1][q_], L[k_][p_], k1, k2);                                                           \
        CELLS(_mm512_loadu_pd(windows), reference_lanes(job, s_), L[0][q_], U[q_], U[p_], L[0][p_], k1, k2);   \
        collect = _mm512_permutex2var_pd(collect, pick, L[bottom][p_]);                                        \
    } while (0)

/* The last row of strip t: register and lane. */
#define BOTTOM_REGISTER(lag) ((lag) % REGS)
#define BOTTOM_LANE(lag) ((lag) / REGS)

/* The cost pass of strip t, whose last row is in register `bottom` (a constant after inlining).
 * Steps run in blocks of 8, rounded up past the end: the extra cells are computed from padding and
 * their last-row values stored into the padding of the strip's last row. */
INLINE void strip_pass_to(const Job *job, int t, const int bottom)
{
    const int n = job->n, i0 = 1 + HEIGHT * t, lag = strip_rows(job->m, t) - 1, steps = n + lag;
    const size_t len = row_length(n);
    /* collect = (collect[1..7], the last row's lane): lanes shift down, the newest enters lane 7 */
    const __m512i pick = _mm512_set_epi64(8 + BOTTOM_LANE(lag), 7, 6, 5, 4, 3, 2, 1);
    const __m512i magnitude = _mm512_set1_epi64(0x7fffffffffffffffLL);
    const double *above = job->rows + (size_t)t * len + PAD;
    double *below = job->rows + (size_t)(t + 1) * len + PAD - lag;      /* step s holds column s - lag */
    double *saved = job->checkpoints + (size_t)t * chunks_count(n) * SAVED;
    double windows[REGS * LANES];
    __m512d L[REGS][2], U[2], collect = _mm512_set1_pd(INFINITY);
    __mmask8 k1, k2;
    int k, s0;
    (void)k1; (void)k2;                                   /* the pass needs costs only */
#pragma GCC unroll 8   /* every k-loop unrolled: the arrays become registers */
    for (k = 0; k < REGS; k++) {
        _mm512_storeu_pd(windows + LANES * k, window_lanes(job->a, job->m, i0, k));
        L[k][0] = L[k][1] = _mm512_set1_pd(INFINITY);
    }
    U[0] = U[1] = _mm512_set1_pd(INFINITY);
    for (s0 = 0; s0 < steps; s0 += LANES) {
        if (s0 % CHUNK == 0) {
            double *at = saved + (size_t)(s0 / CHUNK) * SAVED;
#pragma GCC unroll 8
            for (k = 0; k < REGS; k++) {
                _mm512_storeu_pd(at + LANES * (2 * k), L[k][0]);
                _mm512_storeu_pd(at + LANES * (2 * k + 1), L[k][1]);
            }
            _mm512_storeu_pd(at + LANES * 2 * REGS, U[0]);
            _mm512_storeu_pd(at + LANES * (2 * REGS + 1), U[1]);
        }
        PASS_STEP(0);
        PASS_STEP(1);
        PASS_STEP(2);
        PASS_STEP(3);
        PASS_STEP(4);
        PASS_STEP(5);
        PASS_STEP(6);
        PASS_STEP(7);
        _mm512_storeu_pd(below + s0, collect);
    }
}

static TARGET void cost_pass(const Job *job)
{
    int t;
    for (t = 0; t < strips_count(job->m); t++) {
        switch (BOTTOM_REGISTER(strip_rows(job->m, t) - 1)) {
        case 0: strip_pass_to(job, t, 0); break;
        case 1: strip_pass_to(job, t, 1); break;
        case 2: strip_pass_to(job, t, 2); break;
        case 3: strip_pass_to(job, t, 3); break;
        case 4: strip_pass_to(job, t, 4); break;
        case 5: strip_pass_to(job, t, 5); break;
        case 6: strip_pass_to(job, t, 6); break;
        default: strip_pass_to(job, t, 7); break;
        }
    }
}

/* Steps c * CHUNK ... last of strip t again, from its checkpoint, keeping each cell's choices: bit
 * l of k1[step][k] (left beat diag) and k2[step][k] (up beat both) for lane l of register k. */
static TARGET void chunk_choices(const Job *job, int t, int c, int last, unsigned char (*k1)[REGS],
                                 unsigned char (*k2)[REGS])
{
    const int n = job->n, i0 = 1 + HEIGHT * t;
    const __m512i magnitude = _mm512_set1_epi64(0x7fffffffffffffffLL);
    const double *at = job->checkpoints + ((size_t)t * chunks_count(n) + c) * SAVED;
    const double *above = job->rows + (size_t)t * row_length(n) + PAD;
    __m512d window[REGS], L[REGS][2], U[2];
    int k, s;
    for (k = 0; k < REGS; k++) {
        window[k] = window_lanes(job->a, job->m, i0, k);
        L[k][0] = _mm512_loadu_pd(at + LANES * (2 * k));
        L[k][1] = _mm512_loadu_pd(at + LANES * (2 * k + 1));
    }
    U[0] = _mm512_loadu_pd(at + LANES * 2 * REGS);
    U[1] = _mm512_loadu_pd(at + LANES * (2 * REGS + 1));
    for (s = c * CHUNK; s <= last; s++) {
        const int p = s & 1, q = 1 - p;
        __mmask8 left_won, up_won;
        U[p] = UP0(L[REGS - 1][q], above[s]);
        for (k = REGS - 1; k >= 0; k--) {
            __m512d diag = k > 0 ? L[k - 1][p] : U[q], up = k > 0 ? L[k - 1][q] : U[p];
            CELLS(window[k], reference_lanes(job, s - k), L[k][q], diag, up, L[k][p], left_won, up_won);
            k1[s - c * CHUNK][k] = (unsigned char)left_won;
            k2[s - c * CHUNK][k] = (unsigned char)up_won;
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

static void chunk_choices(const Job *job, int t, int c, int last, unsigned char (*k1)[REGS],
                          unsigned char (*k2)[REGS])
{
    (void)job; (void)t; (void)c; (void)last; (void)k1; (void)k2;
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
        k = row % REGS;                    /* register */
        bit = 1 << (row / REGS);           /* lane */
        if (t != strip || s / CHUNK != chunk) {
            /* from here the path only climbs and goes left within the strip: s never grows */
            strip = t;
            chunk = s / CHUNK;
            chunk_choices(job, strip, chunk, s, k1, k2);
        }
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

static Job make_job(const double *a, int m, const double *stored, int capacity, int n, void *workspace)
{
    Job job;
    int phase;
    job.a = a;
    for (phase = 0; phase < REGS; phase++)
        job.phase[phase] = stored + (size_t)phase * phase_length(capacity) + PHASE_PAD + phase_capacity(capacity) - 1;
    job.rows = (double *)workspace;
    job.checkpoints = job.rows + checkpoints_offset(m, n);
    job.m = m;
    job.n = n;
    return job;
}

void kamdtw_mdtw_strips(const double *const *a, int m, const double *const *b, const double *const *stored,
                        int capacity, int n, int count, void *workspace, KamdtwMatch *match)
{
    int k, j;
    for (k = 0; k < count; k++) {             /* one joint after the other, in one workspace */
        Job job = make_job(a[k], m, stored[k], capacity, n, workspace);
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
    double *stored = (double *)workspace + scratch_offset(m, n);
    Job job = make_job(a, m, stored, n, n, workspace);
    int j;
    for (j = 0; j < n; j++)
        kamdtw_strips_reference_put(stored, n, j, b[j]);
    job.rows[PAD] = fabs(a[0] - b[0]);       /* the first row of kamdtw_dtw: a path starts at (0, 0) */
    for (j = 1; j < n; j++)
        job.rows[PAD + j] = fabs(a[0] - b[j]) + job.rows[PAD + j - 1];
    cost_pass(&job);
    return job.rows[(size_t)strips_count(m) * row_length(n) + PAD + n - 1];
}
