/* reference_csv.c: see reference_csv.h. */
#include "kamdtw/reference_csv.h"

#include "common/decimal.h"
#include "common/text_file.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* A whole file larger than this cannot hold a reference within the sample limit anyway. */
#define MAX_FILE_BYTES ((size_t)1 << 30)

/* The columns' names, in order: q1..qN, deviation1..deviationN, and in a file that has them the
 * optional qd1..qdN, qdd1..qddN. */
static const char *const COLUMN_KIND[4] = {"q", "deviation", "qd", "qdd"};

static void column_name(int col, int n_joints, char *name, size_t size)
{
    snprintf(name, size, "%s%d", COLUMN_KIND[col / n_joints], col % n_joints + 1);
}

/* Whether fields[0..count) are the names of the first count columns of a reference of n joints. */
static int names_match(char **fields, int count, int n)
{
    char name[32];
    int col;
    for (col = 0; col < count; col++) {
        column_name(col, n, name, sizeof name);
        if (strcmp(fields[col], name) != 0)
            return 0;
    }
    return 1;
}

/* n if fields[0..count) are the header of a reference of n joints (2n columns, or 4n with qd and
 * qdd), else 0. */
static int header_joints(char **fields, int count)
{
    if (count >= 2 && count % 2 == 0 && names_match(fields, count, count / 2))
        return count / 2;
    if (count >= 4 && count % 4 == 0 && names_match(fields, count, count / 4))
        return count / 4;
    return 0;
}

/* Checks the header line (split in place) against q1..qN,deviation1..deviationN[,qd1..qdN,qdd1..qddN].
 * The number of columns (2N, or 4N with qd and qdd), or -1 with a message that says what was expected
 * for nJoints = N and what the file holds instead. */
static int check_header(char *line, int n_joints, const char *path, long line_no, char *err, size_t err_size)
{
    char name[32], **fields, *at;
    int count = 1, col, other, ncol = 4 * n_joints;
    for (at = line; *at != '\0'; at++)
        count += *at == ',';
    fields = (char **)malloc(sizeof *fields * (size_t)count);
    if (fields == NULL) {
        snprintf(err, err_size, "out of memory for reference file '%s'", path);
        return -1;
    }
    for (col = 0, at = line; col < count; col++) {
        char *comma = strchr(at, ',');
        if (comma != NULL)
            *comma = '\0';
        fields[col] = text_trim(at);
        at = comma != NULL ? comma + 1 : at;
    }
    other = header_joints(fields, count);
    for (col = 0; col < count && col < ncol; col++) {
        column_name(col, n_joints, name, sizeof name);
        if (strcmp(fields[col], name) != 0)
            break;
    }
    if (other == n_joints) {
        free(fields);
        return count;
    }
    if (other > 0) {
        snprintf(err, err_size, "reference file '%s' line %ld: the header is that of a reference of %d joint%s "
                 "(q1..q%d,deviation1..deviation%d), but nJoints = %d", path, line_no, other, other == 1 ? "" : "s",
                 other, other, n_joints);
    } else if (col < count && col < ncol) {
        double value;
        char optional[64] = "";
        if (col >= 2 * n_joints)
            snprintf(optional, sizeof optional, ", optionally followed by qd1..qd%d,qdd1..qdd%d", n_joints, n_joints);
        snprintf(err, err_size, "reference file '%s' line %ld, column %d: header expected '%s', found '%.40s' "
                 "(for nJoints = %d the header is q1..q%d,deviation1..deviation%d%s%s)", path, line_no, col + 1, name,
                 fields[col], n_joints, n_joints, n_joints, optional,
                 decimal_parse(fields[col], &value) == DECIMAL_OK ? "; is the header line missing?" : "");
    } else if (count < 2 * n_joints) {
        snprintf(err, err_size, "reference file '%s' line %ld: header has %d column%s, expected %d for nJoints = %d "
                 "(q1..q%d,deviation1..deviation%d)", path, line_no, count, count == 1 ? "" : "s", 2 * n_joints,
                 n_joints, n_joints, n_joints);
    } else if (count < ncol) {
        snprintf(err, err_size, "reference file '%s' line %ld: header has %d columns, expected %d for nJoints = %d "
                 "(q1..q%d,deviation1..deviation%d), or %d with qd1..qd%d,qdd1..qdd%d after them", path, line_no,
                 count, 2 * n_joints, n_joints, n_joints, n_joints, ncol, n_joints, n_joints);
    } else {
        snprintf(err, err_size, "reference file '%s' line %ld: header has %d columns, more than the %d for nJoints = "
                 "%d (q1..q%d,deviation1..deviation%d,qd1..qd%d,qdd1..qdd%d)", path, line_no, count, ncol, n_joints,
                 n_joints, n_joints, n_joints, n_joints);
    }
    free(fields);
    return -1;
}

