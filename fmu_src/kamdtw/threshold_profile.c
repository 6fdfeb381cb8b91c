/* threshold_profile.c: see threshold_profile.h. */
#include "kamdtw/threshold_profile.h"

#include "common/decimal.h"
#include "common/text_file.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* A profile within the row limit is far smaller than this. */
#define MAX_FILE_BYTES ((size_t)1 << 28)
#define WHAT "threshold profile file"

static void column_name(int col, int n_joints, char *name, size_t size)
{
    if (col == 0)
        snprintf(name, size, "from_index");
    else if (col <= n_joints)
        snprintf(name, size, "threshold_J%d", col);
    else
        snprintf(name, size, "threshold_F");
}

/* Splits line in place at its commas into at most max fields; returns the field count (which may
 * exceed max: only the first max are stored). */
static int split(char *line, char **fields, int max)
{
    int count = 0;
    char *at = line;
    for (;;) {
        char *comma = strchr(at, ',');
        if (comma != NULL)
            *comma = '\0';
        if (count < max)
            fields[count] = text_trim(at);
        count++;
        if (comma == NULL)
            return count;
        at = comma + 1;
    }
}

/* The column count of a header for n_joints joints (n + 1, or n + 2 with threshold_F), else 0. */
static int header_columns(char **fields, int count, int n_joints)
{
    char name[32];
    int col;
    if (count != n_joints + 1 && count != n_joints + 2)
        return 0;
    for (col = 0; col < count; col++) {
        column_name(col, n_joints, name, sizeof name);
        if (strcmp(fields[col], name) != 0)
            return 0;
    }
    return count;
}

