/* strips_kernel.h: the strips' vector code, written once for a vector of W doubles and included by
 * strips.c once per instruction set (AVX-512: W = 8; AVX2: W = 4). The includer defines:
 *   KERNEL(name)       the name of this instance's function `name`
 *   KERNEL_TARGET      the function attribute that enables the instruction set
 *   W, VEC             lanes, and the vector type
 *   V_LOAD(p) V_STORE(p, v) V_SET1(x) V_SUB(a, b) V_ADD(a, b)
 *   V_MIN(a, b)        (a < b) ? a : b, lane by lane (the MINPD rule)
 *   V_MAX(a, b)        (a > b) ? a : b, lane by lane
 *   V_MAGNITUDE        a vector that clears the sign bit when and-ed (declared once per function)
 *   V_ABS(x)           |x|, with `magnitude` = V_MAGNITUDE in scope
 *   V_LT_BITS(a, b)    bit l set where a[l] < b[l] (ordered)
 *   V_EQ_BITS(a, b)    bit l set where a[l] == b[l]
 *   V_UP0(last, x)     (x, last[0], ..., last[W - 2]): lanes one down, x into lane 0
 *   V_PICK(lane)       whatever V_COLLECT needs to take lane `lane` (computed once per strip)
 *   V_COLLECT(c, v, pick)  (c[1], ..., c[W - 1], v[lane]): the collector of a strip's last row
 *   V_REDUCE_MIN(v)    the least lane
 * A strip is REGS registers of W lanes, REGS * W rows (see strips.c for the geometry). The end of
 * this file undefines all of the above, ready for the next instance. */

#define K_HEIGHT (REGS * W)
#define K_SAVED ((2 * REGS + 2) * W)

/* Window samples of the rows of register k of the strip at i0: i0 + k, i0 + k + R, ... (zero past
 * the window's end). */
static inline __attribute__((always_inline)) KERNEL_TARGET VEC KERNEL(window_lanes)(const double *a, int m, int i0,
                                                                                   int k)
{
    double lanes[W];
    int l;
    for (l = 0; l < W; l++)
        lanes[l] = i0 + k + REGS * l < m ? a[i0 + k + REGS * l] : 0.0;
    return V_LOAD(lanes);
}

/* b[x], b[x - R], ... (x >= -R: floor division) */
static inline __attribute__((always_inline)) KERNEL_TARGET VEC KERNEL(reference_lanes)(const Job *job, int x)
{
    const int phase = (x + REGS) % REGS, y = (x + REGS) / REGS - 1;
    return V_LOAD(job->phase[phase] - y);
}

/* One cell vector, in place (a macro, so that registers stay registers): the new left from left,
 * diag and up; k1, k2: the lanes where left beat diag, where up beat both (eq. 16's order,
 * strictly smaller). */
#define K_CELLS(window, ref, left_in, diag, up, left_out, k1, k2)                                               \
    do {                                                                                                       \
        VEC cost_ = V_ABS(V_SUB(window, ref));                                                                 \
        VEC best_ = V_MIN(left_in, diag);                   /* (left < diag) ? left : diag */                  \
        k1 = V_LT_BITS(left_in, diag);                                                                         \
        k2 = V_LT_BITS(up, best_);                                                                             \
        best_ = V_MIN(up, best_);                            /* (up < best) ? up : best */                     \
        left_out = V_ADD(cost_, best_);                                                                        \
    } while (0)

/* Step s = s0 + i of the pass (i a constant 0..7; s0 a multiple of 8): p = i & 1 holds step s in
 * L[k][p] and U[p] (overwriting step s - 2), 1 - p holds step s - 1. Registers run from the last to
 * 0, so that each reads the one before it as it was. Every W steps the collector is full and
 * stored. */
#define K_PASS_STEP(i)                                                                                         \
    do {                                                                                                       \
        enum { p_ = (i) & 1, q_ = 1 - ((i) & 1) };                                                             \
        const int s_ = s0 + (i);                                                                               \
        int k_;                                                                                                \
        U[p_] = V_UP0(L[REGS - 1][q_], above[s_]);                                                             \
        _Pragma("GCC unroll 8")                                                                                \
        for (k_ = REGS - 1; k_ >= 1; k_--)                                                                     \
            K_CELLS(V_LOAD(windows + W * k_), KERNEL(reference_lanes)(job, s_ - k_), L[k_][q_], L[k_ - 1][p_], \
                    L[k_ - 1][q_], L[k_][p_], k1, k2);                                                         \
        K_CELLS(V_LOAD(windows), KERNEL(reference_lanes)(job, s_), L[0][q_], U[q_], U[p_], L[0][p_], k1, k2);  \
        collect = V_COLLECT(collect, L[bottom][p_], pick);                                                     \
        if (((i) + 1) % W == 0)                                                                                \
            V_STORE(below + s_ + 1 - W, collect);                                                              \
    } while (0)