int kamdtw_reference_parse(const char *source, size_t source_size, const char *path, int n_joints, int max_rows,
                           KamdtwReferenceTable *table, char *err, size_t err_size)
{
    char *text, *cursor, *line, name[32], shown[TEXT_FILE_SHOWN_SIZE];
    long size = (long)source_size, line_no = 0, capacity = 0, i;
    int ncol = 2 * n_joints, rows = 0, header_seen = 0, lone_cr;

    path = text_file_shown(path, shown);          /* a very long path must leave room for the reason */

    memset(table, 0, sizeof *table);
    table->n_joints = n_joints;
    if (n_joints < 1 || n_joints > 64 || max_rows < 0) {
        snprintf(err, err_size, "reference file '%s': %d joints, at most %d rows: out of range", path, n_joints, max_rows);
        return -1;
    }
    if (text_refuse_nul(source, source_size, "reference file", path, err, err_size) != 0)
        return -1;
    text = (char *)malloc(source_size + 1);      /* parsed in place: a private, terminated copy */
    if (text == NULL) {
        snprintf(err, err_size, "out of memory reading reference file '%s'", path);
        return -1;
    }
    memcpy(text, source, source_size);
    text[source_size] = '\0';
    for (i = 0; i < size; i++)
        if (text[i] == '\n')
            capacity++;
    capacity++;                                   /* last line without a newline */
    if (capacity > max_rows + 1)
        capacity = max_rows + 1;
    table->q = (double *)malloc(sizeof(double) * (size_t)n_joints * (size_t)capacity);
    table->deviation = (double *)malloc(sizeof(double) * (size_t)n_joints * (size_t)capacity);
    if (table->q == NULL || table->deviation == NULL) {
        snprintf(err, err_size, "out of memory for reference file '%s'", path);
        goto fail;
    }
    cursor = text;
    while ((line = text_next_line(&cursor, &lone_cr)) != NULL) {
        char *field, *rest;
        int col = 0, count = 1;
        line_no++;
        if (lone_cr) {
            snprintf(err, err_size, "reference file '%s' line %ld: a carriage return not followed by a line feed "
                     "(lines end with LF or CRLF)", path, line_no);
            goto fail;
        }
        if (text_is_skipped(line))
            continue;
        if (!header_seen) {
            ncol = check_header(line, n_joints, path, line_no, err, err_size);
            if (ncol < 0)
                goto fail;
            if (ncol == 4 * n_joints) {           /* the optional qd, qdd */
                table->qd = (double *)malloc(sizeof(double) * (size_t)n_joints * (size_t)capacity);
                table->qdd = (double *)malloc(sizeof(double) * (size_t)n_joints * (size_t)capacity);
                if (table->qd == NULL || table->qdd == NULL) {
                    snprintf(err, err_size, "out of memory for reference file '%s'", path);
                    goto fail;
                }
            }
            header_seen = 1;
            continue;
        }
        if (rows >= max_rows) {
            snprintf(err, err_size, "reference file '%s' line %ld: more than %d samples (the limit)",
                     path, line_no, max_rows);
            goto fail;
        }
        for (rest = line; *rest != '\0'; rest++)
            count += *rest == ',';
        if (count != ncol) {
            snprintf(err, err_size, "reference file '%s' line %ld: %d value%s, expected %d", path, line_no, count,
                     count == 1 ? "" : "s", ncol);
            goto fail;
        }
        for (rest = line; rest != NULL; col++) {
            char *comma = strchr(rest, ',');
            DecimalStatus status;
            double value;
            if (comma)
                *comma = '\0';
            field = text_trim(rest);
            rest = comma ? comma + 1 : NULL;
            column_name(col, n_joints, name, sizeof name);
            status = decimal_parse(field, &value);   /* strtod would follow the host's locale */
            if (status != DECIMAL_OK) {
                snprintf(err, err_size, "reference file '%s' line %ld, column %d (%s): '%.40s' is not %s", path,
                         line_no, col + 1, name, field, status == DECIMAL_NOT_FINITE ? "finite" : "a number");
                goto fail;
            }
            {
                double *columns[4] = {table->q, table->deviation, table->qd, table->qdd};
                columns[col / n_joints][(size_t)(col % n_joints) * (size_t)capacity + (size_t)rows] = value;
            }
        }
        rows++;
    }
    if (!header_seen) {
        snprintf(err, err_size, "reference file '%s' is empty: no header line q1..q%d,deviation1..deviation%d",
                 path, n_joints, n_joints);
        goto fail;
    }
    /* Close the gaps between joints so the stride equals the row count. */
    for (i = 1; i < n_joints; i++) {
        memmove(table->q + i * rows, table->q + i * capacity, sizeof(double) * (size_t)rows);
        memmove(table->deviation + i * rows, table->deviation + i * capacity, sizeof(double) * (size_t)rows);
        if (table->qd != NULL) {
            memmove(table->qd + i * rows, table->qd + i * capacity, sizeof(double) * (size_t)rows);
            memmove(table->qdd + i * rows, table->qdd + i * capacity, sizeof(double) * (size_t)rows);
        }
    }
    table->rows = rows;
    free(text);
    return 0;
fail:
    free(text);
    kamdtw_reference_table_free(table);
    return -1;
}

