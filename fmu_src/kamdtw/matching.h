/* matching.h: mDTW subsequence matching (Gordic & Jovanovic 2022, eqs. 13-18; KA-mDTW, eqs. 19-24,
 * is the same matcher on samples divided by their lever lengths) and classical DTW. Plain C99.
 *
 * a (length m >= 2) is the measurement vector, oldest sample first; b (length n >= 2) the reference.
 * Distances are absolute differences. Ties are broken the same way everywhere so that every
 * implementation finds the same path: the last-row minimum takes the smallest column; a cell's
 * predecessor is chosen in the order of eq. 16, d(i-1,j-1), then d(i,j-1), then d(i-1,j), a later
 * candidate winning only when strictly smaller.
 */
#ifndef KAMDTW_MATCHING_H
#define KAMDTW_MATCHING_H

#include "kamdtw/prefix.h"

#include <stddef.h>

typedef struct {
    double cost;  /* min over the last row of d (eqs. 17/23: the start of the path search) */
    int start;    /* 0-based reference index where the optimal path leaves the first row */
    int end;      /* 0-based reference index of the last-row minimum */
} KamdtwMatch;

/* Bytes of workspace kamdtw_mdtw needs for a reference of n samples (two rows of costs and starts). */
size_t kamdtw_mdtw_workspace_size(int n);

/* Cell (0, j) of d, eqs. 13/14: the first row starts a path anywhere, looking one sample ahead. */
double kamdtw_mdtw_first_row(const double *a, const double *b, int n, int j);

/* mDTW in O(n) memory: the path start is carried along each cell instead of backtracking a stored
 * matrix. Gives exactly the result of kamdtw_mdtw_full. */
void kamdtw_mdtw(const double *a, int m, const double *b, int n, void *workspace, KamdtwMatch *match);

/* The cost of one path of eq. 16's steps, the straight one from cell (0, j0) to (m - 1, j1)
 * (0 <= j0 <= j1 < n), summed with the operations of kamdtw_mdtw in the order it adds them: no less
 * than d at (m - 1, j1), since each cell's d adds the same |a - b| to the least of its predecessors
 * and rounding keeps order. It is therefore an upper bound of kamdtw_mdtw's cost, found in O(m + j1 - j0),
 * for the strips' pruning (strips.h). */
double kamdtw_mdtw_line_bound(const double *a, int m, const double *b, int n, int j0, int j1);

/* Lanes: KAMDTW_LANES independent problems of the same sizes at once, interleaved sample by sample
 * (a[i * KAMDTW_LANES + lane], b[j * KAMDTW_LANES + lane]), so that the inner loop runs across the
 * lanes without branches and the compiler vectorizes it. Each lane's result is exactly what
 * kamdtw_mdtw gives it (the same operations and comparisons, in the same order); the first `lanes`
 * results are written to match[]. The detector runs its joints as lanes where the strips matcher
 * (strips.h) cannot run. */
#define KAMDTW_LANES 8
size_t kamdtw_mdtw_lanes_workspace_size(int n);
void kamdtw_mdtw_lanes(const double *a, int m, const double *b, int n, int lanes, void *workspace,
                       KamdtwMatch *match);

/* The paper's procedure literally: the whole m x n matrix d (row-major, caller's m*n doubles),
 * then the path search of eqs. 17-18 from the last-row minimum back to the first row. */
void kamdtw_mdtw_full(const double *a, int m, const double *b, int n, double *d, KamdtwMatch *match);

/* Classical DTW cost from d(1,1) to d(m,n); workspace: 2*n doubles. */
double kamdtw_dtw(const double *a, int m, const double *b, int n, double *workspace);

#endif
