/* fmu_start_values.c: the packaged start values (see fmu_internal.h).
 * A packaged FMU (kamdtw package) carries start values of its own in resources/startValues.txt,
 * one "name = value" per line ('#' starts a comment), the same values as the start attributes of
 * its modelDescription.xml. They are applied at instantiation, so an FMU behaves as its XML says
 * whether or not the master sets start values itself. */
#include "fmi2/fmu_internal.h"

#include "common/decimal.h"

#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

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

static char *trim_both(char *s)
{
    char *end;
    while (*s == ' ' || *s == '\t')
        s++;
    end = s + strlen(s);
    while (end > s && (end[-1] == ' ' || end[-1] == '\t' || end[-1] == '\r' || end[-1] == '\n'))
        *--end = '\0';
    return s;
}

int fmu_apply_start_values(FmuInstance *fmu)
{
    char path[4096], line[4096];
    FILE *f;
    int line_no = 0;
    if (fmu->resource_dir == NULL || strlen(fmu->resource_dir) + 20 >= sizeof path)
        return 0;
    sprintf(path, "%s/startValues.txt", fmu->resource_dir);
    f = fopen(path, "r");
    if (f == NULL)
        return 0;                                /* not packaged: the table's start values hold */
    while (fgets(line, sizeof line, f) != NULL) {
        char *name, *value, *eq;
        const FmuVariable *v;
        line_no++;
        name = trim_both(line);
        if (*name == '\0' || *name == '#')
            continue;
        eq = strchr(name, '=');
        if (eq == NULL)
            goto bad;
        *eq = '\0';
        name = trim_both(name);
        value = trim_both(eq + 1);
        v = find_by_name(fmu->model, name);
        if (v == NULL || (v->causality != FMU_PARAMETER && v->causality != FMU_INPUT)) {
            fmu_log(fmu, fmi2Error, NULL, "%s line %d: %s is not a parameter or input of %s", path, line_no, name,
                    fmu->model->model_identifier);
            fclose(f);
            return -1;
        }
        if (v->type == FMU_REAL) {
            double x;                            /* inf and nan as Python writes them are values too */
            if (decimal_parse(value, &x) == DECIMAL_NOT_A_NUMBER)
                goto bad;
            if (!fmu_in_range(fmu, v, x, path)) {
                fclose(f);
                return -1;
            }
            *(double *)fmu_slot(fmu, v) = x;
        } else if (v->type == FMU_INTEGER) {
            int x;
            if (!parse_int(value, &x))
                goto bad;
            if (!fmu_in_range(fmu, v, (double)x, path)) {
                fclose(f);
                return -1;
            }
            *(int *)fmu_slot(fmu, v) = x;
        } else if (v->type == FMU_BOOLEAN) {
            if (strcmp(value, "true") != 0 && strcmp(value, "false") != 0)
                goto bad;
            *(int *)fmu_slot(fmu, v) = value[0] == 't';
        } else {
            char **dst = (char **)fmu_slot(fmu, v), *copy = (char *)malloc(strlen(value) + 1);
            if (copy == NULL)
                goto bad;
            strcpy(copy, value);
            free(*dst);
            *dst = copy;
        }
        continue;
bad:
        fmu_log(fmu, fmi2Error, NULL, "%s line %d: expected 'name = value' with a value of the variable's type",
                path, line_no);
        fclose(f);
        return -1;
    }
    fclose(f);
    return 0;
}