int kamdtw_reference_read(const char *path, int n_joints, int max_rows, KamdtwReferenceTable *table,
                          char *err, size_t err_size)
{
    char *text;
    size_t size;
    int rc;
    memset(table, 0, sizeof *table);
    table->n_joints = n_joints;
    if (path == NULL || *path == '\0') {
        snprintf(err, err_size, "reference file: empty path");
        return -1;
    }
    text = text_file_read(path, "reference file", MAX_FILE_BYTES, &size, NULL, err, err_size);
    if (text == NULL)
        return -1;
    rc = kamdtw_reference_parse(text, size, path, n_joints, max_rows, table, err, err_size);
    free(text);
    return rc;
}

void kamdtw_reference_table_free(KamdtwReferenceTable *table)
{
    free(table->q);
    free(table->deviation);
    free(table->qd);
    free(table->qdd);
    table->q = table->deviation = table->qd = table->qdd = NULL;
    table->rows = 0;
}

typedef struct {
    int n_joints, rows;
    const double *columns[4];     /* q, deviation, qd, qdd (the last two NULL: not written) */
    size_t stride;
    const char *path;
} ReferenceText;

static int write_reference_text(FILE *f, void *context, char *err, size_t err_size)
{
    const ReferenceText *t = (const ReferenceText *)context;
    char shown[TEXT_FILE_SHOWN_SIZE];
    int r, k, n_joints = t->n_joints, ncol = (t->columns[2] != NULL ? 4 : 2) * n_joints;
    char name[32];
    fprintf(f, "# kamdtw reference: %d samples, %d joints\n", t->rows, n_joints);
    for (k = 0; k < ncol; k++) {
        column_name(k, n_joints, name, sizeof name);
        fprintf(f, "%s%s", k ? "," : "", name);
    }
    fputc('\n', f);
    for (r = 0; r < t->rows; r++) {
        char line[4 * 64 * (DECIMAL_FORMAT_SIZE + 1) + 2];
        size_t at = 0;
        for (k = 0; k < ncol; k++) {   /* printf's %.17g, which reads back exactly, with a '.' */
            const double *column = t->columns[k / n_joints] + (size_t)(k % n_joints) * t->stride;
            if (k > 0)
                line[at++] = ',';
            at += (size_t)decimal_format(column[r], 17, line + at, DECIMAL_FORMAT_SIZE);
        }
        line[at++] = '\n';
        fwrite(line, 1, at, f);
    }
    if (ferror(f)) {
        snprintf(err, err_size, "error writing reference file '%s'", text_file_shown(t->path, shown));
        return -1;
    }
    return 0;
}

int kamdtw_reference_write(const char *path, int n_joints, int rows, const double *q, const double *deviation,
                           const double *qd, const double *qdd, size_t stride, char *err, size_t err_size)
{
    char shown[TEXT_FILE_SHOWN_SIZE];
    ReferenceText text;
    if (n_joints < 1 || n_joints > 64) {
        snprintf(err, err_size, "reference file '%s': %d joints: out of range", text_file_shown(path, shown), n_joints);
        return -1;
    }
    text.n_joints = n_joints;
    text.rows = rows;
    text.columns[0] = q;
    text.columns[1] = deviation;
    text.columns[2] = qd != NULL && qdd != NULL ? qd : NULL;
    text.columns[3] = qd != NULL && qdd != NULL ? qdd : NULL;
    text.stride = stride;
    text.path = path;
    /* whole or not at all: a failed or interrupted write leaves the previous reference as it was */
    return text_file_replace(path, "reference file", write_reference_text, &text, err, err_size);
}
