/* fmu_layer.c: FMI 2.0 Co-Simulation functions over one FmuModel (see fmu_layer.h): the lifecycle,
 * the state machine, get/set dispatch and logging. Start values and FMU state: see fmu_internal.h. */
#include "fmi2/fmu_internal.h"

#include "common/decimal.h"

#include <ctype.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define FMU_MESSAGE_MAX 2048

static const char *status_category(fmi2Status status)
{
    switch (status) {
    case fmi2Warning: return "logStatusWarning";
    case fmi2Error:
    case fmi2Fatal: return "logStatusError";
    default: return "logEvents";
    }
}

/* The log categories of modelDescription.xml's LogCategories (both FMUs'), one per kind of status:
 * a message goes to the master while its status's category is on. */
static const struct { const char *name; unsigned flag; } LOG_CATEGORIES[] = {
    {"logEvents", FMU_LOG_EVENTS}, {"logStatusWarning", FMU_LOG_WARNINGS}, {"logStatusError", FMU_LOG_ERRORS},
};
#define N_LOG_CATEGORIES (sizeof LOG_CATEGORIES / sizeof LOG_CATEGORIES[0])

static unsigned status_flag(fmi2Status status)
{
    switch (status) {
    case fmi2OK:
    case fmi2Pending: return FMU_LOG_EVENTS;
    case fmi2Warning:
    case fmi2Discard: return FMU_LOG_WARNINGS;
    default: return FMU_LOG_ERRORS;
    }
}

void fmu_log(const FmuInstance *fmu, fmi2Status status, const char *category, const char *format, ...)
{
    char raw[FMU_MESSAGE_MAX];
    char escaped[2 * FMU_MESSAGE_MAX];
    va_list args;
    size_t i, j;

    if (fmu == NULL || fmu->logger == NULL)
        return;
    /* Each message goes out only while its status's category is on (fmi2SetDebugLogging). */
    if (!(fmu->log_categories & status_flag(status)))
        return;
    va_start(args, format);
    vsnprintf(raw, sizeof raw, format, args);
    va_end(args);
    /* Passed already formatted: masters differ on whether they format the message themselves.
     * In FMI 2.0 messages "#" starts a variable reference (#r12#); a literal one is "##". */
    for (i = 0, j = 0; raw[i] != '\0' && j + 2 < sizeof escaped; i++) {
        if (raw[i] == '#')
            escaped[j++] = '#';
        escaped[j++] = raw[i];
    }
    escaped[j] = '\0';
    fmu->logger(fmu->environment, fmu->instance_name, status,
                category ? category : status_category(status), escaped);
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
        fmu_log(fmu, fmi2Error, NULL, "%s is not allowed in state '%s'", function, names[fmu->state]);
        return 0;
    }
    return 1;
}

static const FmuVariable *find_variable(const FmuModel *model, fmi2ValueReference vr)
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

static const char *type_name(FmuType t)
{
    static const char *names[] = {"Real", "Integer", "Boolean", "String"};
    return names[t];
}

/* The variable for vr if it exists and has the type; else logs why and returns NULL. */
static const FmuVariable *lookup(FmuInstance *fmu, fmi2ValueReference vr, FmuType type, const char *function)
{
    const FmuVariable *v = find_variable(fmu->model, vr);
    if (v == NULL) {
        fmu_log(fmu, fmi2Error, NULL, "%s: unknown value reference %u", function, (unsigned)vr);
        return NULL;
    }
    if (v->type != type) {
        fmu_log(fmu, fmi2Error, NULL, "%s: value reference %u (%s) is a %s, not a %s", function,
                (unsigned)vr, v->name, type_name(v->type), type_name(type));
        return NULL;
    }
    return v;
}

