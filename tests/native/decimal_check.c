/* decimal_check.c: fmu_src/common/decimal.c as a filter, for tests/test_decimal.py to compare with
 * Python's float() and %-formatting (independent, correctly rounded implementations).
 *
 *   decimal_check [--host-locale] < commands
 *
 * Each input line is a command, each output line its answer:
 *   p TEXT          ->  STATUS BITS     decimal_parse(TEXT): status 0/1/2 and the double's bits (hex)
 *   f BITS DIGITS   ->  TEXT            decimal_format of the double with these bits (hex)
 *   l               ->  TEXT            the C library's own printf("%.1f", 1.5), to show the locale
 * --host-locale first calls setlocale(LC_ALL, ""), as a host program does: the answers must not change. */
#include <locale.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "common/decimal.h"

int main(int argc, char **argv)
{
    static char line[1 << 16];
    if (argc > 1 && strcmp(argv[1], "--host-locale") == 0 && setlocale(LC_ALL, "") == NULL) {
        fprintf(stderr, "decimal_check: the host locale is not available\n");
        return 3;
    }
    while (fgets(line, sizeof line, stdin) != NULL) {
        size_t len = strlen(line);
        if (len > 0 && line[len - 1] == '\n')
            line[--len] = '\0';
        if (line[0] == 'p' && line[1] == ' ') {
            double value;
            uint64_t bits;
            int status = (int)decimal_parse(line + 2, &value);
            memcpy(&bits, &value, sizeof bits);
            printf("%d %016llx\n", status, (unsigned long long)bits);
        } else if (line[0] == 'f' && line[1] == ' ') {
            char out[DECIMAL_FORMAT_SIZE];
            unsigned long long bits = strtoull(line + 2, NULL, 16);
            int digits = atoi(strchr(line + 2, ' ') + 1);
            double x;
            memcpy(&x, &bits, sizeof x);
            if (decimal_format(x, digits, out, sizeof out) < 0)
                strcpy(out, "(does not fit)");
            printf("%s\n", out);
        } else if (strcmp(line, "l") == 0) {
            printf("%.1f\n", 1.5);
        } else {
            fprintf(stderr, "decimal_check: bad command '%s'\n", line);
            return 2;
        }
    }
    return 0;
}
