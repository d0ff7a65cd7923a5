/* A minimal non-Python FMI 3.0 co-simulation importer, the way OMSimulator or Dymola use an FMU:
 * dlopen the binary, instantiate, initialise, step, terminate, free, then instantiate and free a
 * second time, dlclose, exit. The FMI 3.0 counterpart of fmi2_host.c.
 *
 *   fmi3_host <unzipped FMU folder> <modelIdentifier> <instantiation token> <stop time [s]> <step [s]>
 *             [VR=VALUE | VR ...]
 *
 * VR=VALUE sets the Float64 with value reference VR in initialisation mode; VR alone reads it at
 * the stop time, printed as "vr<VR>=<value>". Exits 0 after the second instance is freed and
 * the library unloaded ("done"), or prints the failing call and exits 1. Messages the FMU logs go
 * to stdout as "log <status> <category>: <message>".
 *
 * Build: gcc -std=c99 -I<fmpy>/c-code fmi3_host.c -o fmi3_host -ldl
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"

static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message)
{
    (void)env;
    printf("log %d %s: %s\n", (int)status, category ? category : "", message ? message : "");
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
        FAIL("usage: %s FOLDER MODEL_IDENTIFIER TOKEN STOP_TIME STEP [VR=VALUE ...]", argv[0]);
    const char *folder = argv[1], *model = argv[2], *token = argv[3];
    double stop = atof(argv[4]), step = atof(argv[5]);
    char library[4096], resources[4200];
    snprintf(library, sizeof library, "%s/binaries/x86_64-linux/%s.so", folder, model);
    snprintf(resources, sizeof resources, "%s/resources/", folder); /* FMI 3.0: a path, not a URI */

    void *handle = dlopen(library, RTLD_NOW | RTLD_LOCAL);
    if (!handle)
        FAIL("dlopen %s: %s", library, dlerror());
    SYMBOL(handle, fmi3InstantiateCoSimulation)
    SYMBOL(handle, fmi3FreeInstance)
    SYMBOL(handle, fmi3EnterInitializationMode)
    SYMBOL(handle, fmi3ExitInitializationMode)
    SYMBOL(handle, fmi3DoStep)
    SYMBOL(handle, fmi3Terminate)
    SYMBOL(handle, fmi3GetFloat64)
    SYMBOL(handle, fmi3SetFloat64)

    fmi3Instance c = fmi3InstantiateCoSimulation("host", token, resources, fmi3False, fmi3False, fmi3False, fmi3False,
                                                 NULL, 0, NULL, logger, NULL);
    if (!c)
        FAIL("fmi3InstantiateCoSimulation failed");
    if (fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3True, stop) > fmi3Warning)
        FAIL("fmi3EnterInitializationMode failed");
    for (int k = 6; k < argc; k++) {
        const char *eq = strchr(argv[k], '=');
        if (!eq)
            continue;
        fmi3ValueReference vr = (fmi3ValueReference)strtoul(argv[k], NULL, 10);
        fmi3Float64 value = atof(eq + 1);
        if (fmi3SetFloat64(c, &vr, 1, &value, 1) > fmi3Warning)
            FAIL("fmi3SetFloat64 %s failed", argv[k]);
    }
    if (fmi3ExitInitializationMode(c) > fmi3Warning)
        FAIL("fmi3ExitInitializationMode failed");
    long n = (long)(stop / step + 0.5);
    for (long k = 0; k < n; k++) {
        fmi3Boolean event = fmi3False, terminate = fmi3False, early = fmi3False;
        fmi3Float64 reached = 0.0;
        if (fmi3DoStep(c, k * step, step, fmi3True, &event, &terminate, &early, &reached) > fmi3Warning)
            FAIL("fmi3DoStep failed at t = %g s", k * step);
        if (terminate)
            FAIL("fmi3DoStep asked to terminate at t = %g s", k * step);
    }
    for (int k = 6; k < argc; k++) {
        if (strchr(argv[k], '='))
            continue;
        fmi3ValueReference vr = (fmi3ValueReference)strtoul(argv[k], NULL, 10);
        fmi3Float64 value;
        if (fmi3GetFloat64(c, &vr, 1, &value, 1) > fmi3Warning)
            FAIL("fmi3GetFloat64 %s failed", argv[k]);
        printf("vr%u=%.17g\n", vr, value);
    }
    if (fmi3Terminate(c) > fmi3Warning)
        FAIL("fmi3Terminate failed");
    fmi3FreeInstance(c);

    /* a second instance in the same process, as tools do between runs */
    c = fmi3InstantiateCoSimulation("host2", token, resources, fmi3False, fmi3False, fmi3False, fmi3False, NULL, 0,
                                    NULL, logger, NULL);
    if (!c)
        FAIL("second fmi3InstantiateCoSimulation failed");
    fmi3FreeInstance(c);

    if (dlclose(handle))
        FAIL("dlclose: %s", dlerror());
    printf("done\n");
    fflush(stdout);
    return 0;
}
