/*
 * FMI 3.0 co-simulation shim for pythonfmu3 FMUs (fmu_build/fmi3.py builds it).
 *
 * pythonfmu3's binary returns fmi3OK for every call whose Python method did not raise, drops
 * fmi3EnterInitializationMode's startTime and never returns early from fmi3DoStep. This
 * library is the FMU's binary; pythonfmu3's is shipped beside it under a soname unique to the
 * build (SHIM_INNER_SONAME) and linked as its dependency, so every FMI function the shim does
 * not define is pythonfmu3's own (a host's dlsym searches the shim, then its dependencies).
 * The shim defines the calls whose status or arguments it must change, and keeps its own
 * record per instance (looked up by pythonfmu3's instance pointer, which hosts receive):
 *
 *   - it hands pythonfmu3 its own logger, remembers the worst status logged during a call
 *     and returns max(pythonfmu3's status, logged status): a refusal logged at error is
 *     fmi3Error for the host;
 *   - it refuses an instantiationToken other than the FMU's (SHIM_TOKEN);
 *   - it passes startTime and earlyReturnAllowed to the Python adapter
 *     (cmmg_fmu/fmu/fmi3_adapter.py) through value references outside the modelDescription,
 *     and reads back where a doStep ended, which it returns as lastSuccessfulTime with
 *     earlyReturn = (that end < currentCommunicationPoint + communicationStepSize).
 *
 * The FMI 3.0 headers come from pythonfmu3's sources (-I .../pythonfmu-export/src/fmi).
 */

#define _GNU_SOURCE

#include <dlfcn.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"

#ifndef SHIM_INNER_SONAME
#error "SHIM_INNER_SONAME (soname of the wrapped pythonfmu3 library) must be defined"
#endif
#ifndef SHIM_TOKEN
#error "SHIM_TOKEN (the modelDescription's instantiationToken) must be defined"
#endif

/* The adapter's value references (cmmg_fmu/fmu/fmi3_adapter.py: START_TIME, ...). */
#define VR_START_TIME 0x7FFFFF00u
#define VR_EARLY_RETURN 0x7FFFFF01u
#define VR_STEP_END 0x7FFFFF02u

/* ---- pythonfmu3's functions --------------------------------------------------------------- */

typedef struct {
    fmi3InstantiateCoSimulationTYPE *InstantiateCoSimulation;
    fmi3FreeInstanceTYPE *FreeInstance;
    fmi3EnterInitializationModeTYPE *EnterInitializationMode;
    fmi3ExitInitializationModeTYPE *ExitInitializationMode;
    fmi3TerminateTYPE *Terminate;
    fmi3ResetTYPE *Reset;
    fmi3DoStepTYPE *DoStep;
    fmi3GetFloat64TYPE *GetFloat64;
    fmi3SetFloat64TYPE *SetFloat64;
    fmi3GetInt32TYPE *GetInt32;
    fmi3SetInt32TYPE *SetInt32;
    fmi3GetBooleanTYPE *GetBoolean;
    fmi3SetBooleanTYPE *SetBoolean;
    fmi3GetFMUStateTYPE *GetFMUState;
    fmi3SetFMUStateTYPE *SetFMUState;
    fmi3FreeFMUStateTYPE *FreeFMUState;
    fmi3SerializedFMUStateSizeTYPE *SerializedFMUStateSize;
    fmi3SerializeFMUStateTYPE *SerializeFMUState;
    fmi3DeserializeFMUStateTYPE *DeserializeFMUState;
} Inner;

static Inner inner;
static pthread_once_t inner_once = PTHREAD_ONCE_INIT;
static int inner_loaded = 0;

static void *inner_symbol(void *handle, const char *name, int *ok)
{
    void *symbol = dlsym(handle, name);
    if (symbol == NULL) *ok = 0;
    return symbol;
}

