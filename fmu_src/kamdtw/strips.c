/* strips.c: see strips.h.
 *
 * Geometry. A strip is R = 8 registers of W lanes (W = 8 with AVX-512: 64 rows; W = 4 with AVX2:
 * 32 rows), i0 = 1 + RWt ... , interleaved: row i0 + r is lane r / R of register r % R. Row r lags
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
 * cycles); 8 independent registers a step keep the vector ports busy meanwhile, with 5 vector
 * operations per register (subtract, magnitude, two minima, add) and 2 or 3 per step besides.
 * The vector code is in strips_kernel.h, included once per instruction set.
 *
 * The reference a register k needs in step s, b[x], b[x - R], ... b[x - 7R] with x = s - k, is one
 * vector load from the reference stored in R phases (x mod R), each reversed (reference_put).
 *
 * Workspace (doubles): rows[0] is the first row of d (eqs. 13/14), rows[t + 1] the last row of strip
 * t, each PAD + n + PAD; then, per strip and chunk of CHUNK steps, what a strip carries from step to
 * step (each register's last two steps and register 0's up); then room for a DTW's reference
 * section in the phase layout.
 */
#include "kamdtw/strips.h"

#include <math.h>
#include <string.h>

#define PAD KAMDTW_STRIP_PAD
#define CHUNK KAMDTW_STRIP_CHUNK
#define REGS 8                          /* registers of a strip, and phases of a stored reference */
#define MAX_HEIGHT (REGS * 8)           /* rows of an AVX-512 strip */
#define MIN_HEIGHT (REGS * 4)           /* rows of an AVX2 strip */
#define PHASE_PAD 16                    /* doubles around each phase of a stored reference */

static int chunks_count(int n) { return (n + MAX_HEIGHT + 8 + CHUNK - 1) / CHUNK; }   /* steps rounded up */
static int strips_of(int m, int height) { return (m - 1 + height - 1) / height; }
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

/* rows, checkpoints (laid out for the strips' height), then a DTW's reference section in the phase
 * layout, after the room either instruction set's strips need */
static size_t checkpoints_offset(int m, int n, int height) { return (size_t)(strips_of(m, height) + 1) * row_length(n); }
static size_t layout_end(int m, int n, int height)
{
    return checkpoints_offset(m, n, height) + (size_t)strips_of(m, height) * (size_t)chunks_count(n) * (2 * REGS + 2) *
                                                  (size_t)(height / REGS);
}
static size_t scratch_offset(int m, int n)
{
    size_t small = layout_end(m, n, MIN_HEIGHT), large = layout_end(m, n, MAX_HEIGHT);
    return small > large ? small : large;
}

size_t kamdtw_strips_workspace_size(int m, int n)
{
    return sizeof(double) * (scratch_offset(m, n) + kamdtw_strips_reference_size(n));
}

typedef struct {
    const double *a;        /* window, m samples */
    const double *phase[REGS]; /* the stored reference's phases, at PHASE_PAD + C - 1: phase[x % R] - x / R */
    double *rows;           /* strips_count + 1 rows */
    double *checkpoints;    /* [strip][chunk][saved] */
    int m, n;
    int height;             /* rows of a strip: 8 registers of the instruction set's lanes */
    double bound;           /* cells above it are pruned (+inf: none; strips.h) */
    size_t *skipped;        /* matrix cells the pruning skipped, added to */
} Job;

static int strips_count(const Job *job, int m) { return strips_of(m, job->height); }

/* Rows of strip t; the last one's lag is one less. */
static int strip_rows(const Job *job, int t)
{
    int rows = job->m - 1 - job->height * t;
    return rows < job->height ? rows : job->height;
}

/* Pruning (strips.h): strip t's steps from s0 (a multiple of CHUNK) on are known to exceed the
 * bound until the row above does again, at its first column x >= s0 of at most the bound (x < n; none:
 * the pass's end). Marks the skipped steps as the pass would have left them had it pruned each cell
 * to +inf (the strip's last row, and the checkpoints of the chunks that start in them, `saved` doubles
 * each) and returns the step, a multiple of 8 at or before x, from which the pass goes on with every
 * register +inf. */
