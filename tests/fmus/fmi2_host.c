/* A minimal non-Python FMI 2.0 co-simulation importer, the way OMSimulator or Dymola use an FMU:
 * dlopen the binary, instantiate, initialise, step, terminate, free, then instantiate and free a
 * second time, dlclose, exit.
 *
 *   fmi2_host <unzipped FMU folder> <modelIdentifier> <guid> <stop time [s]> <step [s]> [VR=VALUE | VR ...]
 *
 * VR=VALUE sets the Real with value reference VR in initialisation mode; VR alone reads it at
 * the stop time, printed as "vr<VR>=<value>". Exits 0 after the second instance is freed and
 * the library unloaded ("done"), or prints the failing call and exits 1. Messages the FMU logs go
 * to stdout as "log <status> <category>: <message>".
 *
 * Build: gcc -std=c99 -I<fmpy>/c-code fmi2_host.c -o fmi2_host -ldl
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    (void)env;
    (void)instance;
    char text[8192];
    va_list args;
    va_start(args, message);
    vsnprintf(text, sizeof text, message, args);
    va_end(args);
    printf("log %d %s: %s\n", (int)status, category ? category : "", text);
    fflush(stdout);
}

#define FAIL(...)                      \
    do {                               \
        printf(__VA_ARGS__);           \
        printf("\n");                  \
        return 1;                      \
    } while (0)

#define SYMBOL(handle, name)                                                    \
    name##TYPE *name = (name##TYPE *)dlsym(handle, #name);                      \
    if (!name)                                                                  \
        FAIL("no symbol %s", #name);

int main(int argc, char **argv)
{
    if (argc < 6)
        FAIL("usage: %s FOLDER MODEL_IDENTIFIER GUID STOP_TIME STEP [VR=VALUE ...]", argv[0]);
    const char *folder = argv[1], *model = argv[2], *guid = argv[3];
    double stop = atof(argv[4]), step = atof(argv[5]);
    char library[4096], resources[4200];
    snprintf(library, sizeof library, "%s/binaries/linux64/%s.so", folder, model);
    snprintf(resources, sizeof resources, "file://%s/resources", folder);

    void *handle = dlopen(library, RTLD_NOW | RTLD_LOCAL);
    if (!handle)
        FAIL("dlopen %s: %s", library, dlerror());
    SYMBOL(handle, fmi2Instantiate)
    SYMBOL(handle, fmi2FreeInstance)
    SYMBOL(handle, fmi2SetupExperiment)
    SYMBOL(handle, fmi2EnterInitializationMode)
    SYMBOL(handle, fmi2ExitInitializationMode)
    SYMBOL(handle, fmi2DoStep)
    SYMBOL(handle, fmi2Terminate)
    SYMBOL(handle, fmi2GetReal)
    SYMBOL(handle, fmi2SetReal)

    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("host", fmi2CoSimulation, guid, resources, &callbacks, fmi2False, fmi2False);
    if (!c)
        FAIL("fmi2Instantiate failed");
    if (fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2True, stop) > fmi2Warning)
        FAIL("fmi2SetupExperiment failed");
    if (fmi2EnterInitializationMode(c) > fmi2Warning)
        FAIL("fmi2EnterInitializationMode failed");
    for (int k = 6; k < argc; k++) {
        const char *eq = strchr(argv[k], '=');
        if (!eq)
            continue;
        fmi2ValueReference vr = (fmi2ValueReference)strtoul(argv[k], NULL, 10);
        fmi2Real value = atof(eq + 1);
        if (fmi2SetReal(c, &vr, 1, &value) > fmi2Warning)
            FAIL("fmi2SetReal %s failed", argv[k]);
    }
    if (fmi2ExitInitializationMode(c) > fmi2Warning)
        FAIL("fmi2ExitInitializationMode failed");
    long n = (long)(stop / step + 0.5);
    for (long k = 0; k < n; k++)
        if (fmi2DoStep(c, k * step, step, fmi2True) > fmi2Warning)
            FAIL("fmi2DoStep failed at t = %g s", k * step);
    for (int k = 6; k < argc; k++) {
        if (strchr(argv[k], '='))
            continue;
        fmi2ValueReference vr = (fmi2ValueReference)strtoul(argv[k], NULL, 10);
        fmi2Real value;
        if (fmi2GetReal(c, &vr, 1, &value) > fmi2Warning)
            FAIL("fmi2GetReal %s failed", argv[k]);
        printf("vr%u=%.17g\n", vr, value);
    }
    if (fmi2Terminate(c) > fmi2Warning)
        FAIL("fmi2Terminate failed");
    fmi2FreeInstance(c);

    /* a second instance in the same process, as tools do between runs */
    c = fmi2Instantiate("host2", fmi2CoSimulation, guid, resources, &callbacks, fmi2False, fmi2False);
    if (!c)
        FAIL("second fmi2Instantiate failed");
    fmi2FreeInstance(c);

    if (dlclose(handle))
        FAIL("dlclose: %s", dlerror());
    printf("done\n");
    fflush(stdout);
    return 0;
}
