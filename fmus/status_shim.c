/* The FMI 2.0 co-simulation entry points of a drilltwin FMU: a thin layer in front of pythonfmu's
 * export library, which the build stores beside this one as libpythonfmu-export.so.
 *
 * Why: pythonfmu turns every Python exception into fmi2Fatal, which FMI 2.0 reserves for "the
 * computations of all FMU instances are irreparably corrupted". A drilltwin FMU raises only for a
 * non-physical parameter or input, or a diverged run, of one instance, and its Python leaves the
 * process sound (PhysicsSlave._balance_references in fmus/physics/slave.py): that is fmi2Error,
 * after which the importer may reset the instance or restore a saved FMU state.
 *
 * What: every call is forwarded unchanged; a fmi2Fatal return becomes fmi2Error, and a log record
 * pythonfmu emits at fmi2Fatal reaches the importer at fmi2Error (fmi2Instantiate puts a logger of
 * ours between the two). pythonfmu (0.7.0) passes on no message at all unless debug logging is
 * on, not even the error that made fmi2Instantiate fail (a package the FMU needs is missing):
 * this layer turns pythonfmu's logging on while fmi2Instantiate runs, passing its warnings and
 * errors (and its other messages if the importer asked for debug logging), then sets it as the
 * importer asked. (Not for longer: fmpy's Python hosts often leave their process-wide logger
 * proxy pointing at a callback that is gone, and a message sent there crashes the process.)
 * Nothing else changes: the values, the other statuses, the messages.
 * The library is loaded once per process with RTLD_LOCAL and never unloaded (a pythonfmu library
 * unloaded under live Python objects crashes the process at a later garbage collection).
 *
 * Exit and unloading. pythonfmu (0.7.0) keeps its interpreter state in a static shared_ptr, which
 * the C++ runtime destroys at exit, and resets the same pointer again in its library destructor,
 * which runs after that: a write into freed memory that corrupts the heap, so the process dies
 * in exit() (status 134 or 139, in the next free: the finaliser of scipy's libgfortran, of a
 * Python object). This layer releases that state itself, through pythonfmu's own
 * finalizePythonInterpreter, from a handler it registers after loading pythonfmu's library: the
 * handler runs when the importer unloads this library, or at exit before pythonfmu's statics die,
 * and pythonfmu's destructors then find the pointer empty. And in a host without Python
 * (libpython preloaded) this layer starts the interpreter itself, before pythonfmu's library,
 * as pythonfmu would but without its signal handlers: pythonfmu finalises only an interpreter it
 * started, and finalising one at exit, after the C++ extension modules Python loaded (numba's
 * LLVM, scipy's _uarray) have destroyed their statics, crashes too. The interpreter is never
 * finalised; the process exits as a Python process that never finalised does.
 *
 * Zero-copy inputs and outputs: a call into pythonfmu costs about 2 us (the GIL, a Python list of
 * references built and one back converted), several times the work of reading a few doubles.
 * While fmi2Instantiate runs (and fmi2Reset, which makes a new Python slave), the Python slave
 * hands this layer, through drilltwin_attach, the addresses of its input and output vectors
 * (numpy arrays it owns for its lifetime and never reallocates) and of its "outputs stale" flag.
 * fmi2GetReal of outputs then copies from the output vector, unless the flag is set (a
 * feedthrough component must recompute first: its Python does); fmi2SetReal of finite inputs
 * writes the input vector and sets the flag. Everything else, and any call naming a parameter
 * or a non-finite value (which the Python side rejects with its message), goes to pythonfmu.
 *
 * Build: gcc -shared -fPIC -O2 -I<fmpy>/c-code status_shim.c -o <ModelIdentifier>.so -ldl -pthread
 * (fmus/build.py does this at `drilltwin fmus build` time).
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <wchar.h>

#include "fmi2Functions.h"

#define PYTHONFMU_LIBRARY "libpythonfmu-export.so"

/* The functions taken from pythonfmu's library: the CS API but its two constant queries. */
#define FORWARDED(X)                                                                           \
    X(fmi2SetDebugLogging) X(fmi2Instantiate) X(fmi2FreeInstance) X(fmi2SetupExperiment)       \
    X(fmi2EnterInitializationMode) X(fmi2ExitInitializationMode) X(fmi2Terminate) X(fmi2Reset) \
    X(fmi2GetReal) X(fmi2GetInteger) X(fmi2GetBoolean) X(fmi2GetString)                        \
    X(fmi2SetReal) X(fmi2SetInteger) X(fmi2SetBoolean) X(fmi2SetString)                        \
    X(fmi2GetFMUstate) X(fmi2SetFMUstate) X(fmi2FreeFMUstate) X(fmi2SerializedFMUstateSize)   \
    X(fmi2SerializeFMUstate) X(fmi2DeSerializeFMUstate) X(fmi2GetDirectionalDerivative)        \
    X(fmi2SetRealInputDerivatives) X(fmi2GetRealOutputDerivatives) X(fmi2DoStep)               \
    X(fmi2CancelStep) X(fmi2GetStatus) X(fmi2GetRealStatus) X(fmi2GetIntegerStatus)            \
    X(fmi2GetBooleanStatus) X(fmi2GetStringStatus)