static int skip_dead_steps(const Job *job, int t, const double *above, double *below, double *checkpoints,
                           size_t saved, int s0, int steps)
{
    int x = s0, resume, s, row;
    size_t i;
    while (x < job->n && !(above[x] <= job->bound))
        x++;
    resume = x < job->n ? x / 8 * 8 : (steps + 7) / 8 * 8;
    for (row = 0; row < strip_rows(job, t); row++) {      /* row's columns s - row within the matrix */
        const int first = s0 - row > 0 ? s0 - row : 0, end = resume - row < job->n ? resume - row : job->n;
        if (end > first)
            *job->skipped += (size_t)(end - first);
    }
    for (s = s0; s < resume; s++)
        below[s] = INFINITY;
    for (s = s0; s < resume; s += CHUNK)
        for (i = 0; i < saved; i++)
            checkpoints[(size_t)(s / CHUNK) * saved + i] = INFINITY;
    return resume;
}

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#include <immintrin.h>

static unsigned hidden_isas;      /* kamdtw_strips_hide: tests playing a CPU without them */

void kamdtw_strips_hide(unsigned isas)
{
    hidden_isas = isas;
}

int kamdtw_strips_supported(KamdtwStripsIsa isa)
{
    static int avx512 = -1, avx2 = -1;
    if (avx512 < 0) {
        __builtin_cpu_init();
        avx512 = __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq");
        avx2 = __builtin_cpu_supports("avx2");
    }
    if (hidden_isas & (1u << isa))
        return 0;
    return isa == KAMDTW_STRIPS_AVX512 ? avx512 : isa == KAMDTW_STRIPS_AVX2 ? avx2 : 0;
}

/* ------------------------------------------------------------ AVX-512: 8 lanes */
#define KERNEL(name) name##_avx512
#define KERNEL_TARGET __attribute__((target("avx512f,avx512dq")))
#define W 8
#define VEC __m512d
#define V_LOAD(p) _mm512_loadu_pd(p)
#define V_STORE(p, v) _mm512_storeu_pd(p, v)
#define V_SET1(x) _mm512_set1_pd(x)
#define V_SUB(a, b) _mm512_sub_pd(a, b)
#define V_ADD(a, b) _mm512_add_pd(a, b)
#define V_MIN(a, b) _mm512_min_pd(a, b)
#define V_MAX(a, b) _mm512_max_pd(a, b)
#define V_MAGNITUDE _mm512_castsi512_pd(_mm512_set1_epi64(0x7fffffffffffffffLL))
#define V_ABS(x) _mm512_castsi512_pd(_mm512_and_si512(_mm512_castpd_si512(x), _mm512_castpd_si512(magnitude)))
#define V_LT_BITS(a, b) ((unsigned)_mm512_cmp_pd_mask(a, b, _CMP_LT_OQ))
#define V_EQ_BITS(a, b) ((unsigned)_mm512_cmp_pd_mask(a, b, _CMP_EQ_OQ))
#define V_UP0(last, x)                                                                                         \
    _mm512_castsi512_pd(_mm512_alignr_epi64(_mm512_castpd_si512(last), _mm512_castpd_si512(_mm512_set1_pd(x)), 7))
#define V_PICK_DECL(pick, lane) const __m512i pick = _mm512_set_epi64(8 + (lane), 7, 6, 5, 4, 3, 2, 1)
#define V_COLLECT(c, v, pick) _mm512_permutex2var_pd(c, pick, v)
#define V_REDUCE_MIN(v) _mm512_reduce_min_pd(v)
#include "kamdtw/strips_kernel.h"

/* ------------------------------------------------------------ AVX2: 4 lanes */
__attribute__((target("avx2"))) static inline double min_of_lanes_avx2(__m256d v)
{
    __m128d half = _mm_min_pd(_mm256_castpd256_pd128(v), _mm256_extractf128_pd(v, 1));
    return _mm_cvtsd_f64(_mm_min_sd(half, _mm_unpackhi_pd(half, half)));
}

