/*
 * Generic FMI 3.0 co-simulation wrapper around the ropearm FMU core (ra_fmu.h), in the style
 * of modelica/Reference-FMUs: each function checks the call against the allowed states of
 * the FMI 3.0 co-simulation state machine (no event mode, no configuration mode) and
 * forwards to the core. The functions of interfaces this FMU does not implement (model
 * exchange, scheduled execution, clocks, ...) are generated at build time from the FMI
 * headers (fmi3_unsupported.c) and return fmi3Error.
 */
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "ra_fmu.h"

typedef enum {
  S_INSTANTIATED = 1 << 0,
  S_INIT = 1 << 1,
  S_STEP = 1 << 2,
  S_TERMINATED = 1 << 3,
  S_ERROR = 1 << 4,
  S_FATAL = 1 << 5
} State;

#define S_LIVE (S_INSTANTIATED | S_INIT | S_STEP | S_TERMINATED | S_ERROR)

typedef struct {
  RaFmu* core;
  State state;
  fmi3LogMessageCallback logger;
  fmi3InstanceEnvironment env;
} Instance;

static void adapter(void* env, const char* name, RaStatus status, const char* category,
                    const char* message) {
  Instance* in = (Instance*)env;
  (void)name;
  if (in->logger) in->logger(in->env, (fmi3Status)status, category, message);
}

static int refuse(Instance* in, const char* fn, int allowed) {
  if (!in) return 1;
  if (!(in->state & allowed)) {
    ra_log(in->core, RA_ERROR, "%s: illegal call in the current state (%d)", fn,
           (int)in->state);
    in->state = S_ERROR;
    return 1;
  }
  return 0;
}

static fmi3Status done(Instance* in, RaStatus s) {
  if (s == RA_ERROR) in->state = S_ERROR;
  if (s == RA_FATAL) in->state = S_FATAL;
  return (fmi3Status)s;
}

const char* fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t n,
                               const fmi3String categories[]) {
  Instance* in = (Instance*)instance;
  (void)n;
  (void)categories;
  if (refuse(in, "fmi3SetDebugLogging", S_LIVE)) return fmi3Error;
  ra_set_logging(in->core, loggingOn);
  return fmi3OK;
}

fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
    fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
    size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate) {
  (void)resourcePath;
  (void)visible;
  (void)earlyReturnAllowed;
  (void)requiredIntermediateVariables;
  (void)nRequiredIntermediateVariables;
  (void)intermediateUpdate;
  if (eventModeUsed) {
    if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                               "event mode is not supported (hasEventMode=false)");
    return NULL;
  }
  Instance* in = (Instance*)calloc(1, sizeof(Instance));
  if (!in) return NULL;
  in->logger = logMessage;
  in->env = instanceEnvironment;
  in->core = ra_new(instanceName, instantiationToken, adapter, in, loggingOn);
  if (!in->core) {
    free(in);
    return NULL;
  }
  in->state = S_INSTANTIATED;
  return in;
}

void fmi3FreeInstance(fmi3Instance instance) {
  Instance* in = (Instance*)instance;
  if (!in) return;
  ra_free(in->core);
  free(in);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
  Instance* in = (Instance*)instance;
  (void)toleranceDefined;
  (void)tolerance;
  if (refuse(in, "fmi3EnterInitializationMode", S_INSTANTIATED)) return fmi3Error;
  RaStatus s = ra_setup(in->core, startTime, stopTimeDefined, stopTime);
  if (s == RA_OK) in->state = S_INIT;
  return done(in, s);
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
  Instance* in = (Instance*)instance;
  if (refuse(in, "fmi3ExitInitializationMode", S_INIT)) return fmi3Error;
  RaStatus s = ra_exit_initialization(in->core);
  if (s == RA_OK) in->state = S_STEP;
  return done(in, s);
}

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
  Instance* in = (Instance*)instance;
  if (in) ra_log(in->core, RA_ERROR, "fmi3EnterStepMode: no event mode in this FMU");
  return fmi3Error;
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
  Instance* in = (Instance*)instance;
  if (refuse(in, "fmi3Terminate", S_STEP | S_ERROR)) return fmi3Error;
  in->state = S_TERMINATED;
  return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance) {
  Instance* in = (Instance*)instance;
  if (refuse(in, "fmi3Reset", S_LIVE)) return fmi3Error;
  in->state = S_INSTANTIATED;
  return done(in, ra_reset(in->core));
}