static struct {
#define FIELD(name) name##TYPE *name;
    FORWARDED(FIELD)
#undef FIELD
} lib;

#define PATH_SIZE 4096
static pthread_once_t loaded = PTHREAD_ONCE_INIT;

/* Start the process's Python interpreter unless it runs (see the head of this file). Without
 * libpython in the process there is nothing to start: loading pythonfmu's library then fails, and
 * fmi2Instantiate says why. */
static void start_python(void)
{
    int (*is_initialized)(void) = (int (*)(void))dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    void (*initialize)(int) = (void (*)(int))dlsym(RTLD_DEFAULT, "Py_InitializeEx");
    void *(*save_thread)(void) = (void *(*)(void))dlsym(RTLD_DEFAULT, "PyEval_SaveThread");
    void (*set_program_name)(const wchar_t *) = (void (*)(const wchar_t *))dlsym(RTLD_DEFAULT, "Py_SetProgramName");
    if (!is_initialized || !initialize || !save_thread || is_initialized())
        return;
    if (set_program_name) /* pythonfmu's choice: Python finds its home from PYTHONHOME or its build prefix */
        set_program_name(L"./PythonFMU");
    initialize(0); /* 0: the host keeps its signal handlers */
    save_thread(); /* release the GIL: pythonfmu takes it for every call */
}

/* The Python C API this layer uses, from the process's libpython (NULL without one). */
static struct {
    int (*gil_check)(void);   /* PyGILState_Check */
    void *(*occurred)(void);  /* PyErr_Occurred */
    void (*fetch)(void **, void **, void **);
    void (*restore)(void *, void *, void *);
} py;

static void resolve_python(void)
{
    py.gil_check = (int (*)(void))dlsym(RTLD_DEFAULT, "PyGILState_Check");
    py.occurred = (void *(*)(void))dlsym(RTLD_DEFAULT, "PyErr_Occurred");
    py.fetch = (void (*)(void **, void **, void **))dlsym(RTLD_DEFAULT, "PyErr_Fetch");
    py.restore = (void (*)(void *, void *, void *))dlsym(RTLD_DEFAULT, "PyErr_Restore");
    if (!py.occurred || !py.fetch || !py.restore)
        py.gil_check = NULL;
}

static void (*release_state)(void); /* pythonfmu's finalizePythonInterpreter */

static void release_pythonfmu_state(void)
{
    release_state();
}

static char load_error[PATH_SIZE + 512]; /* empty when pythonfmu's library is loaded and complete */

static void load(void)
{
    Dl_info self;
    char path[PATH_SIZE];
    if (!dladdr((void *)&load, &self) || !self.dli_fname) {
        snprintf(load_error, sizeof load_error, "drilltwin status shim: cannot find its own file");
        return;
    }
    const char *slash = strrchr(self.dli_fname, '/');
    int folder = slash ? (int)(slash - self.dli_fname + 1) : 0;
    snprintf(path, sizeof path, "%.*s%s", folder, self.dli_fname, PYTHONFMU_LIBRARY);
    start_python();
    resolve_python();
    void *handle = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!handle) {
        int n = snprintf(load_error, sizeof load_error, "drilltwin status shim: cannot load %s: %s", path, dlerror());
        if (!dlsym(RTLD_DEFAULT, "Py_IsInitialized") && n > 0 && (size_t)n < sizeof load_error)
            snprintf(load_error + n, sizeof load_error - n, " (no libpython in this process: preload it, e.g. "
                     "LD_PRELOAD; `drilltwin fmus env` prints what this machine needs)");
        return;
    }
