/* fmu_state.c: FMU state, what the Get/Set/Free/Serialize/DeserializeFMUstate functions of each FMI
 * version do (see fmu_internal.h). */
#include "layer/fmu_internal.h"

#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* A state is one block: a header, the variables struct (string pointers zeroed), each string
 * (length, bytes), the model's snapshot of its workspace, then a CRC-32 of all that. The same
 * bytes are the serialized form, so a state survives a round trip through a file or another
 * process of the same binary. The checksum, written when a state is serialized and checked when
 * bytes are deserialized, refuses any corruption of up to 32 adjacent bits (every single bit
 * flip); a forged state with a right checksum still meets every range and consistency check. */

#define STATE_MAGIC "KMDTWST2"
#define CHECKSUM_SIZE 4

typedef struct {
    char magic[8];
    char guid[40];
    int fmu_state;
    int has_model;
    double time;
    double start_time;
    size_t variables_size;
    size_t strings_size;
    size_t model_size;
} StateHeader;

typedef struct {
    size_t size;
    unsigned char bytes[1];
} StateBlob;

/* CRC-32 (IEEE 802.3, as zlib's crc32), a table of the 256 byte values built per call (1 KB on the
 * stack, thread-safe): little next to the bytes a state holds. */
static uint32_t crc32_of(const unsigned char *bytes, size_t size)
{
    uint32_t table[256], crc = 0xFFFFFFFFu;
    unsigned i, k;
    for (i = 0; i < 256; i++) {
        uint32_t c = i;
        for (k = 0; k < 8; k++)
            c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
        table[i] = c;
    }
    while (size-- > 0)
        crc = table[(crc ^ *bytes++) & 0xFF] ^ (crc >> 8);
    return crc ^ 0xFFFFFFFFu;
}

void fmu_state_seal(unsigned char *bytes, size_t size)
{
    uint32_t crc = crc32_of(bytes, size - CHECKSUM_SIZE);
    int i;
    for (i = 0; i < CHECKSUM_SIZE; i++)        /* little-endian, whatever the machine */
        bytes[size - CHECKSUM_SIZE + i] = (unsigned char)(crc >> (8 * i));
}

static int is_sealed(const unsigned char *bytes, size_t size)
{
    uint32_t crc = crc32_of(bytes, size - CHECKSUM_SIZE), stored = 0;
    int i;
    for (i = 0; i < CHECKSUM_SIZE; i++)
        stored |= (uint32_t)bytes[size - CHECKSUM_SIZE + i] << (8 * i);
    return crc == stored;
}

static size_t strings_size(const FmuInstance *fmu)
{
    size_t i, total = 0;
    for (i = 0; i < fmu->model->n_variables; i++) {
        const FmuVariable *v = &fmu->model->variables[i];
        if (v->type == FMU_STRING) {
            const char *str = *(char *const *)((const char *)fmu->variables + v->offset);
            total += sizeof(size_t) + (str ? strlen(str) : 0);
        }
    }
    return total;
}

static int can_snapshot(FmuInstance *fmu, const char *function)
{
    if (fmu->model->state_save == NULL || fmu->model->state_restore == NULL || fmu->model->state_size == NULL) {
        fmu_log(fmu, FMU_ERROR, NULL, "%s is not supported by %s", function, fmu->model->model_identifier);
        return 0;
    }
    return 1;
}

FmuStatus fmu_state_get(FmuInstance *fmu, void **state, const char *function)
{
    StateHeader h;
    StateBlob *blob;
    unsigned char *at;
    size_t i, total;
    if (!fmu_check_state(fmu, function, S_INST | S_INIT | S_STEP | S_TERM) || !can_snapshot(fmu, function))
        return FMU_ERROR;
    if (state == NULL) {
        fmu_log(fmu, FMU_ERROR, NULL, "%s: NULL state pointer", function);
        return FMU_ERROR;
    }
    memset(&h, 0, sizeof h);
    memcpy(h.magic, STATE_MAGIC, sizeof h.magic);
    strncpy(h.guid, fmu->model->guid, sizeof h.guid - 1);
    h.fmu_state = (int)fmu->state;
    h.has_model = fmu->data != NULL;
    h.time = fmu->time;
    h.start_time = fmu->start_time;
    h.variables_size = fmu->model->variables_size;
    h.strings_size = strings_size(fmu);
    h.model_size = h.has_model ? fmu->model->state_size(fmu) : 0;
    total = sizeof h + h.variables_size + h.strings_size + h.model_size + CHECKSUM_SIZE;
    blob = (StateBlob *)malloc(offsetof(StateBlob, bytes) + total);
    if (blob == NULL) {
        fmu_log(fmu, FMU_ERROR, NULL, "%s: out of memory for %u bytes", function, (unsigned)total);
        return FMU_ERROR;
    }
    blob->size = total;
    at = blob->bytes;
    memcpy(at, &h, sizeof h);
    at += sizeof h;
    memcpy(at, fmu->variables, h.variables_size);
    for (i = 0; i < fmu->model->n_variables; i++) {      /* pointers mean nothing in a snapshot */
        const FmuVariable *v = &fmu->model->variables[i];
        if (v->type == FMU_STRING)
            memset(at + v->offset, 0, sizeof(char *));
    }
    at += h.variables_size;
    for (i = 0; i < fmu->model->n_variables; i++) {
        const FmuVariable *v = &fmu->model->variables[i];
        if (v->type == FMU_STRING) {
            const char *str = *(char **)fmu_slot(fmu, v);
            size_t len = str ? strlen(str) : 0;
            memcpy(at, &len, sizeof len);
            memcpy(at + sizeof len, str ? str : "", len);
            at += sizeof len + len;
        }
    }
    if (h.has_model)
        fmu->model->state_save(fmu, at);
    memset(blob->bytes + total - CHECKSUM_SIZE, 0, CHECKSUM_SIZE);   /* written when serialized */
    if (*state != NULL)
        free(*state);
    *state = blob;
    return FMU_OK;
}