/* The cost pass of strip t, whose last row is in register `bottom` (a constant after inlining).
 * Steps run in blocks of 8, rounded up past the end: the extra cells are computed from padding and
 * their last-row values stored into the padding of the strip's last row. */
static inline __attribute__((always_inline)) KERNEL_TARGET void KERNEL(strip_pass_to)(const Job *job, int t,
                                                                                     const int bottom)
{
    const int n = job->n, i0 = 1 + K_HEIGHT * t, lag = strip_rows(job, t) - 1, steps = n + lag;
    const size_t len = row_length(n);
    const VEC magnitude = V_MAGNITUDE;
    const double *above = job->rows + (size_t)t * len + PAD;
    double *below = job->rows + (size_t)(t + 1) * len + PAD - lag;      /* step s holds column s - lag */
    double *saved = job->checkpoints + (size_t)t * chunks_count(n) * K_SAVED;
    double windows[REGS * W];
    /* pruning: the bound; rows past the window (the last strip's) +inf, so that they never hold it up */
    const int prune = job->bound < INFINITY;
    const VEC bound = V_SET1(job->bound);
    double past_window[REGS * W];
    VEC L[REGS][2], U[2], collect = V_SET1(INFINITY);
    unsigned k1, k2;
    int k, s0;
    V_PICK_DECL(pick, lag / REGS);
    (void)k1; (void)k2;                                   /* the pass needs costs only */
#pragma GCC unroll 8   /* every k-loop unrolled: the arrays become registers */
    for (k = 0; k < REGS; k++) {
        V_STORE(windows + W * k, KERNEL(window_lanes)(job->a, job->m, i0, k));
        L[k][0] = L[k][1] = V_SET1(INFINITY);
    }
    for (k = 0; k < REGS * W; k++)          /* row k / W + REGS * (k % W) of the strip */
        past_window[k] = k / W + REGS * (k % W) <= lag ? -INFINITY : INFINITY;
    U[0] = U[1] = V_SET1(INFINITY);
    for (s0 = 0; s0 < steps; s0 += 8) {
        /* Pruning, every chunk: steps s0 - 2 and s0 - 1 (L) and the row above at s0 - 1 (U's lane 0)
         * all above the bound: skip to where the row above comes under it (strips.h). */
        if (prune && s0 % CHUNK == 0 && s0 > 0 && above[s0 - 1] > job->bound) {
            VEC least = V_MAX(V_MIN(L[0][0], L[0][1]), V_LOAD(past_window));
#pragma GCC unroll 8
            for (k = 1; k < REGS; k++)
                least = V_MIN(least, V_MAX(V_MIN(L[k][0], L[k][1]), V_LOAD(past_window + W * k)));
            if (V_LT_BITS(bound, least) == (1u << W) - 1) {
                const int resume = skip_dead_steps(job, t, above, below, saved, K_SAVED, s0, steps);
                if (resume > s0) {
#pragma GCC unroll 8
                    for (k = 0; k < REGS; k++)
                        L[k][0] = L[k][1] = V_SET1(INFINITY);
                    U[0] = U[1] = V_SET1(INFINITY);
                    s0 = resume;
                    if (s0 >= steps)
                        break;
                }
            }
        }
        if (s0 % CHUNK == 0) {
            double *at = saved + (size_t)(s0 / CHUNK) * K_SAVED;
#pragma GCC unroll 8
            for (k = 0; k < REGS; k++) {
                V_STORE(at + W * (2 * k), L[k][0]);
                V_STORE(at + W * (2 * k + 1), L[k][1]);
            }
            V_STORE(at + W * 2 * REGS, U[0]);
            V_STORE(at + W * (2 * REGS + 1), U[1]);
        }
        K_PASS_STEP(0);
        K_PASS_STEP(1);
        K_PASS_STEP(2);
        K_PASS_STEP(3);
        K_PASS_STEP(4);
        K_PASS_STEP(5);
        K_PASS_STEP(6);
        K_PASS_STEP(7);
    }
}

static KERNEL_TARGET void KERNEL(cost_pass)(const Job *job)
{
    int t;
    for (t = 0; t < strips_count(job, job->m); t++) {
        switch ((strip_rows(job, t) - 1) % REGS) {
        case 0: KERNEL(strip_pass_to)(job, t, 0); break;
        case 1: KERNEL(strip_pass_to)(job, t, 1); break;
        case 2: KERNEL(strip_pass_to)(job, t, 2); break;
        case 3: KERNEL(strip_pass_to)(job, t, 3); break;
        case 4: KERNEL(strip_pass_to)(job, t, 4); break;
        case 5: KERNEL(strip_pass_to)(job, t, 5); break;
        case 6: KERNEL(strip_pass_to)(job, t, 6); break;
        default: KERNEL(strip_pass_to)(job, t, 7); break;
        }
    }
}