#define RESOLVE(name)                                                                        \
    if (!(lib.name = (name##TYPE *)dlsym(handle, #name))) {                                  \
        snprintf(load_error, sizeof load_error, "drilltwin status shim: %s has no %s", path, #name); \
        return;                                                                              \
    }
    FORWARDED(RESOLVE)
#undef RESOLVE
    release_state = (void (*)(void))dlsym(handle, "finalizePythonInterpreter");
    if (release_state)
        atexit(release_pythonfmu_state); /* in a library: runs at its unloading, or at exit */
}

static fmi2Status not_fatal(fmi2Status status)
{
    return status == fmi2Fatal ? fmi2Error : status;
}

/* One instance: pythonfmu's, and the callbacks on either side of ours. */
typedef struct {
    fmi2Component inner;
    fmi2CallbackFunctions importer;  /* as the importer gave them */
    fmi2CallbackFunctions forwarded; /* what pythonfmu gets: our logger, this struct as environment */
    fmi2Boolean logging_on;          /* the importer's debug logging */
    /* the Python slave's vectors (drilltwin_attach); NULL: every call goes to pythonfmu */
    double *inputs, *outputs, *stale;
    fmi2ValueReference first_input, first_output; /* the references of inputs[0], outputs[0] */
    size_t n_inputs, n_outputs;
} Instance;

/* The instance whose fmi2Instantiate is running in this thread (its Python slave attaches to it). */
static __thread Instance *attaching;

/* Called by the Python slave while it is constructed: its inputs and outputs are the consecutive
 * references first_input.. and first_output.., stored in the two vectors. Returns 1 if attached. */
__attribute__((visibility("default"))) int drilltwin_attach(double *inputs, unsigned first_input, unsigned n_inputs, double *outputs,
                     unsigned first_output, unsigned n_outputs, double *stale)
{
    Instance *in = attaching;
    if (!in || !inputs || !outputs || !stale)
        return 0;
    in->inputs = inputs;
    in->first_input = first_input;
    in->n_inputs = n_inputs;
    in->outputs = outputs;
    in->first_output = first_output;
    in->n_outputs = n_outputs;
    in->stale = stale;
    return 1;
}

#define INNER(c) (((Instance *)(c))->inner)

/* pythonfmu delivers the messages its Python slave queued at the end of each call, but not after
 * constructing the slave (fmi2Instantiate, fmi2Reset): those wait for the next call. And
 * pythonfmu (<= 0.7.0) destroys an instance's logger before the instance, whose destructor then
 * hands the messages still queued to the freed logger, a call through a dangling vtable (an
 * importer that frees an instance it never initialised crashes). A read of no variables right
 * after construction delivers them. */
static void deliver_log(const Instance *in)
{
    fmi2Real none;
    lib.fmi2GetReal(in->inner, NULL, 0, &none);
}

/* pythonfmu passes each message as the format with no arguments, and so does this. */
static void log_fatal_as_error(fmi2ComponentEnvironment env, fmi2String instance_name, fmi2Status status,
                               fmi2String category, fmi2String message, ...)
{
    const Instance *in = env;
    if (status == fmi2OK && !in->logging_on)
        return;
    if (status == fmi2Fatal) {
        status = fmi2Error;
        if (!category || !*category || !strcmp(category, "logStatusFatal"))
            category = "logStatusError";
    }
    /* pythonfmu logs while a Python exception is pending (handle_py_exception delivers the queued
     * messages before it fetches the exception), and an importer's logger may be Python code
     * (fmpy's), which must not run with one pending: set it aside for the call. */
    void *type = NULL, *value = NULL, *traceback = NULL;
    int pending = py.gil_check && py.gil_check() && py.occurred();
    if (pending)
        py.fetch(&type, &value, &traceback);
    in->importer.logger(in->importer.componentEnvironment, instance_name, status, category, message);
    if (pending)
        py.restore(type, value, traceback);
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    if (!functions || !functions->logger)
        return NULL;
    pthread_once(&loaded, load);
    if (load_error[0]) {
        functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError", load_error);
        return NULL;
    }
    Instance *in = calloc(1, sizeof *in);
    if (!in)
        return NULL;
    in->importer = *functions;
    in->forwarded = *functions;
    in->forwarded.logger = log_fatal_as_error;
    in->forwarded.stepFinished = NULL; /* pythonfmu never steps asynchronously */
    in->forwarded.componentEnvironment = in;
    in->logging_on = loggingOn;
    attaching = in;
    in->inner = lib.fmi2Instantiate(instanceName, fmuType, fmuGUID, fmuResourceLocation, &in->forwarded,
                                    visible, fmi2True); /* see the head of this file */
    attaching = NULL;
    if (!in->inner) {
        free(in);
        return NULL;
    }
    deliver_log(in);
    if (!loggingOn)
        lib.fmi2SetDebugLogging(in->inner, fmi2False, 0, NULL);
    return in;
}

void fmi2FreeInstance(fmi2Component c)
{
    if (!c)
        return;
    Instance *in = c;
    in->inputs = in->outputs = in->stale = NULL; /* they die with the Python slave */
    lib.fmi2FreeInstance(in->inner);
    free(c);
}

#define FORWARD(name, params, ...) \
    fmi2Status name params { return not_fatal(lib.name(INNER(c), __VA_ARGS__)); }
#define FORWARD_C(name) \
    fmi2Status name(fmi2Component c) { return not_fatal(lib.name(INNER(c))); }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t n, const fmi2String categories[])
{
    Instance *in = c;
    in->logging_on = loggingOn;
    return not_fatal(lib.fmi2SetDebugLogging(in->inner, loggingOn, n, categories));
}
FORWARD(fmi2SetupExperiment, (fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                              fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime),
        toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime)
FORWARD_C(fmi2EnterInitializationMode)
FORWARD_C(fmi2ExitInitializationMode)
FORWARD_C(fmi2Terminate)
/* pythonfmu's reset constructs a new Python slave: the old one's vectors go with it, the new one
 * attaches (or, if it does not, every call goes to pythonfmu). */
fmi2Status fmi2Reset(fmi2Component c)
{
    Instance *in = c;
    in->inputs = in->outputs = in->stale = NULL;
    attaching = in;
    fmi2Status status = lib.fmi2Reset(in->inner);
    attaching = NULL;
    if (status <= fmi2Warning)
        deliver_log(in);
    return not_fatal(status);
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[])
{
    const Instance *in = c;
    if (in->outputs && *in->stale == 0.0) {
        size_t i = 0;
        for (; i < n; i++) {
            fmi2ValueReference k = vr[i] - in->first_output; /* below the first wraps to a large k */
            if (k >= in->n_outputs)
                break;
            value[i] = in->outputs[k];
        }
        if (i == n)
            return fmi2OK;
    }
    return not_fatal(lib.fmi2GetReal(in->inner, vr, n, value));
}
FORWARD(fmi2GetInteger, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer value[]), vr, n, value)
FORWARD(fmi2GetBoolean, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean value[]), vr, n, value)
FORWARD(fmi2GetString, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String value[]), vr, n, value)
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[])
{
    const Instance *in = c;
    if (in->inputs) {
        size_t i = 0;
        for (; i < n; i++)
            if ((fmi2ValueReference)(vr[i] - in->first_input) >= in->n_inputs || !isfinite(value[i]))
                break;
        if (i == n) {
            for (i = 0; i < n; i++)
                in->inputs[vr[i] - in->first_input] = value[i];
            *in->stale = 1.0;
            return fmi2OK;
        }
    }
    return not_fatal(lib.fmi2SetReal(in->inner, vr, n, value));
}
FORWARD(fmi2SetInteger, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer value[]),
        vr, n, value)
