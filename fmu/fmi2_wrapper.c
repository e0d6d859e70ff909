/* FMI 2.0 Co-Simulation + Model Exchange wrapper around fmu_core.c (one translation unit, the only source
 * file an importer has to compile: `gcc -shared -fPIC -I. fmi2_wrapper.c -lm`). */
#include "fmi2Functions.h"
#include "fmu_core.c"

static void fmu_log(Comp *c, int level, const char *msg) {
    fmi2CallbackLogger lg = (fmi2CallbackLogger)c->logger;
    /* the message goes as the format string (hosts like FMPy ignore varargs); '%' is neutralised first */
    char safe[512];
    size_t i;
    for (i = 0; msg[i] && i < sizeof safe - 1; i++) safe[i] = msg[i] == '%' ? '#' : msg[i];
    safe[i] = 0;
    if (lg) lg((fmi2ComponentEnvironment)c->env, c->name,
               level == L_ERROR ? fmi2Error : (level == L_WARNING ? fmi2Warning : fmi2OK),
               level == L_ERROR ? "logStatusError" : (level == L_WARNING ? "logStatusWarning" : "logAll"), safe);
}

#define COMP ((Comp *)c)
#define GUARD(fn)                                                                             \
    if (!c) return fmi2Error;                                                                 \
    if (COMP->s.mode == M_ERROR) {                                                            \
        core_log(COMP, 1, "%s: instance is in the error state (call fmi2Reset)", fn);         \
        return fmi2Error;                                                                     \
    }

/* types this FMU has no variables of: any reference is unknown */
#define NO_VARS(fn, T)                                                                          \
    FMI2_Export fmi2Status fn(fmi2Component c, const fmi2ValueReference vr[], size_t n, T v[]) { \
        (void)v;                                                                                \
        GUARD(#fn);                                                                             \
        if (n == 0) return fmi2OK;                                                              \
        core_log(COMP, 1, "%s: unknown value reference %u (no variables of this type)", #fn, vr[0]); \
        return fmi2Error;                                                                       \
    }

FMI2_Export const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
FMI2_Export const char *fmi2GetVersion(void) { return fmi2Version; }

FMI2_Export fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) {
    (void)n; (void)cat;
    if (!c) return fmi2Error;
    COMP->logging_on = on ? 1 : 0;
    return fmi2OK;
}

FMI2_Export fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String loc,
                                          const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logOn) {
    Comp *c;
    (void)loc; (void)visible;
    if (guid && strcmp(guid, MODEL_GUID) != 0) {
        if (cb && cb->logger)
            cb->logger(cb->componentEnvironment, name, fmi2Error, "logStatusError",
                       "fmi2Instantiate: the GUID does not match this binary (" MODEL_GUID ")");
        return NULL;
    }
#if !HAS_ME
    if (type == fmi2ModelExchange) {
        if (cb && cb->logger)
            cb->logger(cb->componentEnvironment, name, fmi2Error, "logStatusError",
                       "fmi2Instantiate: this FMU supports Co-Simulation only");
        return NULL;
    }
#endif
    c = core_new(name, type == fmi2ModelExchange);
    if (!c) return NULL;
    c->logger = cb ? (void (*)(void))cb->logger : NULL;
    c->env = cb ? cb->componentEnvironment : NULL;
    c->logging_on = logOn ? 1 : 0;
    return c;
}

FMI2_Export void fmi2FreeInstance(fmi2Component c) { core_free(COMP); }

