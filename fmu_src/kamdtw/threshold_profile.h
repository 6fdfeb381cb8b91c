/* threshold_profile.h: a threshold profile along the reference (plain C99, no FMI).
 *
 *   # kamdtw threshold profile: 3 bins, 6 joints, force channel
 *   from_index,threshold_J1,threshold_J2,threshold_J3,threshold_J4,threshold_J5,threshold_J6,threshold_F
 *   0,0.8,1.2,0.5,0,2.5,0,40
 *   50,...
 *
 * Each row's thresholds hold where a joint's matched section ends (matchEnd, a reference sample
 * index) at or after its from_index and before the next row's; the last row's to the end of the
 * reference. The matched section tells the task phase, so a joint's threshold can follow it.
 *
 * The format, which this parser and harness/detect/profile.py (read_profile) both follow, refusing
 * the same files with the same messages:
 * - Bytes, lines, blank and comment lines ('#'), spaces and tabs around fields: as the reference
 *   file (reference_csv.h); a NUL byte or a CR not followed by LF is refused.
 * - The header: from_index,threshold_J1..threshold_JN for N = nJoints, optionally followed by
 *   threshold_F (the task force's channel, lever.mode 2).
 * - Every later line is one row of as many values. A value is a decimal number as in the
 *   reference file, finite and >= 0 (-0 is 0). from_index is a whole number 0..1000000; the first
 *   row's is 0, each next row's larger than the one before.
 * - At least one row, at most KAMDTW_PROFILE_MAX_ROWS.
 * A threshold of 0 turns the channel's alarm off where that row holds.
 */
#ifndef KAMDTW_THRESHOLD_PROFILE_H
#define KAMDTW_THRESHOLD_PROFILE_H

#include "kamdtw/prefix.h"

#include <stddef.h>

#define KAMDTW_PROFILE_MAX_ROWS 1000000

typedef struct {
    int n_joints;
    int rows;
    int has_force;        /* the file has the threshold_F column */
    int *from_index;      /* rows, increasing, from_index[0] == 0 */
    double *joint;        /* rows * n_joints, row-major: row r, joint k at [r * n_joints + k] */
    double *force;        /* rows, or NULL without threshold_F */
} KamdtwThresholdProfile;

/* Reads path into profile (allocating its arrays). Returns 0, or -1 with a message in err naming
 * the file, the line and the column at fault. */
int kamdtw_profile_read(const char *path, int n_joints, KamdtwThresholdProfile *profile, char *err, size_t err_size);

/* The same for text in memory (source_size bytes; path only names it in messages). */
int kamdtw_profile_parse(const char *source, size_t source_size, const char *path, int n_joints,
                         KamdtwThresholdProfile *profile, char *err, size_t err_size);

void kamdtw_profile_free(KamdtwThresholdProfile *profile);

/* The row that holds at reference index end: the last whose from_index <= end (row 0 for end < 0). */
int kamdtw_profile_row(const KamdtwThresholdProfile *profile, int end);

#endif