static void load_inner(void)
{
    /* Loaded already as the shim's dependency: RTLD_NOLOAD finds it by its soname, and dlsym
     * on its handle finds its own definitions before the shim's. */
    void *handle = dlopen(SHIM_INNER_SONAME, RTLD_NOW | RTLD_LOCAL | RTLD_NOLOAD);
    int ok = handle != NULL;
    if (!ok) return;
#define LOAD(field) inner.field = inner_symbol(handle, "fmi3" #field, &ok)
    LOAD(InstantiateCoSimulation);
    LOAD(FreeInstance);
    LOAD(EnterInitializationMode);
    LOAD(ExitInitializationMode);
    LOAD(Terminate);
    LOAD(Reset);
    LOAD(DoStep);
    LOAD(GetFloat64);
    LOAD(SetFloat64);
    LOAD(GetInt32);
    LOAD(SetInt32);
    LOAD(GetBoolean);
    LOAD(SetBoolean);
    LOAD(GetFMUState);
    LOAD(SetFMUState);
    LOAD(FreeFMUState);
    LOAD(SerializedFMUStateSize);
    LOAD(SerializeFMUState);
    LOAD(DeserializeFMUState);
#undef LOAD
    inner_loaded = ok;
}

/* ---- One record per instance ------------------------------------------------------------- */

typedef struct Record {
    fmi3Instance instance; /* pythonfmu3's, which the host holds */
    fmi3InstanceEnvironment environment;
    fmi3LogMessageCallback logMessage;
    fmi3Boolean earlyReturnAllowed;
    fmi3Status logged; /* the worst status logged during the current call */
    int errorState; /* an fmi3Error since the last reset or restored state */
    int broken; /* an fmi3Fatal: pythonfmu3's instance is unusable */
    fmi3FMUState *states; /* the states pythonfmu3 made for this instance and not yet freed */
    size_t nStates, capacity;
    struct Record *next;
} Record;

static Record *records = NULL;
static pthread_mutex_t records_lock = PTHREAD_MUTEX_INITIALIZER;

static Record *find(fmi3Instance instance)
{
    pthread_mutex_lock(&records_lock);
    Record *r = records;
    while (r != NULL && r->instance != instance) r = r->next;
    pthread_mutex_unlock(&records_lock);
    return r;
}

static void forget(Record *gone)
{
    pthread_mutex_lock(&records_lock);
    for (Record **r = &records; *r != NULL; r = &(*r)->next) {
        if (*r == gone) {
            *r = gone->next;
            break;
        }
    }
    pthread_mutex_unlock(&records_lock);
    free(gone->states);
    free(gone);
}

static void shim_logger(fmi3InstanceEnvironment environment, fmi3Status status,
                        fmi3String category, fmi3String message)
{
    Record *r = environment;
    if (status > r->logged) r->logged = status;
    if (r->logMessage != NULL) r->logMessage(r->environment, status, category, message);
}

static fmi3Status worse(fmi3Status a, fmi3Status b) { return a > b ? a : b; }

static fmi3Status free_state(Record *r, fmi3FMUState *state);

enum { REFUSED_IN_ERROR_STATE = 0, ALLOWED_IN_ERROR_STATE = 1 };

/* Nonzero if the call may go to pythonfmu3; logs why not otherwise. After an fmi3Error
 * only inquiries, FMU states and fmi3Reset are allowed (as the FMI 2.0 shim does); after
 * fmi3Fatal (an exception in the Python slave) nothing is. */
static int enter(Record *r, const char *function, int allowedInErrorState)
{
    const char *why = NULL;
    if (r->broken)
        why = "an earlier call ended with fmi3Fatal; only fmi3FreeInstance is possible";
    else if (r->errorState && !allowedInErrorState)
        why = "the instance is in the error state after an earlier fmi3Error; call fmi3Reset "
              "or restore a state with fmi3SetFMUState";
    if (why == NULL) {
        r->logged = fmi3OK;
        return 1;
    }
    char message[256];
    snprintf(message, sizeof message, "%s refused: %s", function, why);
    if (r->logMessage != NULL)
        r->logMessage(r->environment, fmi3Error, "logStatusError", message);
    return 0;
}