/* FMI 2.0 rules on which variables may be set in which state (spec 4.2.4, CS state machine). */
static int may_set(FmuInstance *fmu, const FmuVariable *v, const char *function)
{
    const char *why = NULL;
    if (v->causality == FMU_OUTPUT || v->causality == FMU_CALCULATED_PARAMETER || v->causality == FMU_LOCAL ||
        v->variability == FMU_CONSTANT) {
        why = "it is not an input or a parameter";
    } else if (fmu->state == FMU_STATE_STEP_COMPLETE && v->causality == FMU_PARAMETER &&
               v->variability != FMU_TUNABLE) {
        why = "it is a fixed parameter and the FMU is initialized (call fmi2Reset to change it)";
    } else if (fmu->state == FMU_STATE_TERMINATED || fmu->state == FMU_STATE_ERROR) {
        why = "the FMU is terminated or in error";
    }
    if (why != NULL) {
        fmu_log(fmu, fmi2Error, NULL, "%s: cannot set %s: %s", function, v->name, why);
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
        fmu_log(fmu, fmi2Error, NULL, "%s: %s = %s is not finite", function, v->name, shown);
        return 0;
    }
    if ((v->has_min && !(value >= v->min)) || (v->has_max && !(value <= v->max))) {
        decimal_format(value, 0, shown, sizeof shown);
        decimal_format(v->min, 0, low, sizeof low);
        decimal_format(v->max, 0, high, sizeof high);
        if (v->has_min && v->has_max)
            fmu_log(fmu, fmi2Error, NULL, "%s: %s = %s is outside [%s, %s]", function, v->name, shown, low, high);
        else if (v->has_min)
            fmu_log(fmu, fmi2Error, NULL, "%s: %s = %s is below its minimum %s", function, v->name, shown, low);
        else
            fmu_log(fmu, fmi2Error, NULL, "%s: %s = %s is above its maximum %s", function, v->name, shown, high);
        return 0;
    }
    return 1;
}
/* ------------------------------------------------------------------ FMI functions */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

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

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    FmuInstance *fmu;
    FmuInstance probe;
    int guid_kind;
    (void)visible;

    memset(&probe, 0, sizeof probe);
    probe.model = &FMU_MODEL;
    probe.instance_name = (char *)(instanceName ? instanceName : "?");
    probe.log_categories = loggingOn ? FMU_LOG_ALL : FMU_LOG_DEFAULT;
    if (functions != NULL) {
        probe.logger = functions->logger;
        probe.environment = functions->componentEnvironment;
    }
    if (fmuType != fmi2CoSimulation) {
        fmu_log(&probe, fmi2Error, NULL, "%s supports Co-Simulation only", FMU_MODEL.model_identifier);
        return NULL;
    }
    guid_kind = guid_matches(fmuGUID);
    if (guid_kind == 0) {
        fmu_log(&probe, fmi2Error, NULL, "GUID %s does not match this binary's %s, nor a packaged variant of it "
                "(%s+ and 16 hex digits): modelDescription.xml and binary from different builds",
                fmuGUID ? fmuGUID : "(null)", FMU_MODEL.guid, FMU_MODEL.guid);
        return NULL;
    }
    fmu = (FmuInstance *)calloc(1, sizeof *fmu);
    if (fmu == NULL)
        return NULL;
    fmu->model = &FMU_MODEL;
    fmu->logger = probe.logger;
    fmu->environment = probe.environment;
    /* logging off: no events, but the warnings and errors a master needs to know why a call failed */
    fmu->log_categories = probe.log_categories;
    fmu->instance_name = (char *)malloc(strlen(probe.instance_name) + 1);
    fmu->variables = calloc(1, FMU_MODEL.variables_size);
    if (fmu->instance_name == NULL || fmu->variables == NULL) {
        free(fmu->instance_name);
        free(fmu->variables);
        free(fmu);
        return NULL;
    }
    strcpy(fmu->instance_name, probe.instance_name);
    fmu->packaged = guid_kind == 2;
    fmu->resource_dir = fmu_uri_to_path(fmuResourceLocation, &fmu->no_resources);
    if (fmu->packaged && fmu->resource_dir == NULL) {     /* a plain FMU needs none */
        fmu_log(fmu, fmi2Error, NULL, "%s is a packaged variant (GUID %s) whose start values and files are in its "
                "resources folder, but %s%s%s%s", FMU_MODEL.model_identifier, fmuGUID, fmu->no_resources,
                fmuResourceLocation != NULL && fmuResourceLocation[0] != '\0' ? " ('" : "",
                fmuResourceLocation != NULL ? fmuResourceLocation : "",
                fmuResourceLocation != NULL && fmuResourceLocation[0] != '\0' ? "')" : "");
        fmi2FreeInstance(fmu);
        return NULL;
    }
    FMU_MODEL.set_start_values(fmu->variables);
    fmu->state = FMU_STATE_INSTANTIATED;
    if (fmu_apply_start_values(fmu) != 0) {
        fmi2FreeInstance(fmu);
        return NULL;
    }
    return fmu;
}

