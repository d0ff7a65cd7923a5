/* The FMI 3.0 binary of a drilltwin FMU: pythonfmu3's export library, stored beside this one as
 * libpythonfmu3-export.so, behind a layer that lets the importer's process exit cleanly.
 *
 * Why: pythonfmu3 (0.3.4) keeps its interpreter state in a static shared_ptr, as pythonfmu does
 * (fmus/status_shim.c says what that does at exit): the C++ runtime destroys it at exit, and
 * pythonfmu3's library destructor then resets the same pointer again, a write into freed memory
 * ("free(): corrupted unsorted chunks", status 134 or 139). In a host without Python (libpython
 * preloaded) pythonfmu3 also starts the interpreter itself and finalises it from that destructor,
 * after the C++ extension modules Python loaded (numba's LLVM) have destroyed their statics: a
 * crash in the finaliser's garbage collection.
 *
 * What: the same remedy as fmus/status_shim.c. The importer's first instantiate starts the
 * interpreter here unless one runs (without signal handlers; pythonfmu3 then never finalises it),
 * and a handler registered after pythonfmu3's library was loaded releases its state through its
 * own finalizePythonInterpreter: at this library's unloading, or at exit before pythonfmu3's
 * statics die. pythonfmu3's library is never unloaded (a pythonfmu library unloaded under live
 * Python objects crashes the process at a later garbage collection).
 *
 * Every other entry point is pythonfmu3's own, unchanged: this library needs pythonfmu3's
 * (DT_NEEDED, found through $ORIGIN), so the dynamic loader finds there whatever an importer looks
 * up in this one and does not find here. Values, statuses (a Python exception is fmi3Fatal, as
 * pythonfmu3 returns it) and messages are pythonfmu3's.
 *
 * Build: fmus/build3.py (`drilltwin fmus build --fmi-version 3.0`) links this against a library
 * named libpythonfmu3-export.so and installs it as binaries/x86_64-linux/<ModelIdentifier>.so.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <pthread.h>
#include <stdlib.h>
#include <wchar.h>

#include "fmi3Functions.h"

#define PYTHONFMU3_LIBRARY "libpythonfmu3-export.so"

static struct {
    fmi3InstantiateModelExchangeTYPE *instantiate_me;
    fmi3InstantiateCoSimulationTYPE *instantiate_cs;
    fmi3InstantiateScheduledExecutionTYPE *instantiate_se;
    void (*release_state)(void); /* pythonfmu3's finalizePythonInterpreter */
} lib;

static void release_pythonfmu_state(void)
{
    lib.release_state();
}

/* Runs when this library is loaded, after pythonfmu3's (a dependency) has constructed its statics
 * and registered their destructors: a handler registered here runs before those. */
__attribute__((constructor)) static void load(void)
{
    /* already loaded as this library's dependency; RTLD_NODELETE keeps it for the process */
    void *handle = dlopen(PYTHONFMU3_LIBRARY, RTLD_NOW | RTLD_NOLOAD | RTLD_NODELETE);
    if (!handle)
        return; /* every instantiate then returns NULL */
    lib.instantiate_me = (fmi3InstantiateModelExchangeTYPE *)dlsym(handle, "fmi3InstantiateModelExchange");
    lib.instantiate_cs = (fmi3InstantiateCoSimulationTYPE *)dlsym(handle, "fmi3InstantiateCoSimulation");
    lib.instantiate_se = (fmi3InstantiateScheduledExecutionTYPE *)dlsym(handle, "fmi3InstantiateScheduledExecution");
    lib.release_state = (void (*)(void))dlsym(handle, "finalizePythonInterpreter");
    if (lib.release_state)
        atexit(release_pythonfmu_state); /* in a library: runs at its unloading, or at exit */
}

static pthread_once_t started = PTHREAD_ONCE_INIT;

/* Start the process's Python interpreter unless it runs, as fmus/status_shim.c does and why. */
static void start_python(void)
{
    int (*is_initialized)(void) = (int (*)(void))dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    void (*initialize)(int) = (void (*)(int))dlsym(RTLD_DEFAULT, "Py_InitializeEx");
    void *(*save_thread)(void) = (void *(*)(void))dlsym(RTLD_DEFAULT, "PyEval_SaveThread");
    void (*set_program_name)(const wchar_t *) = (void (*)(const wchar_t *))dlsym(RTLD_DEFAULT, "Py_SetProgramName");
    if (!is_initialized || !initialize || !save_thread || is_initialized())
        return;
    if (set_program_name) /* pythonfmu3's choice: Python finds its home from PYTHONHOME or its build prefix */
        set_program_name(L"./PythonFMU");
    initialize(0); /* 0: the host keeps its signal handlers */
    save_thread(); /* release the GIL: pythonfmu3 takes it for every call */
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    pthread_once(&started, start_python);
    if (!lib.instantiate_me)
        return NULL;
    return lib.instantiate_me(instanceName, instantiationToken, resourcePath, visible, loggingOn,
                              instanceEnvironment, logMessage);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    pthread_once(&started, start_python);
    if (!lib.instantiate_cs)
        return NULL;
    return lib.instantiate_cs(instanceName, instantiationToken, resourcePath, visible, loggingOn, eventModeUsed,
                              earlyReturnAllowed, requiredIntermediateVariables, nRequiredIntermediateVariables,
                              instanceEnvironment, logMessage, intermediateUpdate);
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption)
{
    pthread_once(&started, start_python);
    if (!lib.instantiate_se)
        return NULL;
    return lib.instantiate_se(instanceName, instantiationToken, resourcePath, visible, loggingOn,
                              instanceEnvironment, logMessage, clockUpdate, lockPreemption, unlockPreemption);
}