#define KERNEL(name) name##_avx2
#define KERNEL_TARGET __attribute__((target("avx2")))
#define W 4
#define VEC __m256d
#define V_LOAD(p) _mm256_loadu_pd(p)
#define V_STORE(p, v) _mm256_storeu_pd(p, v)
#define V_SET1(x) _mm256_set1_pd(x)
#define V_SUB(a, b) _mm256_sub_pd(a, b)
#define V_ADD(a, b) _mm256_add_pd(a, b)
#define V_MIN(a, b) _mm256_min_pd(a, b)
#define V_MAX(a, b) _mm256_max_pd(a, b)
#define V_MAGNITUDE _mm256_castsi256_pd(_mm256_set1_epi64x(0x7fffffffffffffffLL))
#define V_ABS(x) _mm256_and_pd(x, magnitude)
#define V_LT_BITS(a, b) ((unsigned)_mm256_movemask_pd(_mm256_cmp_pd(a, b, _CMP_LT_OQ)))
#define V_EQ_BITS(a, b) ((unsigned)_mm256_movemask_pd(_mm256_cmp_pd(a, b, _CMP_EQ_OQ)))
#define V_UP0(last, x) _mm256_blend_pd(_mm256_permute4x64_pd(last, _MM_SHUFFLE(2, 1, 0, 0)), _mm256_set1_pd(x), 0x1)
/* lane `lane` of v to every lane: its two 32-bit halves by index */
#define V_PICK_DECL(pick, lane)                                                                                \
    const __m256i pick = _mm256_setr_epi32(2 * (lane), 2 * (lane) + 1, 2 * (lane), 2 * (lane) + 1, 2 * (lane), \
                                           2 * (lane) + 1, 2 * (lane), 2 * (lane) + 1)
#define V_COLLECT(c, v, pick)                                                                                  \
    _mm256_blend_pd(_mm256_permute4x64_pd(c, _MM_SHUFFLE(0, 3, 2, 1)),                                         \
                    _mm256_castps_pd(_mm256_permutevar8x32_ps(_mm256_castpd_ps(v), pick)), 0x8)
#define V_REDUCE_MIN(v) min_of_lanes_avx2(v)
#include "kamdtw/strips_kernel.h"

static void cost_pass(KamdtwStripsIsa isa, const Job *job)
{
    if (isa == KAMDTW_STRIPS_AVX512)
        cost_pass_avx512(job);
    else
        cost_pass_avx2(job);
}

static void chunk_choices(KamdtwStripsIsa isa, const Job *job, int t, int c, int last, unsigned char (*k1)[REGS],
                          unsigned char (*k2)[REGS])
{
    if (isa == KAMDTW_STRIPS_AVX512)
        chunk_choices_avx512(job, t, c, last, k1, k2);
    else
        chunk_choices_avx2(job, t, c, last, k1, k2);
}

static int first_row_lanes(KamdtwStripsIsa isa, const double *a, const double *b, int n, double *row)
{
    return isa == KAMDTW_STRIPS_AVX512 ? first_row_lanes_avx512(a, b, n, row) : first_row_lanes_avx2(a, b, n, row);
}

static int first_minimum_lanes(KamdtwStripsIsa isa, const double *row, int n)
{
    return isa == KAMDTW_STRIPS_AVX512 ? first_minimum_lanes_avx512(row, n) : first_minimum_lanes_avx2(row, n);
}

#else

void kamdtw_strips_hide(unsigned isas)
{
    (void)isas;
}

int kamdtw_strips_supported(KamdtwStripsIsa isa)
{
    (void)isa;
    return 0;
}

static void cost_pass(KamdtwStripsIsa isa, const Job *job)
{
    (void)isa; (void)job;
}

static void chunk_choices(KamdtwStripsIsa isa, const Job *job, int t, int c, int last, unsigned char (*k1)[REGS],
                          unsigned char (*k2)[REGS])
{
    (void)isa; (void)job; (void)t; (void)c; (void)last; (void)k1; (void)k2;
}

static int first_row_lanes(KamdtwStripsIsa isa, const double *a, const double *b, int n, double *row)
{
    (void)isa; (void)a; (void)b; (void)n; (void)row;
    return 0;
}

static int first_minimum_lanes(KamdtwStripsIsa isa, const double *row, int n)
{
    (void)isa; (void)row; (void)n;
    return 0;
}

#endif

