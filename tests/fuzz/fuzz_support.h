/* fuzz_support.h: what the FMI fuzz targets share: the input's bytes read one at a time, and a
 * logger that traps on an empty message (every message must say something). Each target is one
 * translation unit, so these are static; a target that uses none of the bytes functions has no
 * warning for them (they are marked unused). */
#ifndef FUZZ_SUPPORT_H
#define FUZZ_SUPPORT_H

#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#include "fmi2Functions.h"

#if defined(__GNUC__)
#define FUZZ_MAYBE_UNUSED __attribute__((unused))
#else
#define FUZZ_MAYBE_UNUSED
#endif

/* The fuzzer's input, read from the front. */
typedef struct {
    const uint8_t *data;
    size_t size, at;
} Bytes;

/* The next byte, or 0 once the input is used up (so that every input is a whole program). */
static FUZZ_MAYBE_UNUSED unsigned take(Bytes *b)
{
    return b->at < b->size ? b->data[b->at++] : 0u;
}

static FUZZ_MAYBE_UNUSED void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                                     fmi2String category, fmi2String message, ...)
{
    (void)env; (void)name; (void)category;
    if (message == NULL || message[0] == '\0')
        __builtin_trap();                     /* every message says something */
    if (getenv("FUZZ_PRINT_LOG") != NULL)     /* to see which check an input reaches */
        fprintf(stderr, "[%d] %s\n", (int)status, message);
}

#endif