void fmi2FreeInstance(fmi2Component c)
{
    FmuInstance *fmu = fmu_instance(c);
    if (fmu == NULL)
        return;
    fmu_release_model(fmu);
    fmu_free_strings(fmu);
    free(fmu->variables);
    free(fmu->resource_dir);
    free(fmu->instance_name);
    free(fmu);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    FmuInstance *fmu = fmu_instance(c);
    unsigned listed = 0, flag;
    fmi2Status status = fmi2OK;
    size_t i, j;
    if (fmu == NULL)
        return fmi2Error;
    if (nCategories > 0 && categories == NULL) {
        fmu_log(fmu, fmi2Error, NULL, "fmi2SetDebugLogging: nCategories = %lu but categories is NULL",
                (unsigned long)nCategories);
        return fmi2Error;
    }
    for (i = 0; i < nCategories; i++) {
        for (j = 0, flag = 0; j < N_LOG_CATEGORIES && flag == 0; j++)
            if (categories[i] != NULL && strcmp(categories[i], LOG_CATEGORIES[j].name) == 0)
                flag = LOG_CATEGORIES[j].flag;
        if (flag == 0) {
            /* said whatever the categories: a misspelt one would otherwise silence what was asked for */
            unsigned now = fmu->log_categories;
            fmu->log_categories |= FMU_LOG_WARNINGS;
            fmu_log(fmu, fmi2Warning, NULL, "fmi2SetDebugLogging: categories[%lu] = '%s' is not a log category of "
                    "%s (logEvents, logStatusWarning, logStatusError): ignored", (unsigned long)i,
                    categories[i] != NULL ? categories[i] : "(null)", fmu->model->model_identifier);
            fmu->log_categories = now;
            status = fmi2Warning;
        }
        listed |= flag;
    }
    /* loggingOn: the categories listed, or all of them where none is; off: the categories listed go off,
     * or with none listed, logging is back to instantiate's with loggingOn = fmi2False */
    if (loggingOn)
        fmu->log_categories = nCategories > 0 ? listed : FMU_LOG_ALL;
    else
        fmu->log_categories = nCategories > 0 ? fmu->log_categories & ~listed : FMU_LOG_DEFAULT;
    return status;
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    FmuInstance *fmu = fmu_instance(c);
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    if (!fmu_check_state(fmu, "fmi2SetupExperiment", S_INST))
        return fmi2Error;
    fmu->start_time = startTime;
    fmu->time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    FmuInstance *fmu = fmu_instance(c);
    if (!fmu_check_state(fmu, "fmi2EnterInitializationMode", S_INST))
        return fmi2Error;
    fmu->state = FMU_STATE_INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    FmuInstance *fmu = fmu_instance(c);
    fmi2Status status;
    if (!fmu_check_state(fmu, "fmi2ExitInitializationMode", S_INIT))
        return fmi2Error;
    status = fmu->model->initialize(fmu);
    if (status > fmi2Warning) {
        fmu_release_model(fmu);
        fmu->state = FMU_STATE_ERROR;
        return status;
    }
    fmu->state = FMU_STATE_STEP_COMPLETE;
    return status;
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    FmuInstance *fmu = fmu_instance(c);
    fmi2Status status = fmi2OK;
    if (!fmu_check_state(fmu, "fmi2Terminate", S_STEP | S_ERR))
        return fmi2Error;
    if (fmu->state == FMU_STATE_STEP_COMPLETE && fmu->model->terminate != NULL)
        status = fmu->model->terminate(fmu);
    fmu->state = FMU_STATE_TERMINATED;
    return status;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    FmuInstance *fmu = fmu_instance(c);
    if (fmu == NULL)
        return fmi2Error;
    fmu_release_model(fmu);
    fmu_free_strings(fmu);
    memset(fmu->variables, 0, fmu->model->variables_size);
    fmu->model->set_start_values(fmu->variables);
    fmu->time = fmu->start_time = 0.0;
    fmu->state = FMU_STATE_INSTANTIATED;
    if (fmu_apply_start_values(fmu) != 0) {
        fmu->state = FMU_STATE_ERROR;
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    FmuInstance *fmu = fmu_instance(c);
    fmi2Status status;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!fmu_check_state(fmu, "fmi2DoStep", S_STEP))
        return fmi2Error;
    if (!(communicationStepSize >= 0.0)) {
        fmu_log(fmu, fmi2Error, NULL, "fmi2DoStep: communicationStepSize %g must be >= 0", communicationStepSize);
        return fmi2Error;
    }
    status = fmu->model->do_step(fmu, currentCommunicationPoint, communicationStepSize);
    if (status > fmi2Warning) {
        fmu->state = FMU_STATE_ERROR;
        return status;
    }
    fmu->time = currentCommunicationPoint + communicationStepSize;
    return status;
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    FmuInstance *fmu = fmu_instance(c);
    fmu_log(fmu, fmi2Error, NULL, "fmi2CancelStep: steps run synchronously, there is none to cancel");
    return fmi2Error;
}