/* Checks a block's header, sizes and (if sealed, for bytes from outside) checksum into *out;
 * returns 0 (logged) when it is not a usable state. */
static int check_blob(FmuInstance *fmu, const unsigned char *bytes, size_t size, int sealed, const char *function,
                      StateHeader *out)
{
    StateHeader h;
    size_t rest;
    if (bytes == NULL || size < sizeof h + CHECKSUM_SIZE) {
        fmu_log(fmu, FMU_ERROR, NULL, "%s: the state is %s", function, bytes == NULL ? "NULL" : "truncated");
        return 0;
    }
    memcpy(&h, bytes, sizeof h);
    if (memcmp(h.magic, STATE_MAGIC, sizeof h.magic) != 0 || strncmp(h.guid, fmu->model->guid, sizeof h.guid) != 0) {
        fmu_log(fmu, FMU_ERROR, NULL, "%s: not a state of %s (GUID %s)", function, fmu->model->model_identifier,
                fmu->model->guid);
        return 0;
    }
    rest = size - sizeof h - CHECKSUM_SIZE;   /* each size on its own first: a sum could wrap around */
    if (h.variables_size != fmu->model->variables_size || h.variables_size > rest ||
        h.strings_size > rest - h.variables_size || h.model_size != rest - h.variables_size - h.strings_size ||
        h.fmu_state < 0 || h.fmu_state > FMU_STATE_TERMINATED) {
        fmu_log(fmu, FMU_ERROR, NULL, "%s: the state's sizes are inconsistent (corrupt or from another build)", function);
        return 0;
    }
    if (sealed && !is_sealed(bytes, size)) {
        fmu_log(fmu, FMU_ERROR, NULL, "%s: the state's checksum does not match its %lu bytes (corrupt state)", function,
                (unsigned long)size);
        return 0;
    }
    /* the model's workspace exists exactly from initialization until the instance is reset or freed */
    if (h.has_model != (h.fmu_state == FMU_STATE_STEP_COMPLETE || h.fmu_state == FMU_STATE_TERMINATED) ||
        (h.has_model == 0 && h.model_size != 0)) {
        fmu_log(fmu, FMU_ERROR, NULL, "%s: the state's FMI state (%d) does not match its workspace (corrupt state)",
                function, h.fmu_state);
        return 0;
    }
    if (!isfinite(h.time) || !isfinite(h.start_time)) {
        fmu_log(fmu, FMU_ERROR, NULL, "%s: the state's time is not finite (corrupt state)", function);
        return 0;
    }
    *out = h;
    return 1;
}

/* The saved variables obey the table's ranges and Booleans are 0 or 1, or the state is corrupt. */
static int check_variables(FmuInstance *fmu, const unsigned char *saved, const char *function)
{
    char where[80];
    snprintf(where, sizeof where, "%s (corrupt state?)", function);
    size_t i;
    for (i = 0; i < fmu->model->n_variables; i++) {
        const FmuVariable *v = &fmu->model->variables[i];
        double value;
        int iv;
        if (v->type == FMU_REAL) {
            memcpy(&value, saved + v->offset, sizeof value);
        } else if (v->type == FMU_INTEGER || v->type == FMU_BOOLEAN) {
            memcpy(&iv, saved + v->offset, sizeof iv);
            value = iv;
            if (v->type == FMU_BOOLEAN && iv != 0 && iv != 1) {
                fmu_log(fmu, FMU_ERROR, NULL, "%s: %s = %d is not a Boolean (corrupt state)", function, v->name, iv);
                return 0;
            }
        } else {
            continue;
        }
        if (v->type != FMU_BOOLEAN && !fmu_in_range(fmu, v, value, where))
            return 0;
    }
    return 1;
}

