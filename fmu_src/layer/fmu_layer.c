/* fmu_layer.c: the layer's lifecycle over one FmuModel (see fmu_layer.h), whatever the FMI version:
 * the state machine, the get/set checks and logging. Start values and FMU state: see fmu_internal.h. */
#include "layer/fmu_internal.h"

#include "common/decimal.h"

#include <ctype.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define FMU_MESSAGE_MAX 2048

static const char *status_category(FmuStatus status)
{
    switch (status) {
    case FMU_WARNING: return "logStatusWarning";
    case FMU_ERROR:
    case FMU_FATAL: return "logStatusError";
    default: return "logEvents";
    }
}

/* The log categories of modelDescription.xml's LogCategories (both FMUs'), one per kind of status:
 * a message goes to the master while its status's category is on. */
static const struct { const char *name; unsigned flag; } LOG_CATEGORIES[] = {
    {"logEvents", FMU_LOG_EVENTS}, {"logStatusWarning", FMU_LOG_WARNINGS}, {"logStatusError", FMU_LOG_ERRORS},
};
#define N_LOG_CATEGORIES (sizeof LOG_CATEGORIES / sizeof LOG_CATEGORIES[0])

static unsigned status_flag(FmuStatus status)
{
    switch (status) {
    case FMU_OK: return FMU_LOG_EVENTS;
    case FMU_WARNING:
    case FMU_DISCARD: return FMU_LOG_WARNINGS;
    default: return FMU_LOG_ERRORS;
    }
}

void fmu_log(const FmuInstance *fmu, FmuStatus status, const char *category, const char *format, ...)
{
    char message[FMU_MESSAGE_MAX];
    va_list args;

    if (fmu == NULL || fmu->logger == NULL)
        return;
    /* Each message goes out only while its status's category is on (SetDebugLogging). */
    if (!(fmu->log_categories & status_flag(status)))
        return;
    va_start(args, format);
    vsnprintf(message, sizeof message, format, args);
    va_end(args);
    /* Passed already formatted: masters differ on whether they format the message themselves. */
    fmu_emit(fmu, status, category ? category : status_category(status), message);
}

