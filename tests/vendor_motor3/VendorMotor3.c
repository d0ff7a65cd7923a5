/* A "vendor" DC gear motor as an FMI 3.0 FMU, hand-written in C (as Dymola or OpenModelica would
 * export one), deliberately unlike both drilltwin's motor and the FMI 2.0 test motor in its
 * variable names; speed output in rpm, load torque braking-positive.
 *
 * The same binary exports the Co-Simulation and the Model Exchange functions; the
 * modelDescription.xml of each build declares one of them (tests/vendor_motor3/build.py).
 *
 * Equations (those of fmus/physics/motor.py, with tau = -LoadTorque):
 *     L_a di/dt               = Voltage - R_a i - K_m GearRatio w
 *     J_m GearRatio^2 dw/dt   = GearEfficiency GearRatio (K_m i - B_m GearRatio w) - LoadTorque
 *     dphi/dt                 = w
 * w [rad/s], phi [rad]: output-shaft speed and angle; SpeedRpm = w 30/pi.
 */

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

#define TOKEN "{3b0d6c52-8f0e-4a3e-b1c4-7a9e2f5d0c13}"
#define INTERNAL_STEP 5e-5 /* [s] the co-simulation interface's fixed RK4 step */
#define N_STATES 3

/* Value references: as in modelDescription.xml. */
enum {
    VR_TIME, VR_FIRST = VR_TIME,                     /* the independent variable */
    VR_VOLTAGE, VR_LOAD_TORQUE,                      /* inputs */
    VR_SPEED_RPM, VR_SHAFT_ANGLE, VR_CURRENT,        /* outputs */
    VR_I, VR_W, VR_PHI,                              /* states */
    VR_DER_I, VR_DER_W, VR_DER_PHI,                  /* their derivatives */
    VR_RA, VR_LA, VR_KM, VR_JM, VR_BM, VR_GEAR, VR_EFF, /* parameters */
    VR_END
};
#define N_VR (VR_END - VR_FIRST)
#define AT(m, vr) ((m)->r[(vr) - VR_FIRST])

static const fmi3Float64 START[N_VR] = {
    0.0,
    0.0, 0.0,
    0.0, 0.0, 0.0,
    0.0, 0.0, 0.0,
    0.0, 0.0, 0.0,
    /* the vendor's own defaults, unlike drilltwin's */
    1.5, 1.5e-3, 0.03, 2e-5, 0.0, 30.0, 0.85,
};

typedef enum { INSTANTIATED, INITIALIZING, STEPPING, EVENT_MODE, CONTINUOUS_MODE, TERMINATED } Mode;

typedef struct {
    fmi3Float64 r[N_VR];
    fmi3Float64 time;
    Mode mode;
    int model_exchange;
    fmi3Boolean logging;
    fmi3InstanceEnvironment environment;
    fmi3LogMessageCallback log;
} Motor;

static void say(const Motor *m, fmi3Status status, const char *fmt, ...)
{
    char text[512];
    va_list ap;
    if (!m->log || (status == fmi3OK && !m->logging))
        return;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    m->log(m->environment, status, status == fmi3OK ? "logAll" : "logStatusError", text);
}

static void outputs(Motor *m)
{
    AT(m, VR_SPEED_RPM) = AT(m, VR_W) * 30.0 / M_PI;
    AT(m, VR_SHAFT_ANGLE) = AT(m, VR_PHI);
    AT(m, VR_CURRENT) = AT(m, VR_I);
}

static void derivatives(const Motor *m, const fmi3Float64 x[N_STATES], fmi3Float64 dx[N_STATES])
{
    fmi3Float64 gear = AT(m, VR_GEAR);
    fmi3Float64 w_rotor = gear * x[1];
    dx[0] = (AT(m, VR_VOLTAGE) - AT(m, VR_RA) * x[0] - AT(m, VR_KM) * w_rotor) / AT(m, VR_LA);
    dx[1] = (AT(m, VR_EFF) * gear * (AT(m, VR_KM) * x[0] - AT(m, VR_BM) * w_rotor) - AT(m, VR_LOAD_TORQUE))
            / (AT(m, VR_JM) * gear * gear);
    dx[2] = x[1];
}