/* What the host gets: pythonfmu3's status or the worst logged, and the error state kept. */
static fmi3Status leave(Record *r, fmi3Status returned)
{
    if (returned == fmi3Fatal) r->broken = 1;
    fmi3Status status = worse(returned, r->logged);
    if (status >= fmi3Error) r->errorState = 1;
    return status;
}

/* A call on an instance the shim does not know (freed, or never ours) is an error. */
#define BEGIN(instance, allowed)                                                            \
    Record *r = find(instance);                                                             \
    if (r == NULL || !inner_loaded) return fmi3Error;                                       \
    if (!enter(r, __func__, (allowed))) return fmi3Error

/* The call first, then what it logged (a function's arguments have no order). */
#define END(status)                                                                         \
    do {                                                                                    \
        fmi3Status returned_ = (status);                                                    \
        return leave(r, returned_);                                                         \
    } while (0)

static fmi3Status set_adapter_value(Record *r, fmi3ValueReference vr, fmi3Float64 value)
{
    return inner.SetFloat64(r->instance, &vr, 1, &value, 1);
}

/* ---- The calls the shim changes ------------------------------------------------------------ */

FMI3_Export fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
    fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
    size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate)
{
    pthread_once(&inner_once, load_inner);
    if (instantiationToken == NULL || strcmp(instantiationToken, SHIM_TOKEN) != 0) {
        /* pythonfmu3 does not check it: an FMU unpacked over another's would run its code */
        if (logMessage != NULL)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                       "fmi3InstantiateCoSimulation refused: the instantiationToken is not "
                       "this FMU's " SHIM_TOKEN);
        return NULL;
    }
    if (!inner_loaded) {
        if (logMessage != NULL)
            logMessage(instanceEnvironment, fmi3Fatal, "logStatusFatal",
                       "the FMU's shim cannot find its pythonfmu3 library " SHIM_INNER_SONAME);
        return NULL;
    }
    Record *r = calloc(1, sizeof *r);
    if (r == NULL) return NULL;
    r->environment = instanceEnvironment;
    r->logMessage = logMessage;
    r->earlyReturnAllowed = earlyReturnAllowed;
    r->instance = inner.InstantiateCoSimulation(
        instanceName, instantiationToken, resourcePath, visible, loggingOn, eventModeUsed,
        earlyReturnAllowed, requiredIntermediateVariables, nRequiredIntermediateVariables, r,
        shim_logger, intermediateUpdate);
    if (r->instance == NULL || r->logged >= fmi3Error) {
        if (r->instance != NULL) inner.FreeInstance(r->instance);
        free(r);
        return NULL;
    }
    if (set_adapter_value(r, VR_EARLY_RETURN, earlyReturnAllowed ? 1.0 : 0.0) != fmi3OK) {
        inner.FreeInstance(r->instance);
        free(r);
        return NULL;
    }
    pthread_mutex_lock(&records_lock);
    r->next = records;
    records = r;
    pthread_mutex_unlock(&records_lock);
    return r->instance;
}

FMI3_Export void fmi3FreeInstance(fmi3Instance instance)
{
    Record *r = find(instance);
    if (r == NULL) return;
    while (r->nStates > 0) free_state(r, &r->states[r->nStates - 1]);
    inner.FreeInstance(instance);
    forget(r);
}

FMI3_Export fmi3Status fmi3EnterInitializationMode(fmi3Instance instance,
                                                   fmi3Boolean toleranceDefined,
                                                   fmi3Float64 tolerance, fmi3Float64 startTime,
                                                   fmi3Boolean stopTimeDefined,
                                                   fmi3Float64 stopTime)
{
    BEGIN(instance, REFUSED_IN_ERROR_STATE);
    fmi3Status status = set_adapter_value(r, VR_START_TIME, startTime);
    if (status <= fmi3Warning)
        status = worse(status, inner.EnterInitializationMode(instance, toleranceDefined,
                                                             tolerance, startTime,
                                                             stopTimeDefined, stopTime));
    END(status);
}

