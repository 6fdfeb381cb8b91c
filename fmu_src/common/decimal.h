/* decimal.h: decimal text <-> double, independent of the C locale (plain C99, no FMI).
 *
 * An FMU runs inside someone else's process, whose LC_NUMERIC may make strtod and printf use a
 * decimal comma. Calling setlocale in an FMU is no remedy (it is process-global and not
 * thread-safe), so numbers in files are read and written here, with exact big-integer arithmetic:
 * parsing rounds correctly to the nearest double, printing gives the digits of printf's %.17g (or
 * the shortest that read back exactly), always with '.'.
 */
#ifndef COMMON_DECIMAL_H
#define COMMON_DECIMAL_H

#include <stddef.h>

/* Compiled into an FMU for static linking (FMI2_FUNCTION_PREFIX), each FMU has its own copy. */
#ifdef FMI2_FUNCTION_PREFIX
#define DECIMAL_PASTE_(a, b) a##b
#define DECIMAL_PASTE(a, b) DECIMAL_PASTE_(a, b)
#define decimal_parse DECIMAL_PASTE(FMI2_FUNCTION_PREFIX, decimal_parse)
#define decimal_format DECIMAL_PASTE(FMI2_FUNCTION_PREFIX, decimal_format)
#endif

typedef enum {
    DECIMAL_OK = 0,          /* a finite number */
    DECIMAL_NOT_A_NUMBER,    /* not of the form below */
    DECIMAL_NOT_FINITE       /* inf, infinity or nan (any case, signed), or beyond the range of a double */
} DecimalStatus;

/* Reads all of text as [+-]digits[.digits][(e|E)[+-]digits], with a digit before or after the
 * point (so "1.", ".5", "-2.32e-20"; not " 1", "1,5", "0x1p3", "1_0", "1e"), correctly rounded to
 * the nearest double (ties to even). DECIMAL_NOT_FINITE sets *value to the signed infinity or NaN. */
DecimalStatus decimal_parse(const char *text, double *value);

/* Writes x with '.' as the decimal point: as printf's "%.<digits>g" does in the C locale for digits
 * 1..17, or for digits = 0 with the fewest significant digits that decimal_parse reads back as x
 * (in the same layout as %.17g). Returns the length, or -1 if it does not fit in size bytes. */
int decimal_format(double x, int digits, char *out, size_t size);

/* Large enough for any decimal_format output. */
#define DECIMAL_FORMAT_SIZE 32

#endif