FMI2_Export fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol, fmi2Real t0,
                                           fmi2Boolean stopDef, fmi2Real tstop) {
    (void)tolDef; (void)tol; (void)stopDef; (void)tstop;
    GUARD("fmi2SetupExperiment");
    COMP->s.time = t0;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    GUARD("fmi2EnterInitializationMode");
    COMP->s.mode = M_INIT;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    GUARD("fmi2ExitInitializationMode");
    if (!core_exit_init(COMP)) return fmi2Error;
    COMP->s.mode = M_STEP;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2Terminate(fmi2Component c) {
    if (!c) return fmi2Error;
    COMP->s.mode = M_TERMINATED;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2Reset(fmi2Component c) {
    if (!c) return fmi2Error;
    core_defaults(COMP);
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    size_t i;
    GUARD("fmi2GetReal");
    for (i = 0; i < n; i++)
        if (!core_get_real(COMP, vr[i], &v[i], "fmi2GetReal")) return fmi2Error;
    return fmi2OK;
}

NO_VARS(fmi2GetInteger, fmi2Integer)

FMI2_Export fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    size_t i;
    int b;
    GUARD("fmi2GetBoolean");
    for (i = 0; i < n; i++) {
        if (!core_get_bool(COMP, vr[i], &b, "fmi2GetBoolean")) return fmi2Error;
        v[i] = b ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

NO_VARS(fmi2GetString, fmi2String)

FMI2_Export fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    size_t i;
    GUARD("fmi2SetReal");
    for (i = 0; i < n; i++)
        if (!core_set_real(COMP, vr[i], v[i], "fmi2SetReal")) return fmi2Error;
    return fmi2OK;
}

NO_VARS(fmi2SetInteger, const fmi2Integer)

FMI2_Export fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    size_t i;
    GUARD("fmi2SetBoolean");
    for (i = 0; i < n; i++)
        if (!core_set_bool(COMP, vr[i], v[i], "fmi2SetBoolean")) return fmi2Error;
    return fmi2OK;
}

NO_VARS(fmi2SetString, const fmi2String)

FMI2_Export fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *st) {
    if (!c || !st) return fmi2Error;
    return core_get_state(COMP, st) ? fmi2OK : fmi2Error;
}

FMI2_Export fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate st) {
    if (!c) return fmi2Error;
    return core_set_state(COMP, st, "fmi2SetFMUstate") ? fmi2OK : fmi2Error;
}

FMI2_Export fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *st) {
    (void)c;
    core_free_state(st);
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate st, size_t *size) {
    (void)st;
    if (!c || !size) return fmi2Error;
    *size = sizeof(Snapshot);
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate st, fmi2Byte buf[], size_t size) {
    if (!c) return fmi2Error;
    return core_serialize(st, (unsigned char *)buf, size) ? fmi2OK : fmi2Error;
}

FMI2_Export fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte buf[], size_t size, fmi2FMUstate *st) {
    if (!c || !st) return fmi2Error;
    return core_deserialize(COMP, (const unsigned char *)buf, size, st, "fmi2DeSerializeFMUstate") ? fmi2OK : fmi2Error;
}

FMI2_Export fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference a[], size_t na,
                                                    const fmi2ValueReference b[], size_t nb, const fmi2Real dv[],
                                                    fmi2Real dz[]) {
    (void)a; (void)na; (void)b; (void)nb; (void)dv; (void)dz;
    if (c) core_log(COMP, 1, "fmi2GetDirectionalDerivative is not provided by this FMU");
    return fmi2Error;
}

/* ---- Co-Simulation ---- */
FMI2_Export fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                                   const fmi2Integer order[], const fmi2Real v[]) {
    (void)vr; (void)n; (void)order; (void)v;
    if (c) core_log(COMP, 1, "fmi2SetRealInputDerivatives: not supported (canInterpolateInputs=false)");
    return fmi2Error;
}

FMI2_Export fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                                    const fmi2Integer order[], fmi2Real v[]) {
    (void)vr; (void)n; (void)order; (void)v;
    if (c) core_log(COMP, 1, "fmi2GetRealOutputDerivatives: not supported (maxOutputDerivativeOrder=0)");
    return fmi2Error;
}

FMI2_Export fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    (void)noSetPrior;
    GUARD("fmi2DoStep");
    if (COMP->s.mode != M_STEP) {
        core_log(COMP, 1, "fmi2DoStep: called outside step mode");
        return fmi2Error;
    }
    return core_do_step(COMP, t, h) ? fmi2OK : fmi2Error;
}