FMI3_Export fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    BEGIN(instance, REFUSED_IN_ERROR_STATE);
    END(inner.ExitInitializationMode(instance));
}

FMI3_Export fmi3Status fmi3Terminate(fmi3Instance instance)
{
    BEGIN(instance, REFUSED_IN_ERROR_STATE);
    END(inner.Terminate(instance));
}

FMI3_Export fmi3Status fmi3Reset(fmi3Instance instance)
{
    BEGIN(instance, ALLOWED_IN_ERROR_STATE);
    fmi3Status status = inner.Reset(instance);
    /* pythonfmu3 creates a new Python slave at a reset: tell it again */
    if (status <= fmi3Warning)
        status = worse(status, set_adapter_value(r, VR_EARLY_RETURN,
                                                 r->earlyReturnAllowed ? 1.0 : 0.0));
    if (worse(status, r->logged) <= fmi3Warning) r->errorState = 0;
    END(status);
}

FMI3_Export fmi3Status fmi3DoStep(fmi3Instance instance,
                                  fmi3Float64 currentCommunicationPoint,
                                  fmi3Float64 communicationStepSize,
                                  fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                  fmi3Boolean *eventHandlingNeeded,
                                  fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                                  fmi3Float64 *lastSuccessfulTime)
{
    BEGIN(instance, REFUSED_IN_ERROR_STATE);
    fmi3Boolean handling = fmi3False, terminate = fmi3False, early = fmi3False;
    fmi3Float64 last = currentCommunicationPoint;
    fmi3Status status = inner.DoStep(instance, currentCommunicationPoint,
                                     communicationStepSize, noSetFMUStatePriorToCurrentPoint,
                                     &handling, &terminate, &early, &last);
    fmi3Float64 end = currentCommunicationPoint;
    if (worse(status, r->logged) <= fmi3Warning) {
        fmi3ValueReference vr = VR_STEP_END;
        status = worse(status, inner.GetFloat64(instance, &vr, 1, &end, 1));
    }
    if (eventHandlingNeeded != NULL) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation != NULL) *terminateSimulation = terminate;
    if (earlyReturn != NULL)
        *earlyReturn = r->earlyReturnAllowed &&
                       end < currentCommunicationPoint + communicationStepSize;
    if (lastSuccessfulTime != NULL) *lastSuccessfulTime = end;
    END(status);
}

#define FORWARD_VALUES(Kind, Type, Const, Allowed)                                              \
    FMI3_Export fmi3Status fmi3##Kind(fmi3Instance instance,                                  \
                                      const fmi3ValueReference valueReferences[],             \
                                      size_t nValueReferences, Const Type values[],           \
                                      size_t nValues)                                         \
    {                                                                                         \
        BEGIN(instance, Allowed);                                                             \
        END(inner.Kind(instance, valueReferences, nValueReferences, values, nValues));       \
    }

FORWARD_VALUES(GetFloat64, fmi3Float64, , ALLOWED_IN_ERROR_STATE)
FORWARD_VALUES(SetFloat64, fmi3Float64, const, REFUSED_IN_ERROR_STATE)
FORWARD_VALUES(GetInt32, fmi3Int32, , ALLOWED_IN_ERROR_STATE)
FORWARD_VALUES(SetInt32, fmi3Int32, const, REFUSED_IN_ERROR_STATE)
FORWARD_VALUES(GetBoolean, fmi3Boolean, , ALLOWED_IN_ERROR_STATE)
FORWARD_VALUES(SetBoolean, fmi3Boolean, const, REFUSED_IN_ERROR_STATE)

/* ---- FMU states: only pointers pythonfmu3 made are handed back to it --------------------- */

/* pythonfmu3 takes a state pointer for a Python object and dereferences it: a pointer it
 * never made (or freed) would crash the host, so the shim refuses those. */

