/* libFuzzer target: a packaged FMU's resources/startValues.txt on arbitrary bytes. The bytes are
 * written as startValues.txt of a temporary resources folder, and the FMU (linked in) is
 * instantiated there with a packaged variant's GUID; if that succeeds, it is initialized, stepped,
 * reset (which applies the file again) and stepped again. Any file must give an instance or an
 * error message, never a hang, a crash, an invalid access or a leak. */
#define _POSIX_C_SOURCE 200809L               /* mkdtemp */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "layer/fmu_layer.h"
#include "fuzz_support.h"

static char folder[] = "/tmp/fuzz_start_values_XXXXXX";

static void remove_folder(void)
{
    char path[sizeof folder + 32];
    snprintf(path, sizeof path, "%s/startValues.txt", folder);
    remove(path);
    remove(folder);
}

/* The resources folder, made once per process (removed at its exit); its file: URI in uri. */
static const char *resources(char *uri, size_t size)
{
    static int made = 0;
    if (!made) {
        if (mkdtemp(folder) == NULL) {
            perror("mkdtemp");
            abort();
        }
        atexit(remove_folder);
        made = 1;
    }
    snprintf(uri, size, "file://%s", folder);
    return folder;
}

/* Files the FMU writes go nowhere outside the folder: a fuzzed path could name any file. */
static void no_output_files(fmi2Component c)
{
    size_t i;
    for (i = 0; i < FMU_MODEL.n_variables; i++) {
        const FmuVariable *v = &FMU_MODEL.variables[i];
        size_t n = strlen(v->name);
        if (v->type == FMU_STRING && n > 10 && strcmp(v->name + n - 10, "OutputFile") == 0) {
            fmi2String empty = "";
            fmi2SetString(c, &v->vr, 1, &empty);
        }
    }
}

static void run(fmi2Component c)
{
    int s;
    no_output_files(c);
    if (fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK ||
        fmi2EnterInitializationMode(c) != fmi2OK || fmi2ExitInitializationMode(c) > fmi2Warning)
        return;
    for (s = 0; s < 3; s++)
        if (fmi2DoStep(c, 0.008 * s, 0.008, fmi2True) > fmi2Warning)
            return;
    fmi2Terminate(c);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    fmi2CallbackFunctions cb = {logger, NULL, NULL, NULL, NULL};
    char uri[256], path[256], guid[128];
    const char *folder = resources(uri, sizeof uri);
    fmi2Component c;
    FILE *f;
    snprintf(path, sizeof path, "%s/startValues.txt", folder);
    snprintf(guid, sizeof guid, "%s+0123456789abcdef", FMU_MODEL.guid);
    f = fopen(path, "wb");
    if (f == NULL || fwrite(data, 1, size, f) != size || fclose(f) != 0) {
        perror(path);
        abort();
    }
    c = fmi2Instantiate("fuzz", fmi2CoSimulation, guid, uri, &cb, fmi2False, fmi2False);
    if (c == NULL)
        return 0;
    run(c);
    if (fmi2Reset(c) == fmi2OK)               /* the file is applied again */
        run(c);
    fmi2FreeInstance(c);
    return 0;
}
