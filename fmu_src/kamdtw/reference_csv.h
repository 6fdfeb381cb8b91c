/* reference_csv.h: the reference file, one row per sample (plain C99, no FMI).
 *
 *   # comment lines start with '#' (allowed before the header and between rows)
 *   q1,q2,...,qN,deviation1,...,deviationN
 *   0.10,-0.52,...,0.0,1.25,...
 *
 * N is the detector's nJoints; the header must name exactly these 2N columns in this order. Values
 * are finite decimal numbers (q in rad or m, deviations in the torque/current unit of the monitor).
 * Arrays are joint-major: element (row r, joint k) is at [k * stride + r].
 */
#ifndef KAMDTW_REFERENCE_CSV_H
#define KAMDTW_REFERENCE_CSV_H

#include <stddef.h>

#define KAMDTW_REFERENCE_MAX_SAMPLES 1000000

typedef struct {
    int n_joints;
    int rows;
    double *q;          /* n_joints * rows, joint-major, stride rows */
    double *deviation;  /* idem */
} KamdtwReferenceTable;

/* Reads path into table (allocating its arrays). Returns 0, or -1 with a message in err naming the
 * file, the line and the column at fault. At most max_rows samples are accepted. */
int kamdtw_reference_read(const char *path, int n_joints, int max_rows, KamdtwReferenceTable *table,
                          char *err, size_t err_size);
void kamdtw_reference_table_free(KamdtwReferenceTable *table);

/* The same for text in memory (source_size bytes; path only names it in messages). */
int kamdtw_reference_parse(const char *source, size_t source_size, const char *path, int n_joints, int max_rows,
                           KamdtwReferenceTable *table, char *err, size_t err_size);

/* Writes rows samples (joint-major arrays of the given stride); returns 0, or -1 with err. */
int kamdtw_reference_write(const char *path, int n_joints, int rows, const double *q,
                           const double *deviation, size_t stride, char *err, size_t err_size);

#endif