/* The state's strings as fresh copies (n of them, into copies); 0 (logged, nothing kept) if corrupt. */
static int copy_strings(FmuInstance *fmu, const unsigned char *at, size_t size, char **copies, size_t max,
                        const char *function)
{
    const unsigned char *end = at + size;
    size_t i, n = 0;
    for (i = 0; i < fmu->model->n_variables; i++) {
        size_t len;
        if (fmu->model->variables[i].type != FMU_STRING)
            continue;
        if (n >= max || (size_t)(end - at) < sizeof len || (memcpy(&len, at, sizeof len), len > (size_t)(end - at) - sizeof len) ||
            (copies[n] = (char *)malloc(len + 1)) == NULL)
            break;
        memcpy(copies[n], at + sizeof len, len);
        copies[n][len] = '\0';
        at += sizeof len + len;
        n++;
    }
    if (i < fmu->model->n_variables || at != end) {
        while (n > 0)
            free(copies[--n]);
        fmu_log(fmu, FMU_ERROR, NULL, "%s: the state's strings are corrupt", function);
        return 0;
    }
    return 1;
}

FmuStatus fmu_state_set(FmuInstance *fmu, const void *state, const char *function)
{
    const StateBlob *blob = (const StateBlob *)state;
    StateHeader h;
    const unsigned char *at, *end;
    size_t i;
    if (!fmu_check_state(fmu, function, S_ANY) || !can_snapshot(fmu, function))
        return FMU_ERROR;
    if (!check_blob(fmu, blob ? blob->bytes : NULL, blob ? blob->size : 0, 0, function, &h))
        return FMU_ERROR;
    /* checked before anything changes, so that a refused state leaves the instance as it was */
    if (!check_variables(fmu, blob->bytes + sizeof h, function))
        return FMU_ERROR;
    at = blob->bytes + sizeof h + h.variables_size;
    end = at + h.strings_size;
    {
        char *copies[64];
        size_t n;
        if (!copy_strings(fmu, at, h.strings_size, copies, 64, function))
            return FMU_ERROR;
        fmu_release_model(fmu);
        fmu_free_strings(fmu);
        memcpy(fmu->variables, blob->bytes + sizeof h, h.variables_size);
        for (i = 0, n = 0; i < fmu->model->n_variables; i++) {
            const FmuVariable *v = &fmu->model->variables[i];
            if (v->type == FMU_STRING)
                *(char **)fmu_slot(fmu, v) = copies[n++];
        }
    }
    fmu->time = h.time;
    fmu->start_time = h.start_time;
    fmu->state = (FmuState)h.fmu_state;
    if (h.has_model) {
        FmuStatus status = fmu->model->state_restore(fmu, end, h.model_size);
        if (status > FMU_WARNING) {
            fmu_release_model(fmu);
            fmu->state = FMU_STATE_ERROR;
            return status;
        }
    }
    return FMU_OK;
}

void fmu_state_free(void **state)
{
    if (state != NULL) {
        free(*state);
        *state = NULL;
    }
}

FmuStatus fmu_state_size(FmuInstance *fmu, const void *state, size_t *size, const char *function)
{
    if (fmu == NULL || state == NULL || size == NULL) {
        fmu_log(fmu, FMU_ERROR, NULL, "%s: NULL argument", function);
        return FMU_ERROR;
    }
    *size = ((const StateBlob *)state)->size;
    return FMU_OK;
}

FmuStatus fmu_state_serialize(FmuInstance *fmu, const void *state, unsigned char *bytes, size_t size,
                              const char *function)
{
    const StateBlob *blob = (const StateBlob *)state;
    if (fmu == NULL || blob == NULL || bytes == NULL || size < blob->size) {
        fmu_log(fmu, FMU_ERROR, NULL, "%s: NULL argument or a buffer of %u bytes for %u", function,
                (unsigned)size, blob ? (unsigned)blob->size : 0u);
        return FMU_ERROR;
    }
    memcpy(bytes, blob->bytes, blob->size);
    fmu_state_seal(bytes, blob->size);
    return FMU_OK;
}

FmuStatus fmu_state_deserialize(FmuInstance *fmu, const unsigned char *bytes, size_t size, void **state,
                                const char *function)
{
    StateBlob *blob;
    StateHeader h;
    if (fmu == NULL || state == NULL || !check_blob(fmu, bytes, size, 1, function, &h))
        return FMU_ERROR;
    blob = (StateBlob *)malloc(offsetof(StateBlob, bytes) + size);
    if (blob == NULL) {
        fmu_log(fmu, FMU_ERROR, NULL, "%s: out of memory for %u bytes", function, (unsigned)size);
        return FMU_ERROR;
    }
    blob->size = size;
    memcpy(blob->bytes, bytes, size);
    if (*state != NULL)
        free(*state);
    *state = blob;
    return FMU_OK;
}