static void update_derivatives(Motor *m)
{
    derivatives(m, &AT(m, VR_I), &AT(m, VR_DER_I));
}

static fmi3Status check_parameters(Motor *m)
{
    static const struct { int vr; const char *name; } positive[] = {
        {VR_RA, "R_a"}, {VR_LA, "L_a"}, {VR_KM, "K_m"}, {VR_JM, "J_m"}, {VR_GEAR, "GearRatio"}, {VR_EFF, "GearEfficiency"},
    };
    size_t k;
    for (k = 0; k < sizeof positive / sizeof positive[0]; k++)
        if (!(AT(m, positive[k].vr) > 0.0)) {
            say(m, fmi3Error, "parameter %s must be positive, got %g", positive[k].name, AT(m, positive[k].vr));
            return fmi3Error;
        }
    if (!(AT(m, VR_BM) >= 0.0) || !(AT(m, VR_EFF) <= 1.0)) {
        say(m, fmi3Error, "B_m must be >= 0 and GearEfficiency <= 1");
        return fmi3Error;
    }
    return fmi3OK;
}

#define UNSUPPORTED(what) do { say((Motor *)instance, fmi3Error, "%s is not supported by this FMU", what); \
                               return fmi3Error; } while (0)

/* ---- common functions ------------------------------------------------------------------ */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    (void)nCategories; (void)categories;
    ((Motor *)instance)->logging = loggingOn;
    return fmi3OK;
}