KamdtwStripsIsa kamdtw_strips_best(void)
{
    return kamdtw_strips_supported(KAMDTW_STRIPS_AVX512) ? KAMDTW_STRIPS_AVX512
           : kamdtw_strips_supported(KAMDTW_STRIPS_AVX2) ? KAMDTW_STRIPS_AVX2 : KAMDTW_STRIPS_NONE;
}

/* Eqs. 17/18 from the last-row minimum back to the first row, as kamdtw_mdtw_full does, with each
 * cell's choice recomputed chunk by chunk, up to the step where the path enters the chunk.
 * Returns the column where the path leaves the first row. */
static int path_start(KamdtwStripsIsa isa, const Job *job, int end)
{
    unsigned char k1[CHUNK][REGS], k2[CHUNK][REGS];
    int i = job->m - 1, j = end, strip = -1, chunk = -1;
    while (i > 0) {
        int t, row, s, bit, k;
        if (j == 0) {
            i--;
            continue;
        }
        t = (i - 1) / job->height;
        row = (i - 1) % job->height;       /* its lag */
        s = j + row;
        k = row % REGS;                    /* register */
        bit = 1 << (row / REGS);           /* lane */
        if (t != strip || s / CHUNK != chunk) {
            /* from here the path only climbs and goes left within the strip: s never grows */
            strip = t;
            chunk = s / CHUNK;
            chunk_choices(isa, job, strip, chunk, s, k1, k2);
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

static Job make_job(KamdtwStripsIsa isa, const double *a, int m, const double *stored, int capacity, int n,
                   void *workspace)
{
    Job job;
    int phase;
    job.height = isa == KAMDTW_STRIPS_AVX512 ? MAX_HEIGHT : MIN_HEIGHT;
    job.a = a;
    for (phase = 0; phase < REGS; phase++)
        job.phase[phase] = stored + (size_t)phase * phase_length(capacity) + PHASE_PAD + phase_capacity(capacity) - 1;
    job.rows = (double *)workspace;
    job.checkpoints = job.rows + checkpoints_offset(m, n, job.height);
    job.m = m;
    job.n = n;
    job.bound = INFINITY;
    job.skipped = NULL;
    return job;
}

static int prune_enabled = 1;     /* kamdtw_strips_prune */

void kamdtw_strips_prune(int enabled)
{
    prune_enabled = enabled;
}

size_t kamdtw_mdtw_strips(KamdtwStripsIsa isa, const double *const *a, int m, const double *const *b,
                          const double *const *stored, int capacity, int n, int count, const double *bounds,
                          void *workspace, KamdtwMatch *match)
{
    size_t skipped = 0;
    int k, j;
    for (k = 0; k < count; k++) {             /* one joint after the other, in one workspace */
        Job job = make_job(isa, a[k], m, stored[k], capacity, n, workspace);
        if (bounds != NULL && prune_enabled)
            job.bound = bounds[k];
        job.skipped = &skipped;
        const double *last = job.rows + (size_t)strips_count(&job, m) * row_length(n) + PAD;
        for (j = first_row_lanes(isa, a[k], b[k], n, job.rows + PAD); j < n; j++)
            job.rows[PAD + j] = kamdtw_mdtw_first_row(a[k], b[k], n, j);
        cost_pass(isa, &job);
        match[k].end = first_minimum_lanes(isa, last, n);
        match[k].cost = last[match[k].end];
        match[k].start = path_start(isa, &job, match[k].end);
    }
    return (size_t)count * (size_t)m * (size_t)n - skipped;
}

double kamdtw_dtw_strips(KamdtwStripsIsa isa, const double *a, int m, const double *b, int n, void *workspace)
{
    double *stored = (double *)workspace + scratch_offset(m, n);
    Job job = make_job(isa, a, m, stored, n, n, workspace);
    int j;
    for (j = 0; j < n; j++)
        kamdtw_strips_reference_put(stored, n, j, b[j]);
    job.rows[PAD] = fabs(a[0] - b[0]);       /* the first row of kamdtw_dtw: a path starts at (0, 0) */
    for (j = 1; j < n; j++)
        job.rows[PAD + j] = fabs(a[0] - b[j]) + job.rows[PAD + j - 1];
    cost_pass(isa, &job);
    return job.rows[(size_t)strips_count(&job, m) * row_length(n) + PAD + n - 1];
}