static size_t state_index(const Record *r, fmi3FMUState state)
{
    size_t i = 0;
    while (i < r->nStates && r->states[i] != state) i++;
    return i;
}

static int known_state(Record *r, fmi3FMUState state, const char *function)
{
    if (state != NULL && state_index(r, state) < r->nStates) return 1;
    char message[160];
    snprintf(message, sizeof message, "%s refused: %s", function,
             state == NULL ? "the state is NULL" : "the state is not one this instance made");
    shim_logger(r, fmi3Error, "logStatusError", message);
    return 0;
}

static fmi3Status keep_state(Record *r, fmi3FMUState state)
{
    if (r->nStates == r->capacity) {
        size_t capacity = r->capacity ? 2 * r->capacity : 8;
        fmi3FMUState *grown = realloc(r->states, capacity * sizeof *grown);
        if (grown == NULL) return fmi3Error;
        r->states = grown;
        r->capacity = capacity;
    }
    r->states[r->nStates++] = state;
    return fmi3OK;
}

static fmi3Status free_state(Record *r, fmi3FMUState *state)
{
    size_t i = state_index(r, *state);
    fmi3Status status = inner.FreeFMUState(r->instance, state);
    r->states[i] = r->states[--r->nStates];
    *state = NULL;
    return status;
}

FMI3_Export fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *state)
{
    BEGIN(instance, ALLOWED_IN_ERROR_STATE);
    if (state == NULL) {
        shim_logger(r, fmi3Error, "logStatusError", "fmi3GetFMUState refused: FMUState is NULL");
        END(fmi3Error);
    }
    fmi3Status status = fmi3OK;
    /* pythonfmu3 makes a new state every time: the one to overwrite is freed first */
    if (*state != NULL && state_index(r, *state) < r->nStates) status = free_state(r, state);
    *state = NULL;
    status = worse(status, inner.GetFMUState(instance, state));
    if (*state != NULL) status = worse(status, keep_state(r, *state));
    END(status);
}

FMI3_Export fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState state)
{
    BEGIN(instance, ALLOWED_IN_ERROR_STATE);
    if (!known_state(r, state, "fmi3SetFMUState")) END(fmi3Error);
    fmi3Status status = inner.SetFMUState(instance, state);
    if (worse(status, r->logged) <= fmi3Warning) r->errorState = 0; /* a valid state again */
    END(status);
}

FMI3_Export fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *state)
{
    BEGIN(instance, ALLOWED_IN_ERROR_STATE);
    if (state == NULL || *state == NULL) END(fmi3OK); /* nothing to free */
    if (!known_state(r, *state, "fmi3FreeFMUState")) END(fmi3Error);
    END(free_state(r, state));
}

FMI3_Export fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState state,
                                                  size_t *size)
{
    BEGIN(instance, REFUSED_IN_ERROR_STATE);
    if (!known_state(r, state, "fmi3SerializedFMUStateSize")) END(fmi3Error);
    END(inner.SerializedFMUStateSize(instance, state, size));
}

FMI3_Export fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState state,
                                             fmi3Byte serializedState[], size_t size)
{
    BEGIN(instance, REFUSED_IN_ERROR_STATE);
    if (!known_state(r, state, "fmi3SerializeFMUState")) END(fmi3Error);
    END(inner.SerializeFMUState(instance, state, serializedState, size));
}

FMI3_Export fmi3Status fmi3DeserializeFMUState(fmi3Instance instance,
                                               const fmi3Byte serializedState[], size_t size,
                                               fmi3FMUState *state)
{
    BEGIN(instance, REFUSED_IN_ERROR_STATE);
    if (state == NULL) {
        shim_logger(r, fmi3Error, "logStatusError",
                    "fmi3DeserializeFMUState refused: FMUState is NULL");
        END(fmi3Error);
    }
    *state = NULL;
    fmi3Status status = inner.DeserializeFMUState(instance, serializedState, size, state);
    if (*state != NULL) status = worse(status, keep_state(r, *state));
    END(status);
}
