/* strips.h: the mDTW of matching.h computed in strips of rows along anti-diagonals, a strip in eight
 * vector registers: 64 rows with AVX-512, 32 with AVX2. Plain C99 with x86-64 intrinsics, the
 * instruction set chosen at run time: kamdtw_strips_supported() says whether this CPU (and OS) can
 * run it; where neither can run, or on another compiler or architecture, callers use
 * kamdtw_mdtw_lanes.
 *
 * Why strips: along a row, each cell waits for its left neighbour, so a row-by-row matcher is bound
 * by the latency of min + add. In a strip, each row lags the one above by one column, and step s
 * computes one anti-diagonal of the strip, cells of which none depends on another of the same step. The row
 * above a strip enters at the top one value a step, and the strip's last row leaves at the bottom.
 * The rows are interleaved over the registers, so that a cell's upper neighbour is mostly in
 * another register rather than another lane: one lane shift per step instead of eight.
 *
 * Results are bit-identical to kamdtw_mdtw: every cell is the same sum of the same operands with
 * the same predecessor order (matching.h). The pass computes costs only; the path start is found
 * afterwards by backtracking eqs. 17/18, recomputing the few chunks of the strips the path runs
 * through from checkpoints kept during the pass (the strips' last rows and, every
 * KAMDTW_STRIP_CHUNK steps, the registers). That needs O(m * n) workspace, about 0.8 m * n bytes
 * (kamdtw_strips_workspace_size), reused joint after joint.
 *
 * Pruning (PrunedDTW-style, exact): given an upper bound B of a joint's cost (the least d of the last
 * row), a strip skips the steps where no cell can be B or less. Every |a - b| is >= 0, so d never
 * decreases along a path (rounding keeps order): once the strip's last two steps (a path crosses
 * one of them: a step advances one anti-diagonal, a diagonal step two) and the row above from the
 * next column on all exceed B, nothing right of them can come back under B until the row above
 * does, and the pass resumes there from +inf. By induction over the cells, every cell whose d is
 * <= B keeps its value and its predecessor (those it does not take hold more than d, still more
 * after skipping) and every other one stays above B: the last row's minimum, its first column and
 * the path back (which runs through cells <= B only) are those of the whole matrix, bit for bit. */
#ifndef KAMDTW_STRIPS_H
#define KAMDTW_STRIPS_H

#include "kamdtw/prefix.h"

#include <stddef.h>
#include "kamdtw/matching.h"

#define KAMDTW_STRIP_CHUNK 32     /* steps between checkpoints */
#define KAMDTW_STRIP_PAD 80       /* doubles of padding on each side of a row (> 64 rows + 8 steps) */

typedef enum { KAMDTW_STRIPS_NONE = 0, KAMDTW_STRIPS_AVX2 = 1, KAMDTW_STRIPS_AVX512 = 2 } KamdtwStripsIsa;

/* 1 when this CPU and OS run that instruction set's strips (AVX-512F/DQ, or AVX2; checked once). */
int kamdtw_strips_supported(KamdtwStripsIsa isa);

/* The faster instruction set this CPU runs, or KAMDTW_STRIPS_NONE. */
KamdtwStripsIsa kamdtw_strips_best(void);

/* For tests of what happens on other CPUs: instruction sets (bit 1 << isa) to report as missing
 * from now on; 0 reports the CPU as it is. Not for use while detectors run in other threads. */
void kamdtw_strips_hide(unsigned isas);

/* The reference of one joint as the strips read it: in eight phases (sample j in phase j % 8), each
 * reversed, within a buffer of kamdtw_strips_reference_size(capacity) doubles, so that one vector
 * load gives b[x], b[x - 8], ... b[x - 56]. Sample j (< capacity) is stored with
 * kamdtw_strips_reference_put; the buffer starts zeroed. */
size_t kamdtw_strips_reference_size(int capacity);
void kamdtw_strips_reference_put(double *stored, int capacity, int j, double value);

/* Bytes of workspace for a window of m and references of up to n samples (any number of joints,
 * either instruction set). */
size_t kamdtw_strips_workspace_size(int m, int n);

/* mDTW of window a[k] (m >= 2 samples) against reference b[k] (n >= 2 samples; stored[k] the same
 * samples stored as above, with `capacity`) for joints k < count (<= KAMDTW_LANES of matching.h).
 * bounds: NULL, or for each joint an upper bound of its cost (kamdtw_mdtw_line_bound, or +inf for
 * none) by which to prune; a bound below the cost is the caller's error (the results are then
 * undefined). workspace: kamdtw_strips_workspace_size(m, n or more) bytes, zeroed once before first
 * use. Call only when kamdtw_strips_supported(isa). Returns the cells of the joints' matrices it
 * computed: count * m * n less those pruned. */
size_t kamdtw_mdtw_strips(KamdtwStripsIsa isa, const double *const *a, int m, const double *const *b,
                          const double *const *stored, int capacity, int n, int count, const double *bounds,
                          void *workspace, KamdtwMatch *match);

/* For tests and benchmarks: 0 makes kamdtw_mdtw_strips ignore its bounds from now on (the unpruned
 * pass), 1 (the default) prunes. Not for use while detectors run in other threads. */
void kamdtw_strips_prune(int enabled);

/* Classical DTW cost (kamdtw_dtw, bit for bit) of a (m >= 2) against b (n >= 1), in the same
 * workspace (sized for n or more). */
double kamdtw_dtw_strips(KamdtwStripsIsa isa, const double *a, int m, const double *b, int n, void *workspace);

#endif