FMI2_Export fmi2Status fmi2CancelStep(fmi2Component c) { (void)c; return fmi2Error; }

FMI2_Export fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *v) {
    (void)s;
    if (!c || !v) return fmi2Error;
    *v = COMP->s.mode == M_ERROR ? fmi2Error : fmi2OK;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *v) {
    if (!c || !v) return fmi2Error;
    if (s == fmi2LastSuccessfulTime) { *v = COMP->s.time; return fmi2OK; }
    return fmi2Discard;
}

FMI2_Export fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *v) {
    (void)c; (void)s; (void)v; return fmi2Discard;
}

FMI2_Export fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v) {
    if (!c || !v) return fmi2Error;
    if (s == fmi2Terminated) { *v = fmi2False; return fmi2OK; }
    return fmi2Discard;
}

FMI2_Export fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *v) {
    (void)c; (void)s; (void)v; return fmi2Discard;
}

/* ---- Model Exchange ---- */
FMI2_Export fmi2Status fmi2EnterEventMode(fmi2Component c) { GUARD("fmi2EnterEventMode"); return fmi2OK; }

FMI2_Export fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *e) {
    GUARD("fmi2NewDiscreteStates");
    e->newDiscreteStatesNeeded = fmi2False;
    e->terminateSimulation = fmi2False;
    e->nominalsOfContinuousStatesChanged = fmi2False;
    e->valuesOfContinuousStatesChanged = fmi2False;
    e->nextEventTimeDefined = fmi2False;
    e->nextEventTime = 0.0;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) { GUARD("fmi2EnterContinuousTimeMode"); return fmi2OK; }

FMI2_Export fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetPrior, fmi2Boolean *enterEvent,
                                                   fmi2Boolean *terminate) {
    (void)noSetPrior;
    GUARD("fmi2CompletedIntegratorStep");
    if (enterEvent) *enterEvent = fmi2False;
    if (terminate) *terminate = fmi2False;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SetTime(fmi2Component c, fmi2Real t) {
    GUARD("fmi2SetTime");
    COMP->s.time = t;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t n) {
    size_t i;
    GUARD("fmi2SetContinuousStates");
    if (n != NX) { core_log(COMP, 1, "fmi2SetContinuousStates: expected %d states, got %u", NX, (unsigned)n); return fmi2Error; }
    for (i = 0; i < n; i++)
        if (!isfinite(x[i])) {
            core_log(COMP, 1, "fmi2SetContinuousStates: state '%s' = %g is not finite", real_names[OFF_X + i], x[i]);
            core_fail(COMP);
            return fmi2Error;
        }
    memcpy(COMP->s.r + OFF_X, x, n * sizeof(double));
    COMP->dirty = 1;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t n) {
    GUARD("fmi2GetDerivatives");
    if (n != NX || !IS_CONTINUOUS) { core_log(COMP, 1, "fmi2GetDerivatives: expected %d states", NX); return fmi2Error; }
    core_update(COMP);
    memcpy(dx, COMP->s.r + OFF_DX, n * sizeof(double));
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real ev[], size_t n) {
    (void)ev;
    GUARD("fmi2GetEventIndicators");
    return n == 0 ? fmi2OK : fmi2Error;
}

FMI2_Export fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t n) {
    GUARD("fmi2GetContinuousStates");
    if (n != NX) { core_log(COMP, 1, "fmi2GetContinuousStates: expected %d states", NX); return fmi2Error; }
    memcpy(x, COMP->s.r + OFF_X, n * sizeof(double));
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x[], size_t n) {
    size_t i;
    GUARD("fmi2GetNominalsOfContinuousStates");
    if (n != NX) return fmi2Error;
    for (i = 0; i < n; i++) x[i] = state_nominal[i];
    return fmi2OK;
}