/* ------------------------------------------------------------------ get / set */

#define GET_ALLOWED (S_INST | S_INIT | S_STEP | S_TERM | S_ERR)
#define SET_ALLOWED (S_INST | S_INIT | S_STEP | S_TERM | S_ERR) /* finer checks in may_set */

/* The checks every get/set call starts with: a valid instance in an allowed state, and arrays. */
static int begin_access(FmuInstance *fmu, const char *function, unsigned allowed, size_t nvr, const void *vr,
                        const void *value)
{
    if (!fmu_check_state(fmu, function, allowed))
        return 0;
    if (nvr > 0 && (vr == NULL || value == NULL)) {
        fmu_log(fmu, fmi2Error, NULL, "%s: NULL array for %u values", function, (unsigned)nvr);
        return 0;
    }
    return 1;
}

#define DEFINE_GET(FN, FMI_T, C_T, TYPE)                                                            \
    fmi2Status FN(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, FMI_T value[])        \
    {                                                                                               \
        FmuInstance *fmu = fmu_instance(c);                                                         \
        size_t i;                                                                                   \
        if (!begin_access(fmu, #FN, GET_ALLOWED, nvr, vr, value))                                   \
            return fmi2Error;                                                                       \
        for (i = 0; i < nvr; i++) {                                                                 \
            const FmuVariable *v = lookup(fmu, vr[i], TYPE, #FN);                                   \
            if (v == NULL)                                                                          \
                return fmi2Error;                                                                   \
            value[i] = (FMI_T)(*(C_T *)fmu_slot(fmu, v));                                           \
        }                                                                                           \
        return fmi2OK;                                                                              \
    }

#define DEFINE_SET(FN, FMI_T, C_T, TYPE, CONVERT)                                                   \
    fmi2Status FN(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const FMI_T value[])  \
    {                                                                                               \
        FmuInstance *fmu = fmu_instance(c);                                                         \
        size_t i;                                                                                   \
        if (!begin_access(fmu, #FN, SET_ALLOWED, nvr, vr, value))                                   \
            return fmi2Error;                                                                       \
        for (i = 0; i < nvr; i++) {                                                                 \
            const FmuVariable *v = lookup(fmu, vr[i], TYPE, #FN);                                   \
            if (v == NULL || !may_set(fmu, v, #FN) ||                                               \
                (TYPE != FMU_BOOLEAN && !fmu_in_range(fmu, v, (double)value[i], #FN)))              \
                return fmi2Error;                                                                   \
            *(C_T *)fmu_slot(fmu, v) = CONVERT(value[i]);                                           \
        }                                                                                           \
        return fmi2OK;                                                                              \
    }

#define AS_IS(x) (x)
#define AS_BOOL(x) ((x) ? 1 : 0)



DEFINE_GET(fmi2GetReal, fmi2Real, double, FMU_REAL)
DEFINE_GET(fmi2GetInteger, fmi2Integer, int, FMU_INTEGER)
DEFINE_GET(fmi2GetBoolean, fmi2Boolean, int, FMU_BOOLEAN)
DEFINE_SET(fmi2SetReal, fmi2Real, double, FMU_REAL, AS_IS)
DEFINE_SET(fmi2SetInteger, fmi2Integer, int, FMU_INTEGER, AS_IS)
DEFINE_SET(fmi2SetBoolean, fmi2Boolean, int, FMU_BOOLEAN, AS_BOOL)

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    FmuInstance *fmu = fmu_instance(c);
    size_t i;
    if (!begin_access(fmu, "fmi2GetString", GET_ALLOWED, nvr, vr, value))
        return fmi2Error;
    for (i = 0; i < nvr; i++) {
        const FmuVariable *v = lookup(fmu, vr[i], FMU_STRING, "fmi2GetString");
        char *s;
        if (v == NULL)
            return fmi2Error;
        s = *(char **)fmu_slot(fmu, v);
        value[i] = s ? s : "";
    }
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    FmuInstance *fmu = fmu_instance(c);
    size_t i;
    if (!begin_access(fmu, "fmi2SetString", SET_ALLOWED, nvr, vr, value))
        return fmi2Error;
    for (i = 0; i < nvr; i++) {
        const FmuVariable *v = lookup(fmu, vr[i], FMU_STRING, "fmi2SetString");
        const char *src = value[i] ? value[i] : "";
        char **dst, *copy;
        if (v == NULL || !may_set(fmu, v, "fmi2SetString"))
            return fmi2Error;
        copy = (char *)malloc(strlen(src) + 1);
        if (copy == NULL) {
            fmu_log(fmu, fmi2Error, NULL, "fmi2SetString: out of memory for %s", v->name);
            return fmi2Error;
        }
        strcpy(copy, src);
        dst = (char **)fmu_slot(fmu, v);
        free(*dst);
        *dst = copy;
    }
    return fmi2OK;
}

/* ------------------------------------------------------------------ not provided (see modelDescription) */

static fmi2Status unsupported(fmi2Component c, const char *function)
{
    fmu_log(fmu_instance(c), fmi2Error, NULL, "%s is not supported by %s", function, FMU_MODEL.model_identifier);
    return fmi2Error;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[])
{ (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz; return unsupported(c, "fmi2GetDirectionalDerivative"); }
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{ (void)vr; (void)nvr; (void)order; (void)value; return unsupported(c, "fmi2SetRealInputDerivatives"); }
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{ (void)vr; (void)nvr; (void)order; (void)value; return unsupported(c, "fmi2GetRealOutputDerivatives"); }

static fmi2Status no_status(fmi2Component c, const char *function)
{
    fmu_log(fmu_instance(c), fmi2Discard, NULL, "%s: steps run synchronously, no asynchronous status", function);
    return fmi2Discard;
}
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v)
{ (void)k; (void)v; return no_status(c, "fmi2GetStatus"); }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v)
{
    FmuInstance *fmu = fmu_instance(c);
    if (fmu != NULL && k == fmi2LastSuccessfulTime && v != NULL) {
        *v = fmu->time;
        return fmi2OK;
    }
    return no_status(c, "fmi2GetRealStatus");
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v)
{ (void)k; (void)v; return no_status(c, "fmi2GetIntegerStatus"); }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v)
{ (void)k; (void)v; return no_status(c, "fmi2GetBooleanStatus"); }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v)
{ (void)k; (void)v; return no_status(c, "fmi2GetStringStatus"); }