static fmi3Instance instantiate(fmi3String instanceName, fmi3String token, int model_exchange, fmi3Boolean loggingOn,
                                fmi3InstanceEnvironment environment, fmi3LogMessageCallback log)
{
    Motor *m;
    (void)instanceName;
    if (!token || strcmp(token, TOKEN) != 0) {
        if (log)
            log(environment, fmi3Error, "logStatusError", "wrong instantiationToken");
        return NULL;
    }
    m = (Motor *)calloc(1, sizeof(Motor));
    if (!m)
        return NULL;
    memcpy(m->r, START, sizeof START);
    m->mode = INSTANTIATED;
    m->model_exchange = model_exchange;
    m->logging = loggingOn;
    m->environment = environment;
    m->log = log;
    outputs(m);
    return m;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage)
{
    (void)resourcePath; (void)visible;
    return instantiate(instanceName, instantiationToken, 1, loggingOn, instanceEnvironment, logMessage);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    (void)resourcePath; (void)visible; (void)earlyReturnAllowed; (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables; (void)intermediateUpdate;
    if (eventModeUsed) {
        if (logMessage)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError", "event mode is not supported");
        return NULL;
    }
    return instantiate(instanceName, instantiationToken, 0, loggingOn, instanceEnvironment, logMessage);
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError", "scheduled execution is not supported");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) { free(instance); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    Motor *m = (Motor *)instance;
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    m->time = startTime;
    m->mode = INITIALIZING;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    Motor *m = (Motor *)instance;
    if (check_parameters(m) != fmi3OK)
        return fmi3Error;
    update_derivatives(m);
    outputs(m);
    m->mode = m->model_exchange ? EVENT_MODE : STEPPING;
    return fmi3OK;
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance)
{
    ((Motor *)instance)->mode = EVENT_MODE;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    ((Motor *)instance)->mode = TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance)
{
    Motor *m = (Motor *)instance;
    memcpy(m->r, START, sizeof START);
    m->time = 0.0;
    m->mode = INSTANTIATED;
    outputs(m);
    return fmi3OK;
}

/* ---- values ------------------------------------------------------------------------------ */

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          fmi3Float64 values[], size_t nValues)
{
    Motor *m = (Motor *)instance;
    size_t k;
    if (nValues != nValueReferences) {
        say(m, fmi3Error, "fmi3GetFloat64: %zu values for %zu scalar variables", nValues, nValueReferences);
        return fmi3Error;
    }
    for (k = 0; k < nValueReferences; k++) {
        if (valueReferences[k] < VR_FIRST || valueReferences[k] >= VR_END) {
            say(m, fmi3Error, "fmi3GetFloat64: no variable with value reference %u", valueReferences[k]);
            return fmi3Error;
        }
        values[k] = valueReferences[k] == VR_TIME ? m->time : AT(m, valueReferences[k]);
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          const fmi3Float64 values[], size_t nValues)
{
    Motor *m = (Motor *)instance;
    size_t k;
    if (nValues != nValueReferences) {
        say(m, fmi3Error, "fmi3SetFloat64: %zu values for %zu scalar variables", nValues, nValueReferences);
        return fmi3Error;
    }
    for (k = 0; k < nValueReferences; k++) {
        fmi3ValueReference v = valueReferences[k];
        int settable = v == VR_VOLTAGE || v == VR_LOAD_TORQUE
                       || (((v >= VR_RA && v < VR_END) || v == VR_I || v == VR_W || v == VR_PHI)
                           && (m->mode == INSTANTIATED || m->mode == INITIALIZING));
        if (v < VR_FIRST || v >= VR_END || !settable) {
            say(m, fmi3Error, "fmi3SetFloat64: value reference %u cannot be set now", v);
            return fmi3Error;
        }
        AT(m, v) = values[k];
    }
    if (m->model_exchange)
        update_derivatives(m);
    return fmi3OK;
}

/* Only Float64 variables: the other types' calls accept no references. */
#define NO_VARIABLES(name, type, constness)                                                                     \
    fmi3Status name(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, \
                    constness type values[], size_t nValues)                                                   \
    {                                                                                                          \
        (void)valueReferences; (void)values; (void)nValues;                                                    \
        if (nValueReferences == 0)                                                                             \
            return fmi3OK;                                                                                     \
        UNSUPPORTED(#name " (this FMU has Float64 variables only)");                                           \
    }

NO_VARIABLES(fmi3GetFloat32, fmi3Float32, )
NO_VARIABLES(fmi3GetInt8, fmi3Int8, )
NO_VARIABLES(fmi3GetUInt8, fmi3UInt8, )
NO_VARIABLES(fmi3GetInt16, fmi3Int16, )
NO_VARIABLES(fmi3GetUInt16, fmi3UInt16, )
NO_VARIABLES(fmi3GetInt32, fmi3Int32, )
NO_VARIABLES(fmi3GetUInt32, fmi3UInt32, )
NO_VARIABLES(fmi3GetInt64, fmi3Int64, )
NO_VARIABLES(fmi3GetUInt64, fmi3UInt64, )
NO_VARIABLES(fmi3GetBoolean, fmi3Boolean, )
NO_VARIABLES(fmi3GetString, fmi3String, )
NO_VARIABLES(fmi3SetFloat32, fmi3Float32, const)
NO_VARIABLES(fmi3SetInt8, fmi3Int8, const)
NO_VARIABLES(fmi3SetUInt8, fmi3UInt8, const)
NO_VARIABLES(fmi3SetInt16, fmi3Int16, const)
NO_VARIABLES(fmi3SetUInt16, fmi3UInt16, const)
NO_VARIABLES(fmi3SetInt32, fmi3Int32, const)
NO_VARIABLES(fmi3SetUInt32, fmi3UInt32, const)
NO_VARIABLES(fmi3SetInt64, fmi3Int64, const)
NO_VARIABLES(fmi3SetUInt64, fmi3UInt64, const)
NO_VARIABLES(fmi3SetBoolean, fmi3Boolean, const)
NO_VARIABLES(fmi3SetString, fmi3String, const)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues)
{ (void)valueReferences; (void)nValueReferences; (void)valueSizes; (void)values; (void)nValues; UNSUPPORTED("fmi3GetBinary"); }
fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues)
{ (void)valueReferences; (void)nValueReferences; (void)valueSizes; (void)values; (void)nValues; UNSUPPORTED("fmi3SetBinary"); }
fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        fmi3Clock values[])
{ (void)valueReferences; (void)nValueReferences; (void)values; UNSUPPORTED("fmi3GetClock"); }
fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        const fmi3Clock values[])
{ (void)valueReferences; (void)nValueReferences; (void)values; UNSUPPORTED("fmi3SetClock"); }