FORWARD(fmi2SetBoolean, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean value[]),
        vr, n, value)
FORWARD(fmi2SetString, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String value[]),
        vr, n, value)

FORWARD(fmi2GetFMUstate, (fmi2Component c, fmi2FMUstate *state), state)
FORWARD(fmi2SetFMUstate, (fmi2Component c, fmi2FMUstate state), state)
FORWARD(fmi2FreeFMUstate, (fmi2Component c, fmi2FMUstate *state), state)
FORWARD(fmi2SerializedFMUstateSize, (fmi2Component c, fmi2FMUstate state, size_t *size), state, size)
FORWARD(fmi2SerializeFMUstate, (fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size),
        state, bytes, size)
FORWARD(fmi2DeSerializeFMUstate, (fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state),
        bytes, size, state)

FORWARD(fmi2GetDirectionalDerivative, (fmi2Component c, const fmi2ValueReference unknown[], size_t n_unknown,
                                       const fmi2ValueReference known[], size_t n_known,
                                       const fmi2Real d_known[], fmi2Real d_unknown[]),
        unknown, n_unknown, known, n_known, d_known, d_unknown)
FORWARD(fmi2SetRealInputDerivatives, (fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                      const fmi2Integer order[], const fmi2Real value[]),
        vr, n, order, value)
FORWARD(fmi2GetRealOutputDerivatives, (fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], fmi2Real value[]),
        vr, n, order, value)

FORWARD(fmi2DoStep, (fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetFMUStatePriorToCurrentPoint),
        t, h, noSetFMUStatePriorToCurrentPoint)
FORWARD_C(fmi2CancelStep)
FORWARD(fmi2GetStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Status *value), s, value)
FORWARD(fmi2GetRealStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Real *value), s, value)
FORWARD(fmi2GetIntegerStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Integer *value), s, value)
FORWARD(fmi2GetBooleanStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value), s, value)
FORWARD(fmi2GetStringStatus, (fmi2Component c, const fmi2StatusKind s, fmi2String *value), s, value)
