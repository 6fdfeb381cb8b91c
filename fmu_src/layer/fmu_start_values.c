/* fmu_start_values.c: the packaged start values (see fmu_internal.h).
 * A packaged FMU (kamdtw package) carries start values of its own in resources/startValues.txt,
 * one "name = value" per line, the same values as the start attributes of its modelDescription.xml.
 * Its lines follow the project's text files (common/text_file.h): LF or CRLF line ends, blank lines
 * and '#' comment lines skipped, a NUL byte refused. They are applied at instantiation, so an FMU
 * behaves as its XML says whether or not the master sets start values itself. */
#include "layer/fmu_internal.h"

#include "common/decimal.h"
#include "common/text_file.h"

#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* A file of start values is a few kilobytes; far more is not one. */
#define START_VALUES_MAX_BYTES ((size_t)16 << 20)

static const FmuVariable *find_by_name(const FmuModel *model, const char *name)
{
    size_t i;
    for (i = 0; i < model->n_variables; i++)
        if (strcmp(model->variables[i].name, name) == 0)
            return &model->variables[i];
    return NULL;
}

/* An Integer's text: [+-]digits within the range of an int (strtol would take more than the
 * decimal digits in some locales, and a long beyond INT_MAX would wrap). */
static int parse_int(const char *text, int *value)
{
    const char *p = text + (*text == '+' || *text == '-');
    long long x = 0;
    if (*p == '\0')
        return 0;
    for (; *p >= '0' && *p <= '9'; p++)
        if ((x = x * 10 + (*p - '0')) > (long long)INT_MAX + 1)
            return 0;
    if (*p != '\0')
        return 0;
    x = *text == '-' ? -x : x;
    if (x > INT_MAX || x < INT_MIN)
        return 0;
    *value = (int)x;
    return 1;
}

/* Applies one "name = value" line (not blank, not a comment); 0, or -1 after logging why. */
static int apply_line(FmuInstance *fmu, const char *path, long line_no, char *line)
{
    char *eq = strchr(line, '='), *name, *value;
    const FmuVariable *v;
    if (eq == NULL)
        goto bad;
    *eq = '\0';
    name = text_trim(line);
    value = text_trim(eq + 1);
    v = find_by_name(fmu->model, name);
    if (v == NULL || (v->causality != FMU_PARAMETER && v->causality != FMU_INPUT)) {
        fmu_log(fmu, FMU_ERROR, NULL, "%s line %ld: %s is not a parameter or input of %s", path, line_no, name,
                fmu->model->model_identifier);
        return -1;
    }
    if (v->type == FMU_REAL) {
        double x;                                /* inf and nan as Python writes them are values too */
        if (decimal_parse(value, &x) == DECIMAL_NOT_A_NUMBER)
            goto bad;
        if (!fmu_in_range(fmu, v, x, path))
            return -1;
        *(double *)fmu_slot(fmu, v) = x;
    } else if (v->type == FMU_INTEGER) {
        int x;
        if (!parse_int(value, &x))
            goto bad;
        if (!fmu_in_range(fmu, v, (double)x, path))
            return -1;
        *(int *)fmu_slot(fmu, v) = x;
    } else if (v->type == FMU_BOOLEAN) {
        if (strcmp(value, "true") != 0 && strcmp(value, "false") != 0)
            goto bad;
        *(int *)fmu_slot(fmu, v) = value[0] == 't';
    } else {
        char **dst = (char **)fmu_slot(fmu, v), *copy = (char *)malloc(strlen(value) + 1);
        if (copy == NULL) {
            fmu_log(fmu, FMU_ERROR, NULL, "%s line %ld: out of memory for %s", path, line_no, name);
            return -1;
        }
        strcpy(copy, value);
        free(*dst);
        *dst = copy;
    }
    return 0;
bad:
    fmu_log(fmu, FMU_ERROR, NULL, "%s line %ld: expected 'name = value' with a value of the variable's type",
            path, line_no);
    return -1;
}

int fmu_apply_start_values(FmuInstance *fmu)
{
    static const char name[] = "/startValues.txt";
    char err[1024], shown[TEXT_FILE_SHOWN_SIZE], *path, *text, *line, *cursor;
    size_t size;
    long line_no = 0;
    int missing, lone_cr, rc = 0;
    if (fmu->resource_dir == NULL)
        return 0;                                /* a plain FMU: instantiate refuses a packaged one */
    path = (char *)malloc(strlen(fmu->resource_dir) + sizeof name);
    if (path == NULL) {
        fmu_log(fmu, FMU_ERROR, NULL, "out of memory for the path of resources/startValues.txt");
        return -1;
    }
    strcpy(path, fmu->resource_dir);
    strcat(path, name);
    text = text_file_read(path, "start values file", START_VALUES_MAX_BYTES, &size, &missing, err, sizeof err);
    text_file_shown(path, shown);
    free(path);
    if (text == NULL) {
        if (missing && !fmu->packaged)
            return 0;                            /* a plain FMU: the table's start values hold */
        if (missing)
            fmu_log(fmu, FMU_ERROR, NULL, "%s is a packaged variant whose start values are in its resources "
                    "folder, but %s", fmu->model->model_identifier, err);
        else
            fmu_log(fmu, FMU_ERROR, NULL, "%s", err);
        return -1;
    }
    if (text_refuse_nul(text, size, "start values file", shown, err, sizeof err) != 0) {
        fmu_log(fmu, FMU_ERROR, NULL, "%s", err);
        free(text);
        return -1;
    }
    cursor = text;
    while (rc == 0 && (line = text_next_line(&cursor, &lone_cr)) != NULL) {
        line_no++;
        if (lone_cr) {
            fmu_log(fmu, FMU_ERROR, NULL, "%s line %ld: a carriage return not followed by a line feed (lines end "
                    "with LF or CRLF)", shown, line_no);
            rc = -1;
        } else if (!text_is_skipped(line)) {
            rc = apply_line(fmu, shown, line_no, line);
        }
    }
    free(text);
    return rc;
}