/* ---- what this FMU does not provide --------------------------------------------------------- */

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies)
{ (void)valueReference; (void)nDependencies; UNSUPPORTED("fmi3GetNumberOfVariableDependencies"); }
fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies)
{
    (void)dependent; (void)elementIndicesOfDependent; (void)independents; (void)elementIndicesOfIndependents;
    (void)dependencyKinds; (void)nDependencies;
    UNSUPPORTED("fmi3GetVariableDependencies");
}
fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{ (void)FMUState; UNSUPPORTED("fmi3GetFMUState (canGetAndSetFMUState=\"false\")"); }
fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState)
{ (void)FMUState; UNSUPPORTED("fmi3SetFMUState (canGetAndSetFMUState=\"false\")"); }
fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{ (void)FMUState; UNSUPPORTED("fmi3FreeFMUState (canGetAndSetFMUState=\"false\")"); }
fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size)
{ (void)FMUState; (void)size; UNSUPPORTED("fmi3SerializedFMUStateSize"); }
fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[], size_t size)
{ (void)FMUState; (void)serializedState; (void)size; UNSUPPORTED("fmi3SerializeFMUState"); }
fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState)
{ (void)serializedState; (void)size; (void)FMUState; UNSUPPORTED("fmi3DeserializeFMUState"); }
fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity;
    (void)nSensitivity;
    UNSUPPORTED("fmi3GetDirectionalDerivative");
}
fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity;
    (void)nSensitivity;
    UNSUPPORTED("fmi3GetAdjointDerivative");
}
fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) { UNSUPPORTED("fmi3EnterConfigurationMode"); }
fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) { UNSUPPORTED("fmi3ExitConfigurationMode"); }
fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[])
{ (void)valueReferences; (void)nValueReferences; (void)intervals; (void)qualifiers; UNSUPPORTED("clocks"); }
fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[])
{ (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions; (void)qualifiers; UNSUPPORTED("clocks"); }
fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, fmi3Float64 shifts[])
{ (void)valueReferences; (void)nValueReferences; (void)shifts; UNSUPPORTED("clocks"); }
fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[])
{ (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions; UNSUPPORTED("clocks"); }
fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, const fmi3Float64 intervals[])
{ (void)valueReferences; (void)nValueReferences; (void)intervals; UNSUPPORTED("clocks"); }
fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{ (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions; UNSUPPORTED("clocks"); }
fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, const fmi3Float64 shifts[])
{ (void)valueReferences; (void)nValueReferences; (void)shifts; UNSUPPORTED("clocks"); }
fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{ (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions; UNSUPPORTED("clocks"); }
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) { (void)instance; return fmi3OK; }
fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues)
{ (void)valueReferences; (void)nValueReferences; (void)orders; (void)values; (void)nValues; UNSUPPORTED("fmi3GetOutputDerivatives"); }
fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime)
{ (void)clockReference; (void)activationTime; UNSUPPORTED("scheduled execution"); }

/* ---- Model Exchange ------------------------------------------------------------------------ */

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime)
{
    (void)instance;
    /* no discrete states, no time or state events */
    *discreteStatesNeedUpdate = fmi3False;
    *terminateSimulation = fmi3False;
    *nominalsOfContinuousStatesChanged = fmi3False;
    *valuesOfContinuousStatesChanged = fmi3False;
    *nextEventTimeDefined = fmi3False;
    *nextEventTime = 0.0;
    return fmi3OK;
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance)
{
    ((Motor *)instance)->mode = CONTINUOUS_MODE;
    return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation)
{
    (void)instance; (void)noSetFMUStatePriorToCurrentPoint;
    *enterEventMode = fmi3False;
    *terminateSimulation = fmi3False;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time)
{
    ((Motor *)instance)->time = time;
    return fmi3OK;
}

