/* reference_csv.h: the reference file, one row per sample (plain C99, no FMI).
 *
 *   # kamdtw reference: 1200 samples, 6 joints
 *   q1,q2,q3,q4,q5,q6,deviation1,deviation2,deviation3,deviation4,deviation5,deviation6
 *   0.10,-0.52,0.0,1.25e-3,...
 *
 * The format, which this parser and harness/reference.py (read_reference) both follow, refusing
 * the same files with the same messages:
 * - Bytes, read as they are (no encoding, no byte order mark); a NUL byte anywhere is refused.
 * - Lines end with LF or CRLF; the last one may end without. A CR that is not directly before an LF
 *   (CR-only line ends, or a stray CR) is refused, naming the line.
 * - Lines that are empty or hold only spaces and tabs, and comment lines, whose first character
 *   other than a space or tab is '#', are skipped anywhere in the file.
 * - The first other line is the header: exactly the 2N names q1..qN,deviation1..deviationN, in this
 *   order, N the detector's nJoints, separated by commas, optionally followed by the 2N names
 *   qd1..qdN,qdd1..qddN (the joint velocities and accelerations at each sample, where they are known:
 *   force.mode payload takes them for the reference's levers instead of estimating them from q).
 *   Every later line is one sample: as many values as the header has names, separated by commas. Spaces and tabs around a name or a value do not count; nothing else may
 *   stand there (no trailing comma, no comment after the values).
 * - A value is a decimal number: [+-]digits[.digits][(e|E)[+-]digits], with a digit before or after
 *   the point ("1", "-0.5", ".5", "2.", "1e-3"). Not: hex floats, digit separators ("1_0", "1,5"),
 *   inf/infinity/nan, or a number beyond the range of a double ("1e999"), which are not finite.
 *   The value is the double nearest to the decimal number (ties to even), whatever the C locale.
 * - At most KAMDTW_REFERENCE_MAX_SAMPLES samples; a file with a header and no sample holds none.
 * q is in rad (revolute) or m (prismatic), qd and qdd in rad/s, rad/s^2 (or m/s, m/s^2), deviations
 * in the torque or current unit of the monitor.
 * Written files (kamdtw_reference_write) have this header comment, the header, and values with
 * 17 significant digits, which read back to exactly the values written.
 *
 * Arrays are joint-major: element (row r, joint k) is at [k * stride + r].
 */
#ifndef KAMDTW_REFERENCE_CSV_H
#define KAMDTW_REFERENCE_CSV_H

#include "kamdtw/prefix.h"

#include <stddef.h>

#define KAMDTW_REFERENCE_MAX_SAMPLES 1000000

typedef struct {
    int n_joints;
    int rows;
    double *q;          /* n_joints * rows, joint-major, stride rows */
    double *deviation;  /* idem */
    double *qd, *qdd;   /* idem, where the file has them; else NULL */
} KamdtwReferenceTable;

/* Reads path into table (allocating its arrays). Returns 0, or -1 with a message in err naming the
 * file, the line and the column at fault. At most max_rows samples are accepted. */
int kamdtw_reference_read(const char *path, int n_joints, int max_rows, KamdtwReferenceTable *table,
                          char *err, size_t err_size);
void kamdtw_reference_table_free(KamdtwReferenceTable *table);

/* The same for text in memory (source_size bytes; path only names it in messages). */
int kamdtw_reference_parse(const char *source, size_t source_size, const char *path, int n_joints, int max_rows,
                           KamdtwReferenceTable *table, char *err, size_t err_size);

/* Writes rows samples (joint-major arrays of the given stride), with the columns qd, qdd where both
 * are given (not NULL); returns 0, or -1 with err. */
int kamdtw_reference_write(const char *path, int n_joints, int rows, const double *q, const double *deviation,
                           const double *qd, const double *qdd, size_t stride, char *err, size_t err_size);

#endif
