/* reference_dump.c: the FMU's reference parser (fmu_src/kamdtw/reference_csv.c) on one file, for
 * tests/test_reference_format.py to compare with harness/reference.py.
 *
 *   reference_dump FILE N_JOINTS
 *
 * Prints "ok ROWS" (and " motion" where the file has qd and qdd) and then one line per sample,
 * q1..qN, deviation1..deviationN (and qd1..qdN, qdd1..qddN) as the hex bits of each double; or
 * "error MESSAGE". */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "kamdtw/reference_csv.h"

int main(int argc, char **argv)
{
    KamdtwReferenceTable table;
    char err[2048];
    int n, r, k;
    if (argc < 3) {
        fprintf(stderr, "usage: reference_dump FILE N_JOINTS\n");
        return 64;
    }
    n = atoi(argv[2]);
    if (kamdtw_reference_read(argv[1], n, KAMDTW_REFERENCE_MAX_SAMPLES, &table, err, sizeof err) != 0) {
        printf("error %s\n", err);
        return 0;
    }
    printf("ok %d%s\n", table.rows, table.qd != NULL ? " motion" : "");
    for (r = 0; r < table.rows; r++) {
        for (k = 0; k < (table.qd != NULL ? 4 : 2) * n; k++) {
            const double *columns[4] = {table.q, table.deviation, table.qd, table.qdd};
            double x = columns[k / n][(k % n) * table.rows + r];
            uint64_t bits;
            memcpy(&bits, &x, sizeof bits);
            printf("%s%016llx", k ? " " : "", (unsigned long long)bits);
        }
        printf("\n");
    }
    kamdtw_reference_table_free(&table);
    return 0;
}