static fmi3Status check_states(Motor *m, const char *what, size_t n)
{
    if (n == N_STATES)
        return fmi3OK;
    say(m, fmi3Error, "%s: expected %d states, got %zu", what, N_STATES, n);
    return fmi3Error;
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[], size_t nContinuousStates)
{
    Motor *m = (Motor *)instance;
    if (check_states(m, "fmi3SetContinuousStates", nContinuousStates) != fmi3OK)
        return fmi3Error;
    memcpy(&AT(m, VR_I), continuousStates, N_STATES * sizeof(fmi3Float64));
    update_derivatives(m);
    outputs(m);
    return fmi3OK;
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives_[], size_t nContinuousStates)
{
    Motor *m = (Motor *)instance;
    if (check_states(m, "fmi3GetContinuousStateDerivatives", nContinuousStates) != fmi3OK)
        return fmi3Error;
    derivatives(m, &AT(m, VR_I), derivatives_);
    return fmi3OK;
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators)
{
    (void)eventIndicators;
    if (nEventIndicators == 0)
        return fmi3OK;
    UNSUPPORTED("event indicators (this FMU has none)");
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates)
{
    Motor *m = (Motor *)instance;
    if (check_states(m, "fmi3GetContinuousStates", nContinuousStates) != fmi3OK)
        return fmi3Error;
    memcpy(continuousStates, &AT(m, VR_I), N_STATES * sizeof(fmi3Float64));
    return fmi3OK;
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[], size_t nContinuousStates)
{
    size_t k;
    (void)instance;
    for (k = 0; k < nContinuousStates; k++)
        nominals[k] = 1.0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators)
{
    (void)instance;
    *nEventIndicators = 0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates)
{
    (void)instance;
    *nContinuousStates = N_STATES;
    return fmi3OK;
}

/* ---- Co-Simulation ------------------------------------------------------------------------- */

fmi3Status fmi3EnterStepMode(fmi3Instance instance)
{
    ((Motor *)instance)->mode = STEPPING;
    return fmi3OK;
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    Motor *m = (Motor *)instance;
    fmi3Float64 *x = &AT(m, VR_I);
    fmi3Float64 k1[N_STATES], k2[N_STATES], k3[N_STATES], k4[N_STATES], y[N_STATES];
    fmi3Float64 h = communicationStepSize, dt;
    int n, s, j;
    (void)noSetFMUStatePriorToCurrentPoint;
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = m->time;
    if (m->mode != STEPPING) {
        say(m, fmi3Error, "fmi3DoStep called outside step mode");
        return fmi3Error;
    }
    if (!(h > 0.0)) {
        say(m, fmi3Error, "fmi3DoStep: step size must be positive, got %g", h);
        return fmi3Error;
    }
    /* inputs held over the step, fixed-step classical RK4 */
    n = (int)ceil(h / INTERNAL_STEP - 1e-9);
    dt = h / n;
    for (s = 0; s < n; s++) {
        derivatives(m, x, k1);
        for (j = 0; j < N_STATES; j++) y[j] = x[j] + 0.5 * dt * k1[j];
        derivatives(m, y, k2);
        for (j = 0; j < N_STATES; j++) y[j] = x[j] + 0.5 * dt * k2[j];
        derivatives(m, y, k3);
        for (j = 0; j < N_STATES; j++) y[j] = x[j] + dt * k3[j];
        derivatives(m, y, k4);
        for (j = 0; j < N_STATES; j++) x[j] += dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
    }
    for (j = 0; j < N_STATES; j++)
        if (!isfinite(x[j])) {
            say(m, fmi3Error, "state diverged at t = %g s", currentCommunicationPoint + h);
            return fmi3Error;
        }
    m->time = currentCommunicationPoint + h;
    *lastSuccessfulTime = m->time;
    update_derivatives(m);
    outputs(m);
    return fmi3OK;
}