#define GET_ALLOWED (S_INIT | S_STEP | S_TERMINATED | S_ERROR)
#define SET_ALLOWED (S_INSTANTIATED | S_INIT | S_STEP)

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                          fmi3Float64 values[], size_t nValues) {
  Instance* in = (Instance*)instance;
  if (refuse(in, "fmi3GetFloat64", GET_ALLOWED)) return fmi3Error;
  if (nValues != n) {
    ra_log(in->core, RA_ERROR, "fmi3GetFloat64: nValues must equal nValueReferences");
    return fmi3Error;
  }
  for (size_t i = 0; i < n; ++i) {
    RaStatus s = ra_get_float64(in->core, vr[i], &values[i]);
    if (s != RA_OK) return done(in, s);
  }
  return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                          const fmi3Float64 values[], size_t nValues) {
  Instance* in = (Instance*)instance;
  if (refuse(in, "fmi3SetFloat64", SET_ALLOWED)) return fmi3Error;
  if (nValues != n) {
    ra_log(in->core, RA_ERROR, "fmi3SetFloat64: nValues must equal nValueReferences");
    return fmi3Error;
  }
  for (size_t i = 0; i < n; ++i) {
    RaStatus s = ra_set_float64(in->core, vr[i], values[i], in->state == S_STEP);
    if (s != RA_OK) return (fmi3Status)s; /* refused: the value is not applied */
  }
  return fmi3OK;
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                        fmi3Int32 values[], size_t nValues) {
  Instance* in = (Instance*)instance;
  if (refuse(in, "fmi3GetInt32", GET_ALLOWED)) return fmi3Error;
  if (nValues != n) return fmi3Error;
  for (size_t i = 0; i < n; ++i) {
    long long v;
    RaStatus s = ra_get_int(in->core, vr[i], &v);
    if (s != RA_OK) return done(in, s);
    values[i] = (fmi3Int32)v;
  }
  return fmi3OK;
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t n,
                        const fmi3Int32 values[], size_t nValues) {
  Instance* in = (Instance*)instance;
  if (refuse(in, "fmi3SetInt32", SET_ALLOWED)) return fmi3Error;
  if (nValues != n) return fmi3Error;
  for (size_t i = 0; i < n; ++i) {
    RaStatus s = ra_set_int(in->core, vr[i], values[i], in->state == S_STEP);
    if (s != RA_OK) return (fmi3Status)s;
  }
  return fmi3OK;
}

/* ---------------------------------------------------------------- FMU state */
typedef struct {
  size_t size;
  unsigned char data[];
} Blob;

#define STATE_ALLOWED (S_INSTANTIATED | S_INIT | S_STEP | S_TERMINATED)

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState* s) {
  Instance* in = (Instance*)instance;
  if (refuse(in, "fmi3GetFMUState", STATE_ALLOWED)) return fmi3Error;
  size_t n = ra_state_size(in->core);
  Blob* b = (Blob*)(*s ? realloc(*s, sizeof(Blob) + n) : malloc(sizeof(Blob) + n));
  if (!b) return fmi3Error;
  b->size = n;
  ra_state_write(in->core, (int)in->state, b->data);
  *s = b;
  return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState s) {
  Instance* in = (Instance*)instance;
  if (refuse(in, "fmi3SetFMUState", STATE_ALLOWED)) return fmi3Error;
  if (!s) return fmi3Error;
  int st = 0;
  RaStatus r = ra_state_read(in->core, ((Blob*)s)->data, ((Blob*)s)->size, &st);
  if (r != RA_OK) return (fmi3Status)r;
  in->state = (State)st;
  return fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState* s) {
  (void)instance;
  if (s && *s) {
    free(*s);
    *s = NULL;
  }
  return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState s, size_t* size) {
  Instance* in = (Instance*)instance;
  if (refuse(in, "fmi3SerializedFMUStateSize", STATE_ALLOWED) || !s) return fmi3Error;
  *size = ((Blob*)s)->size;
  return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState s, fmi3Byte out[],
                                 size_t size) {
  Instance* in = (Instance*)instance;
  if (refuse(in, "fmi3SerializeFMUState", STATE_ALLOWED) || !s) return fmi3Error;
  if (size < ((Blob*)s)->size) return fmi3Error;
  memcpy(out, ((Blob*)s)->data, ((Blob*)s)->size);
  return fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte data[], size_t size,
                                   fmi3FMUState* s) {
  Instance* in = (Instance*)instance;
  if (refuse(in, "fmi3DeserializeFMUState", STATE_ALLOWED)) return fmi3Error;
  if (size != ra_state_size(in->core)) {
    ra_log(in->core, RA_ERROR, "serialized FMU state has %zu bytes, expected %zu", size,
           ra_state_size(in->core));
    return fmi3Error;
  }
  Blob* b = (Blob*)malloc(sizeof(Blob) + size);
  if (!b) return fmi3Error;
  b->size = size;
  memcpy(b->data, data, size);
  if (*s) free(*s);
  *s = b;
  return fmi3OK;
}

/* ---------------------------------------------------------------- co-simulation */
fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 t, fmi3Float64 h,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean* eventHandlingNeeded, fmi3Boolean* terminateSimulation,
                      fmi3Boolean* earlyReturn, fmi3Float64* lastSuccessfulTime) {
  Instance* in = (Instance*)instance;
  (void)noSetFMUStatePriorToCurrentPoint;
  if (refuse(in, "fmi3DoStep", S_STEP)) return fmi3Error;
  RaStatus s = ra_do_step(in->core, t, h);
  if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
  if (earlyReturn) *earlyReturn = fmi3False;
  if (terminateSimulation) *terminateSimulation = ra_terminated(in->core) ? fmi3True : fmi3False;
  if (lastSuccessfulTime) *lastSuccessfulTime = ra_time(in->core);
  if (s == RA_ERROR) return fmi3Error; /* refused, the instance is unchanged */
  return done(in, s);
}