static int hex_value(int c)
{
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

/* ASCII only, whatever the locale: URI schemes and hosts ignore case (a Turkish tolower('I') is no 'i'). */
static int ascii_lower(int c)
{
    return c >= 'A' && c <= 'Z' ? c - 'A' + 'a' : c;
}

static int starts_with_ignoring_case(const char *s, const char *prefix)
{
    for (; *prefix != '\0'; s++, prefix++)
        if (ascii_lower((unsigned char)*s) != *prefix)
            return 0;
    return 1;
}

/* The length of the URI's scheme (RFC 3986: a letter, then letters, digits, '+', '-' or '.',
 * before a ':'), or 0 if it has none. */
static size_t scheme_length(const char *uri)
{
    size_t n = 0;
    if (!(ascii_lower((unsigned char)uri[0]) >= 'a' && ascii_lower((unsigned char)uri[0]) <= 'z'))
        return 0;
    while ((ascii_lower((unsigned char)uri[n]) >= 'a' && ascii_lower((unsigned char)uri[n]) <= 'z') ||
           (uri[n] >= '0' && uri[n] <= '9') || uri[n] == '+' || uri[n] == '-' || uri[n] == '.')
        n++;
    return uri[n] == ':' ? n : 0;
}

char *fmu_uri_to_path(const char *uri, const char **why)
{
    const char *p = uri;
    char *path, *out;
    size_t scheme = uri != NULL ? scheme_length(uri) : 0;

    *why = NULL;
    if (uri == NULL || *uri == '\0') {
        *why = uri == NULL ? "fmuResourceLocation is NULL" : "fmuResourceLocation is empty";
        return NULL;
    }
    if (scheme == 4 && starts_with_ignoring_case(p, "file:")) {
        p += 5;
        if (strncmp(p, "///", 3) == 0) {
            p += 2;                              /* file:///path -> /path */
        } else if (strncmp(p, "//", 2) == 0 && starts_with_ignoring_case(p + 2, "localhost/")) {
            p += 11;
        } else if (strncmp(p, "//", 2) == 0) {
            *why = "fmuResourceLocation names another host (file://host/...), not a local folder";
            return NULL;
        }                                        /* file:/path is used by some masters */
    } else if (scheme > 1) {                     /* one letter: a Windows drive, C:/dir */
        *why = "fmuResourceLocation is a URI of another scheme than file:, not a local folder";
        return NULL;
    }
    path = (char *)malloc(strlen(p) + 1);
    if (path == NULL) {
        *why = "out of memory for the path of the resources folder";
        return NULL;
    }
    for (out = path; *p; p++) {
        int hi, lo;
        if (*p == '%' && (hi = hex_value(p[1])) >= 0 && (lo = hex_value(p[2])) >= 0) {
            if (hi == 0 && lo == 0) {
                free(path);
                *why = "fmuResourceLocation holds %00, a NUL byte no path can hold";
                return NULL;
            }
            *out++ = (char)(hi * 16 + lo);
            p += 2;
        } else {
            *out++ = *p;
        }
    }
    *out = '\0';
#ifdef _WIN32
    /* /C:/dir -> C:/dir */
    if (path[0] == '/' && isalpha((unsigned char)path[1]) && path[2] == ':')
        memmove(path, path + 1, strlen(path));
#endif
    return path;
}

/* ------------------------------------------------------------------ helpers */

int fmu_check_state(FmuInstance *fmu, const char *function, unsigned allowed)
{
    static const char *names[] = {"instantiated", "initialization mode", "step complete", "terminated", "error"};
    if (fmu == NULL)
        return 0;
    if ((allowed & (1u << fmu->state)) == 0) {
        fmu_log(fmu, FMU_ERROR, NULL, "%s is not allowed in state '%s'", function, names[fmu->state]);
        return 0;
    }
    return 1;
}

const FmuVariable *fmu_find_variable(const FmuModel *model, unsigned int vr)
{
    size_t lo = 0, hi = model->n_variables;
    while (lo < hi) {
        size_t mid = lo + (hi - lo) / 2;
        if (model->variables[mid].vr == vr)
            return &model->variables[mid];
        if (model->variables[mid].vr < vr)
            lo = mid + 1;
        else
            hi = mid;
    }
    return NULL;
}

const FmuVariable *fmu_lookup(FmuInstance *fmu, unsigned int vr, FmuType type, const char *function)
{
    const FmuVariable *v = fmu_find_variable(fmu->model, vr);
    if (v == NULL) {
        fmu_log(fmu, FMU_ERROR, NULL, "%s: unknown value reference %u", function, vr);
        return NULL;
    }
    if (v->type != type) {
        fmu_log(fmu, FMU_ERROR, NULL, "%s: value reference %u (%s) is a %s, not a %s", function, vr, v->name,
                fmu_names.types[v->type], fmu_names.types[type]);
        return NULL;
    }
    return v;
}

/* Which variables may be set in which state: FMI 2.0, 4.2.4 (the CS state machine), and the same in
 * FMI 3.0's Co-Simulation without Event Mode. */
int fmu_may_set(FmuInstance *fmu, const FmuVariable *v, const char *function)
{
    char fixed[120];
    const char *why = NULL;
    snprintf(fixed, sizeof fixed, "it is a fixed parameter and the FMU is initialized (call %s to change it)",
             fmu_names.reset);
    if (v->causality == FMU_OUTPUT || v->causality == FMU_CALCULATED_PARAMETER || v->causality == FMU_LOCAL ||
        v->variability == FMU_CONSTANT) {
        why = "it is not an input or a parameter";
    } else if (fmu->state == FMU_STATE_STEP_COMPLETE && v->causality == FMU_PARAMETER &&
               v->variability != FMU_TUNABLE) {
        why = fixed;
    } else if (fmu->state == FMU_STATE_TERMINATED || fmu->state == FMU_STATE_ERROR) {
        why = "the FMU is terminated or in error";
    }
    if (why != NULL) {
        fmu_log(fmu, FMU_ERROR, NULL, "%s: cannot set %s: %s", function, v->name, why);
        return 0;
    }
    return 1;
}

void fmu_free_strings(FmuInstance *fmu)
{
    size_t i;
    for (i = 0; i < fmu->model->n_variables; i++) {
        const FmuVariable *v = &fmu->model->variables[i];
        if (v->type == FMU_STRING) {
            char **s = (char **)fmu_slot(fmu, v);
            free(*s);
            *s = NULL;
        }
    }
}

void fmu_release_model(FmuInstance *fmu)
{
    if (fmu->model->release)
        fmu->model->release(fmu);
    fmu->data = NULL;
}

/* The table's min/max hold for every value set (FMI 2.0: values outside them are invalid), and so
 * does its 'finite' (a NaN compares false with everything: a NaN threshold is never exceeded). The
 * numbers are printed with the fewest digits that read back exactly, so that a value just beyond
 * a bound does not look equal to it (Integers have no other digits than their own). */
int fmu_in_range(FmuInstance *fmu, const FmuVariable *v, double value, const char *function)
{
    char shown[DECIMAL_FORMAT_SIZE], low[DECIMAL_FORMAT_SIZE], high[DECIMAL_FORMAT_SIZE];
    if (v->finite && !isfinite(value)) {
        decimal_format(value, 0, shown, sizeof shown);
        fmu_log(fmu, FMU_ERROR, NULL, "%s: %s = %s is not finite", function, v->name, shown);
        return 0;
    }
    if ((v->has_min && !(value >= v->min)) || (v->has_max && !(value <= v->max))) {
        decimal_format(value, 0, shown, sizeof shown);
        decimal_format(v->min, 0, low, sizeof low);
        decimal_format(v->max, 0, high, sizeof high);
        if (v->has_min && v->has_max)
            fmu_log(fmu, FMU_ERROR, NULL, "%s: %s = %s is outside [%s, %s]", function, v->name, shown, low, high);
        else if (v->has_min)
            fmu_log(fmu, FMU_ERROR, NULL, "%s: %s = %s is below its minimum %s", function, v->name, shown, low);
        else
            fmu_log(fmu, FMU_ERROR, NULL, "%s: %s = %s is above its maximum %s", function, v->name, shown, high);
        return 0;
    }
    return 1;
}

int fmu_begin_access(FmuInstance *fmu, const char *function, unsigned allowed, size_t nvr, const void *vr,
                     const void *value)
{
    if (!fmu_check_state(fmu, function, allowed))
        return 0;
    if (nvr > 0 && (vr == NULL || value == NULL)) {
        fmu_log(fmu, FMU_ERROR, NULL, "%s: NULL array for %u values", function, (unsigned)nvr);
        return 0;
    }
    return 1;
}

FmuStatus fmu_set_string(FmuInstance *fmu, const FmuVariable *v, const char *value, const char *function)
{
    const char *src = value ? value : "";
    char **dst, *copy = (char *)malloc(strlen(src) + 1);
    if (copy == NULL) {
        fmu_log(fmu, FMU_ERROR, NULL, "%s: out of memory for %s", function, v->name);
        return FMU_ERROR;
    }
    strcpy(copy, src);
    dst = (char **)fmu_slot(fmu, v);
    free(*dst);
    *dst = copy;
    return FMU_OK;
}

/* ------------------------------------------------------------------ lifecycle */

/* 1 for the binary's GUID, 2 for that of a packaged variant (the same binary with its own start
 * values and resources, whose modelDescription.xml the harness gives the GUID "<binary's>+<16 hex
 * digits>"), else 0. */
static int guid_matches(const char *guid)
{
    size_t n = strlen(FMU_MODEL.guid);
    if (guid == NULL || strncmp(guid, FMU_MODEL.guid, n) != 0)
        return 0;
    if (guid[n] == '\0')
        return 1;
    return guid[n] == '+' && strspn(guid + n + 1, "0123456789abcdef") == 16 && guid[n + 17] == '\0' ? 2 : 0;
}

FmuInstance *fmu_instantiate(const FmuInstance *probe, const char *guid, char *resource_dir, const char *no_resources,
                             const char *resource_location)
{
    FmuInstance *fmu;
    int guid_kind = guid_matches(guid);
    if (guid_kind == 0) {
        fmu_log(probe, FMU_ERROR, NULL, "%s %s does not match this binary's %s, nor a packaged variant of it "
                "(%s+ and 16 hex digits): modelDescription.xml and binary from different builds", fmu_names.token,
                guid ? guid : "(null)", FMU_MODEL.guid, FMU_MODEL.guid);
        free(resource_dir);
        return NULL;
    }
    fmu = (FmuInstance *)calloc(1, sizeof *fmu);
    if (fmu == NULL) {
        free(resource_dir);
        return NULL;
    }
    fmu->model = &FMU_MODEL;
    fmu->logger = probe->logger;
    fmu->environment = probe->environment;
    /* logging off: no events, but the warnings and errors a master needs to know why a call failed */
    fmu->log_categories = probe->log_categories;
    fmu->instance_name = (char *)malloc(strlen(probe->instance_name) + 1);
    fmu->variables = calloc(1, FMU_MODEL.variables_size);
    fmu->resource_dir = resource_dir;
    fmu->no_resources = no_resources;
    if (fmu->instance_name == NULL || fmu->variables == NULL) {
        fmu_free_instance(fmu);
        return NULL;
    }
    strcpy(fmu->instance_name, probe->instance_name);
    fmu->packaged = guid_kind == 2;
    if (fmu->packaged && fmu->resource_dir == NULL) {     /* a plain FMU needs none */
        fmu_log(fmu, FMU_ERROR, NULL, "%s is a packaged variant (%s %s) whose start values and files are in its "
                "resources folder, but %s%s%s%s", FMU_MODEL.model_identifier, fmu_names.token, guid, fmu->no_resources,
                resource_location != NULL && resource_location[0] != '\0' ? " ('" : "",
                resource_location != NULL ? resource_location : "",
                resource_location != NULL && resource_location[0] != '\0' ? "')" : "");
        fmu_free_instance(fmu);
        return NULL;
    }
    FMU_MODEL.set_start_values(fmu->variables);
    fmu->state = FMU_STATE_INSTANTIATED;
    if (fmu_apply_start_values(fmu) != 0) {
        fmu_free_instance(fmu);
        return NULL;
    }
    return fmu;
}

void fmu_free_instance(FmuInstance *fmu)
{
    if (fmu == NULL)
        return;
    if (fmu->variables != NULL) {
        fmu_release_model(fmu);
        fmu_free_strings(fmu);
    }
    free(fmu->variables);
    free(fmu->resource_dir);
    free(fmu->instance_name);
    free(fmu);
}

FmuStatus fmu_set_debug_logging(FmuInstance *fmu, int logging_on, size_t n_categories, const char *const categories[],
                                const char *function)
{
    unsigned listed = 0, flag;
    FmuStatus status = FMU_OK;
    size_t i, j;
    if (fmu == NULL)
        return FMU_ERROR;
    if (n_categories > 0 && categories == NULL) {
        fmu_log(fmu, FMU_ERROR, NULL, "%s: nCategories = %lu but categories is NULL", function,
                (unsigned long)n_categories);
        return FMU_ERROR;
    }
    for (i = 0; i < n_categories; i++) {
        for (j = 0, flag = 0; j < N_LOG_CATEGORIES && flag == 0; j++)
            if (categories[i] != NULL && strcmp(categories[i], LOG_CATEGORIES[j].name) == 0)
                flag = LOG_CATEGORIES[j].flag;
        if (flag == 0) {
            /* said whatever the categories: a misspelt one would otherwise silence what was asked for */
            unsigned now = fmu->log_categories;
            fmu->log_categories |= FMU_LOG_WARNINGS;
            fmu_log(fmu, FMU_WARNING, NULL, "%s: categories[%lu] = '%s' is not a log category of "
                    "%s (logEvents, logStatusWarning, logStatusError): ignored", function, (unsigned long)i,
                    categories[i] != NULL ? categories[i] : "(null)", fmu->model->model_identifier);
            fmu->log_categories = now;
            status = FMU_WARNING;
        }
        listed |= flag;
    }
    /* loggingOn: the categories listed, or all of them where none is; off: the categories listed go off,
     * or with none listed, logging is back to instantiate's with loggingOn = false */
    if (logging_on)
        fmu->log_categories = n_categories > 0 ? listed : FMU_LOG_ALL;
    else
        fmu->log_categories = n_categories > 0 ? fmu->log_categories & ~listed : FMU_LOG_DEFAULT;
    return status;
}

FmuStatus fmu_enter_initialization(FmuInstance *fmu, double start_time, const char *function)
{
    if (!fmu_check_state(fmu, function, S_INST))
        return FMU_ERROR;
    fmu->start_time = start_time;
    fmu->time = start_time;
    fmu->state = FMU_STATE_INITIALIZATION;
    return FMU_OK;
}

FmuStatus fmu_exit_initialization(FmuInstance *fmu, const char *function)
{
    FmuStatus status;
    if (!fmu_check_state(fmu, function, S_INIT))
        return FMU_ERROR;
    status = fmu->model->initialize(fmu);
    if (status > FMU_WARNING) {
        fmu_release_model(fmu);
        fmu->state = FMU_STATE_ERROR;
        return status;
    }
    fmu->state = FMU_STATE_STEP_COMPLETE;
    return status;
}

FmuStatus fmu_terminate(FmuInstance *fmu, const char *function)
{
    FmuStatus status = FMU_OK;
    if (!fmu_check_state(fmu, function, S_STEP | S_ERR))
        return FMU_ERROR;
    if (fmu->state == FMU_STATE_STEP_COMPLETE && fmu->model->terminate != NULL)
        status = fmu->model->terminate(fmu);
    fmu->state = FMU_STATE_TERMINATED;
    return status;
}

FmuStatus fmu_reset(FmuInstance *fmu)
{
    if (fmu == NULL)
        return FMU_ERROR;
    fmu_release_model(fmu);
    fmu_free_strings(fmu);
    memset(fmu->variables, 0, fmu->model->variables_size);
    fmu->model->set_start_values(fmu->variables);
    fmu->time = fmu->start_time = 0.0;
    fmu->state = FMU_STATE_INSTANTIATED;
    if (fmu_apply_start_values(fmu) != 0) {
        fmu->state = FMU_STATE_ERROR;
        return FMU_ERROR;
    }
    return FMU_OK;
}

FmuStatus fmu_do_step(FmuInstance *fmu, double t, double h, const char *function)
{
    FmuStatus status;
    if (!fmu_check_state(fmu, function, S_STEP))
        return FMU_ERROR;
    if (!(h >= 0.0)) {
        fmu_log(fmu, FMU_ERROR, NULL, "%s: communicationStepSize %g must be >= 0", function, h);
        return FMU_ERROR;
    }
    status = fmu->model->do_step(fmu, t, h);
    if (status > FMU_WARNING) {
        fmu->state = FMU_STATE_ERROR;
        return status;
    }
    fmu->time = t + h;
    return status;
}
