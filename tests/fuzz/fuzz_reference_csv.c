/* libFuzzer target: the reference-file parser on arbitrary bytes. The first byte picks the joint
 * count (1..7); the rest is the file. Any input must give a table or an error message, never a
 * crash, an overread or a leak. */
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "kamdtw/reference_csv.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    KamdtwReferenceTable table;
    char err[512];
    int n_joints;
    if (size < 1)
        return 0;
    n_joints = 1 + data[0] % 7;
    if (kamdtw_reference_parse((const char *)data + 1, size - 1, "fuzz.csv", n_joints, 5000, &table, err,
                               sizeof err) == 0) {
        int r, k;
        volatile double sum = 0.0;
        for (k = 0; k < n_joints; k++)        /* touch every value: an overread would show */
            for (r = 0; r < table.rows; r++)
                sum += table.q[k * table.rows + r] + table.deviation[k * table.rows + r];
        (void)sum;
        kamdtw_reference_table_free(&table);
    } else if (strlen(err) == 0) {
        __builtin_trap();                     /* an error must say what is wrong */
    }
    return 0;
}