/* Steps c * CHUNK ... last of strip t again, from its checkpoint, keeping each cell's choices: bit
 * l of k1[step][k] (left beat diag) and k2[step][k] (up beat both) for lane l of register k. */
static KERNEL_TARGET void KERNEL(chunk_choices)(const Job *job, int t, int c, int last, unsigned char (*k1)[REGS],
                                                unsigned char (*k2)[REGS])
{
    const int n = job->n, i0 = 1 + K_HEIGHT * t;
    const VEC magnitude = V_MAGNITUDE;
    const double *at = job->checkpoints + ((size_t)t * chunks_count(n) + c) * K_SAVED;
    const double *above = job->rows + (size_t)t * row_length(n) + PAD;
    VEC window[REGS], L[REGS][2], U[2];
    int k, s;
    for (k = 0; k < REGS; k++) {
        window[k] = KERNEL(window_lanes)(job->a, job->m, i0, k);
        L[k][0] = V_LOAD(at + W * (2 * k));
        L[k][1] = V_LOAD(at + W * (2 * k + 1));
    }
    U[0] = V_LOAD(at + W * 2 * REGS);
    U[1] = V_LOAD(at + W * (2 * REGS + 1));
    for (s = c * CHUNK; s <= last; s++) {
        const int p = s & 1, q = 1 - p;
        unsigned left_won, up_won;
        U[p] = V_UP0(L[REGS - 1][q], above[s]);
        for (k = REGS - 1; k >= 0; k--) {
            VEC diag = k > 0 ? L[k - 1][p] : U[q], up = k > 0 ? L[k - 1][q] : U[p];
            K_CELLS(window[k], KERNEL(reference_lanes)(job, s - k), L[k][q], diag, up, L[k][p], left_won, up_won);
            k1[s - c * CHUNK][k] = (unsigned char)left_won;
            k2[s - c * CHUNK][k] = (unsigned char)up_won;
        }
    }
}

/* Eqs. 13/14 for the columns j < n - 1 that have W neighbours j + 1 to the right, W at a time,
 * with kamdtw_mdtw_first_row's operations; returns the first column left to the caller. */
static KERNEL_TARGET int KERNEL(first_row_lanes)(const double *a, const double *b, int n, double *row)
{
    const VEC magnitude = V_MAGNITUDE, a0 = V_SET1(a[0]), a1 = V_SET1(a[1]);
    int j;
    for (j = 0; j + W < n; j += W) {
        VEC here = V_LOAD(b + j), next = V_LOAD(b + j + 1);
        VEC x = V_ABS(V_SUB(a1, next)), y = V_ABS(V_SUB(a1, here)), z = V_ABS(V_SUB(a0, next));
        VEC best = V_MIN(z, V_MIN(x, y));                                  /* x < y ? x : y, then z < best */
        V_STORE(row + j, V_ADD(V_ABS(V_SUB(a0, here)), best));
    }
    return j;
}

/* The smallest column holding the row's minimum (the tie rule of matching.h): the minimum, then
 * the first column equal to it. A row with a NaN (which samples within KAMDTW_SAMPLE_LIMIT never
 * give) may have a minimum that no column equals: then kamdtw_mdtw's scan decides, so that the
 * column is never one beyond the row. */
static KERNEL_TARGET int KERNEL(first_minimum_lanes)(const double *row, int n)
{
    VEC least = V_SET1(INFINITY);
    double value;
    int j, least_column;
    for (j = 0; j + W <= n; j += W)
        least = V_MIN(least, V_LOAD(row + j));
    value = V_REDUCE_MIN(least);
    for (; j < n; j++)
        value = row[j] < value ? row[j] : value;
    for (j = 0; j + W <= n; j += W) {
        unsigned equal = V_EQ_BITS(V_LOAD(row + j), V_SET1(value));
        if (equal)
            return j + __builtin_ctz(equal);
    }
    while (j < n && row[j] != value)
        j++;
    if (j < n)
        return j;
    for (least_column = 0, j = 1; j < n; j++)
        if (row[j] < row[least_column])
            least_column = j;
    return least_column;
}

#undef K_HEIGHT
#undef K_SAVED
#undef K_CELLS
#undef K_PASS_STEP
#undef KERNEL
#undef KERNEL_TARGET
#undef W
#undef VEC
#undef V_LOAD
#undef V_STORE
#undef V_SET1
#undef V_SUB
#undef V_ADD
#undef V_MIN
#undef V_MAX
#undef V_MAGNITUDE
#undef V_ABS
#undef V_LT_BITS
#undef V_EQ_BITS
#undef V_UP0
#undef V_PICK_DECL
#undef V_COLLECT
#undef V_REDUCE_MIN