int kamdtw_profile_parse(const char *source, size_t source_size, const char *path, int n_joints,
                         KamdtwThresholdProfile *profile, char *err, size_t err_size)
{
    char *text = NULL, *cursor, *line, name[32], shown[TEXT_FILE_SHOWN_SIZE], **fields = NULL;
    long line_no = 0, capacity = 1;
    size_t i;
    int ncol = 0, rows = 0, lone_cr, max_fields = n_joints + 2;

    path = text_file_shown(path, shown);
    memset(profile, 0, sizeof *profile);
    profile->n_joints = n_joints;
    if (n_joints < 1 || n_joints > 64) {
        snprintf(err, err_size, WHAT " '%s': %d joints: out of range", path, n_joints);
        return -1;
    }
    if (text_refuse_nul(source, source_size, WHAT, path, err, err_size) != 0)
        return -1;
    text = (char *)malloc(source_size + 1);       /* parsed in place: a private, terminated copy */
    fields = (char **)malloc(sizeof *fields * (size_t)max_fields);
    for (i = 0; text != NULL && i < source_size; i++)
        capacity += source[i] == '\n';
    if (capacity > KAMDTW_PROFILE_MAX_ROWS)
        capacity = KAMDTW_PROFILE_MAX_ROWS;
    if (text != NULL) {
        profile->from_index = (int *)malloc(sizeof(int) * (size_t)capacity);
        profile->joint = (double *)malloc(sizeof(double) * (size_t)n_joints * (size_t)capacity);
        profile->force = (double *)malloc(sizeof(double) * (size_t)capacity);
    }
    if (text == NULL || fields == NULL || profile->from_index == NULL || profile->joint == NULL ||
        profile->force == NULL) {
        snprintf(err, err_size, "out of memory reading " WHAT " '%s'", path);
        goto fail;
    }
    memcpy(text, source, source_size);
    text[source_size] = '\0';
    cursor = text;
    while ((line = text_next_line(&cursor, &lone_cr)) != NULL) {
        int count, col;
        line_no++;
        if (lone_cr) {
            snprintf(err, err_size, WHAT " '%s' line %ld: a carriage return not followed by a line feed "
                     "(lines end with LF or CRLF)", path, line_no);
            goto fail;
        }
        if (text_is_skipped(line))
            continue;
        count = split(line, fields, max_fields);
        if (ncol == 0) {
            ncol = header_columns(fields, count, n_joints);
            if (ncol == 0) {
                snprintf(err, err_size, WHAT " '%s' line %ld: the header must be from_index,threshold_J1.."
                         "threshold_J%d[,threshold_F] for nJoints = %d", path, line_no, n_joints, n_joints);
                goto fail;
            }
            profile->has_force = ncol == n_joints + 2;
            continue;
        }
        if (rows >= KAMDTW_PROFILE_MAX_ROWS) {
            snprintf(err, err_size, WHAT " '%s' line %ld: more than %d rows (the limit)", path, line_no,
                     KAMDTW_PROFILE_MAX_ROWS);
            goto fail;
        }
        if (count != ncol) {
            snprintf(err, err_size, WHAT " '%s' line %ld: %d value%s, expected %d", path, line_no, count,
                     count == 1 ? "" : "s", ncol);
            goto fail;
        }
        for (col = 0; col < ncol; col++) {
            double value;
            DecimalStatus status = decimal_parse(fields[col], &value);   /* strtod would follow the locale */
            column_name(col, n_joints, name, sizeof name);
            if (status != DECIMAL_OK) {
                snprintf(err, err_size, WHAT " '%s' line %ld, column %d (%s): '%.40s' is not %s", path, line_no,
                         col + 1, name, fields[col], status == DECIMAL_NOT_FINITE ? "finite" : "a number");
                goto fail;
            }
            if (value < 0.0) {
                snprintf(err, err_size, WHAT " '%s' line %ld, column %d (%s): %.40s is negative (thresholds and "
                         "indices are >= 0)", path, line_no, col + 1, name, fields[col]);
                goto fail;
            }
            if (col == 0) {
                if (value != floor(value) || value > KAMDTW_PROFILE_MAX_ROWS) {
                    snprintf(err, err_size, WHAT " '%s' line %ld, column 1 (from_index): '%.40s' is not a whole "
                             "reference index 0..%d", path, line_no, fields[col], KAMDTW_PROFILE_MAX_ROWS);
                    goto fail;
                }
                if (rows == 0 && value != 0.0) {
                    snprintf(err, err_size, WHAT " '%s' line %ld, column 1 (from_index): the first row must start "
                             "at index 0, not %.40s", path, line_no, fields[col]);
                    goto fail;
                }
                if (rows > 0 && (int)value <= profile->from_index[rows - 1]) {
                    snprintf(err, err_size, WHAT " '%s' line %ld, column 1 (from_index): %.40s does not follow %d "
                             "(from_index must increase)", path, line_no, fields[col], profile->from_index[rows - 1]);
                    goto fail;
                }
                profile->from_index[rows] = (int)value;
            } else if (col <= n_joints) {
                profile->joint[(size_t)rows * (size_t)n_joints + (size_t)(col - 1)] = value;
            } else {
                profile->force[rows] = value;
            }
        }
        rows++;
    }
    if (ncol == 0) {
        snprintf(err, err_size, WHAT " '%s' is empty: no header line from_index,threshold_J1..threshold_J%d", path,
                 n_joints);
        goto fail;
    }
    if (rows == 0) {
        snprintf(err, err_size, WHAT " '%s' has a header and no row: a profile needs at least one", path);
        goto fail;
    }
    if (!profile->has_force) {
        free(profile->force);
        profile->force = NULL;
    }
    profile->rows = rows;
    free(text);
    free(fields);
    return 0;
fail:
    free(text);
    free(fields);
    kamdtw_profile_free(profile);
    return -1;
}

int kamdtw_profile_read(const char *path, int n_joints, KamdtwThresholdProfile *profile, char *err, size_t err_size)
{
    char *text;
    size_t size;
    int rc;
    memset(profile, 0, sizeof *profile);
    if (path == NULL || *path == '\0') {
        snprintf(err, err_size, WHAT ": empty path");
        return -1;
    }
    text = text_file_read(path, WHAT, MAX_FILE_BYTES, &size, NULL, err, err_size);
    if (text == NULL)
        return -1;
    rc = kamdtw_profile_parse(text, size, path, n_joints, profile, err, err_size);
    free(text);
    return rc;
}

void kamdtw_profile_free(KamdtwThresholdProfile *profile)
{
    free(profile->from_index);
    free(profile->joint);
    free(profile->force);
    profile->from_index = NULL;
    profile->joint = profile->force = NULL;
    profile->rows = 0;
}

int kamdtw_profile_row(const KamdtwThresholdProfile *profile, int end)
{
    int lo = 0, hi = profile->rows - 1;     /* the answer lies in [lo, hi] */
    while (lo < hi) {
        int mid = lo + (hi - lo + 1) / 2;
        if (profile->from_index[mid] <= end)
            lo = mid;
        else
            hi = mid - 1;
    }
    return lo;
}
