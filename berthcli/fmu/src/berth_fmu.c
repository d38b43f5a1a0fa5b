/* FMI 2.0 co-simulation interface of berth's free-running LPM (berth_model.h).
 *
 * One instance holds the parameter vector (berth's layout; its exported entries are FMI
 * parameters, value reference = index), the initial state and the absolute positions at t0
 * (parameters too), the step settings, the inputs (external forces), and the state. The
 * derived entries of the parameter vector are computed here at the end of initialisation, so
 * a master that changes a parameter gets a consistent model.
 *
 * fmi2DoStep(t, H): H / step communication steps (at least one) of `substeps` RK4 substeps
 * each; with H equal to the `step` parameter that is exactly berth's `--solver fixed` step.
 * Outputs: the canonical trace channels (docs/formats.md) at the current communication point.
 *
 * Build (berth export fmu does this): cc -std=c99 -O2 -fPIC -shared -ffp-contract=off -I. *.c -lm
 * The FMI functions are declared in berth_fmi2.h (the project's own, from the standard); their
 * names carry no prefix, as a shared library's do.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "berth_config.h"
#include "berth_model.h"
#include "berth_fmi2.h"

typedef enum { INSTANTIATED, INITIALISING, STEPPING, TERMINATED, FAILED } Phase;

typedef struct {
    fmi2CallbackFunctions cb;
    char name[256];
    int logging;
    Phase phase;
    double p[BERTH_N_PARAMS];
    double x0[BERTH_N_STATE];
    double origin[9];
    double step;
    int substeps;
    double fext[BERTH_N_FORCES];
    double time;
    double y[BERTH_N_STATE];
    double k1[BERTH_N_STATE];
    double work[4][BERTH_N_STATE];
    int mode;
} Instance;

static void say(Instance *c, fmi2Status status, const char *category, const char *fmt, ...) {
    char text[512];
    va_list args;
    if (c == NULL || c->cb.logger == NULL) return;
    if (status == fmi2OK && !c->logging) return;
    va_start(args, fmt);
    vsnprintf(text, sizeof text, fmt, args);
    va_end(args);
    c->cb.logger(c->cb.componentEnvironment, c->name, status, category, "%s", text);
}

static void load_start_values(Instance *c) {
    memcpy(c->p, BERTH_P_START, sizeof c->p);
    memcpy(c->x0, BERTH_X0_START, sizeof c->x0);
    memcpy(c->origin, BERTH_ORIGIN_START, sizeof c->origin);
    c->step = BERTH_STEP_START;
    c->substeps = BERTH_SUBSTEPS_START;
    memset(c->fext, 0, sizeof c->fext);
    memcpy(c->y, c->x0, sizeof c->y);
    c->mode = BERTH_SLIP;
    c->time = 0.0;
}

/* ---------------------------------------------------------------------------------------- */
/* value references (modelDescription.xml): Real parameters 0..N_PARAMS-1 (the layout index),  */
/* x0 VR_X0 + i, origin VR_ORIGIN + i, step VR_STEP, outputs VR_OUT + i (18 trace channels,    */
/* fn_sx, fn_dx), inputs VR_IN + i; Integer substeps VR_SUBSTEPS, friction_mode VR_MODE       */
/* ---------------------------------------------------------------------------------------- */
static int exported(fmi2ValueReference vr) {
    for (size_t i = 0; i < sizeof BERTH_EXPORTED / sizeof BERTH_EXPORTED[0]; i++)
        if (BERTH_EXPORTED[i] == (int)vr) return 1;
    return 0;
}

/* One variable of the FMU per call: NULL when done, else why not (the tail of the message) */
static const char *get_real(Instance *c, fmi2ValueReference vr, fmi2Real *value) {
    if (vr < BERTH_N_PARAMS && exported(vr)) {
        *value = c->p[vr];
    } else if (vr >= BERTH_VR_X0 && vr < BERTH_VR_X0 + BERTH_N_STATE) {
        *value = c->x0[vr - BERTH_VR_X0];
    } else if (vr >= BERTH_VR_ORIGIN && vr < BERTH_VR_ORIGIN + 9) {
        *value = c->origin[vr - BERTH_VR_ORIGIN];
    } else if (vr == BERTH_VR_STEP) {
        *value = c->step;
    } else if (vr >= BERTH_VR_OUT && vr < BERTH_VR_OUT + 18) {
        double s[18];
        int i = (int)(vr - BERTH_VR_OUT);
        berth_trace_states(c->y, c->p, s);
        *value = i < 9 ? c->origin[i] + s[i] : s[i];
    } else if (vr == BERTH_VR_OUT + 18 || vr == BERTH_VR_OUT + 19) {
        double fs, fd;
        berth_clamp_forces(c->y, c->p, &fs, &fd);
        *value = vr == BERTH_VR_OUT + 18 ? fs : fd;
    } else if (vr >= BERTH_VR_IN && vr < BERTH_VR_IN + BERTH_N_FORCES) {
        *value = c->fext[vr - BERTH_VR_IN];
    } else {
        return "is not a Real variable";
    }
    return NULL;
}

static const char *set_real(Instance *c, fmi2ValueReference vr, const fmi2Real *to) {
    int before_start = c->phase == INSTANTIATED || c->phase == INITIALISING;
    double value = *to;
    if (vr >= BERTH_VR_IN && vr < BERTH_VR_IN + BERTH_N_FORCES) {
        c->fext[vr - BERTH_VR_IN] = value;
        return NULL;
    }
    if (!before_start) return "is a parameter, fixed after initialisation";
    if (vr < BERTH_N_PARAMS && exported(vr)) {
        c->p[vr] = value;
    } else if (vr >= BERTH_VR_X0 && vr < BERTH_VR_X0 + BERTH_N_STATE) {
        c->x0[vr - BERTH_VR_X0] = value;
        c->y[vr - BERTH_VR_X0] = value;
    } else if (vr >= BERTH_VR_ORIGIN && vr < BERTH_VR_ORIGIN + 9) {
        c->origin[vr - BERTH_VR_ORIGIN] = value;
    } else if (vr == BERTH_VR_STEP) {
        if (!(value > 0.0) || !isfinite(value)) return "(step) must be a finite time > 0";
        c->step = value;
    } else {
        return "is not a settable Real";
    }
    return NULL;
}

static const char *get_integer(Instance *c, fmi2ValueReference vr, fmi2Integer *value) {
    if (vr == BERTH_VR_SUBSTEPS) *value = c->substeps;
    else if (vr == BERTH_VR_MODE) *value = c->mode;
    else return "is not an Integer variable";
    return NULL;
}

static const char *set_integer(Instance *c, fmi2ValueReference vr, const fmi2Integer *to) {
    if (vr != BERTH_VR_SUBSTEPS || c->phase == STEPPING || *to < 1)
        return "is not settable (substeps: >= 1, before initialisation ends)";
    c->substeps = *to;
    return NULL;
}

/* The FMU has no Boolean or String variables: only an empty request of them succeeds */
static const char *no_such_variable(Instance *c, fmi2ValueReference vr, const void *value) {
    (void)c;
    (void)vr;
    (void)value;
    return "is not a variable of this FMU (it has no Boolean or String variables)";
}

/* fmi2Get/Set Real, Integer, Boolean, String: `access` on each variable in turn, the first
 * refusal logged and returned as fmi2Error */
#define BERTH_VALUES(function, type, access)                                                   \
    fmi2Status function(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,            \
                        type value[]) {                                                        \
        Instance *inst = c;                                                                    \
        if (inst == NULL) return fmi2Error;                                                    \
        for (size_t i = 0; i < nvr; i++) {                                                     \
            const char *why = access(inst, vr[i], &value[i]);                                  \
            if (why != NULL) {                                                                 \
                say(inst, fmi2Error, "logStatusError", #function ": variable %u %s", vr[i],    \
                    why);                                                                      \
                return fmi2Error;                                                              \
            }                                                                                  \
        }                                                                                      \
        return fmi2OK;                                                                         \
    }

/* ---------------------------------------------------------------------------------------- */
/* FMI 2.0                                                                                   */
/* ---------------------------------------------------------------------------------------- */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    (void)nCategories;
    (void)categories;
    if (c == NULL) return fmi2Error;
    ((Instance *)c)->logging = loggingOn;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    (void)fmuResourceLocation;
    (void)visible;
    Instance *c = calloc(1, sizeof(Instance));
    if (c == NULL) return NULL;
    if (functions != NULL) c->cb = *functions;
    snprintf(c->name, sizeof c->name, "%s", instanceName ? instanceName : "berth");
    c->logging = loggingOn;
    if (fmuType != fmi2CoSimulation) {
        say(c, fmi2Error, "logStatusError", "%s supports co-simulation only", BERTH_MODEL_IDENTIFIER);
        free(c);
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, BERTH_GUID) != 0) {
        say(c, fmi2Error, "logStatusError", "GUID %s does not match this binary's %s",
            fmuGUID ? fmuGUID : "(none)", BERTH_GUID);
        free(c);
        return NULL;
    }
    load_start_values(c);
    c->phase = INSTANTIATED;
    return c;
}

void fmi2FreeInstance(fmi2Component c) { free(c); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    if (c == NULL) return fmi2Error;
    ((Instance *)c)->time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    Instance *inst = c;
    if (inst == NULL || inst->phase != INSTANTIATED) return fmi2Error;
    inst->phase = INITIALISING;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Instance *inst = c;
    if (inst == NULL || inst->phase != INITIALISING) return fmi2Error;
    if (berth_fill_derived(inst->p) != 0) {
        say(inst, fmi2Error, "logStatusError", "the jaws' mass matrix is singular: check the jaw "
            "parameters (lever, mass, inertia)");
        inst->phase = FAILED;
        return fmi2Error;
    }
    memcpy(inst->y, inst->x0, sizeof inst->y);
    inst->mode = berth_start(inst->y, inst->p, inst->fext, inst->k1);
    inst->phase = STEPPING;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    if (c == NULL) return fmi2Error;
    ((Instance *)c)->phase = TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    Instance *inst = c;
    if (inst == NULL) return fmi2Error;
    load_start_values(inst);
    inst->phase = INSTANTIATED;
    return fmi2OK;
}

BERTH_VALUES(fmi2GetReal, fmi2Real, get_real)
BERTH_VALUES(fmi2SetReal, const fmi2Real, set_real)
BERTH_VALUES(fmi2GetInteger, fmi2Integer, get_integer)
BERTH_VALUES(fmi2SetInteger, const fmi2Integer, set_integer)
BERTH_VALUES(fmi2GetBoolean, fmi2Boolean, no_such_variable)
BERTH_VALUES(fmi2SetBoolean, const fmi2Boolean, no_such_variable)
BERTH_VALUES(fmi2GetString, fmi2String, no_such_variable)
BERTH_VALUES(fmi2SetString, const fmi2String, no_such_variable)

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentCommunicationPoint) {
    (void)noSetFMUStatePriorToCurrentCommunicationPoint;
    Instance *inst = c;
    if (inst == NULL || inst->phase != STEPPING) return fmi2Error;
    if (!(communicationStepSize > 0.0)) {
        say(inst, fmi2Error, "logStatusError", "fmi2DoStep: step size %g is not > 0",
            communicationStepSize);
        return fmi2Error;
    }
    double ratio = communicationStepSize / inst->step;
    int steps = (int)ceil(ratio - 1e-9);
    if (steps < 1) steps = 1;
    inst->mode = berth_advance(inst->y, inst->k1, inst->p, inst->mode, communicationStepSize,
                               inst->substeps * steps, inst->fext, inst->work);
    for (int i = 0; i < BERTH_N_STATE; i++)
        if (!isfinite(inst->y[i])) {
            say(inst, fmi2Error, "logStatusError", "the state is not finite after t = %.9g s: "
                "unstable at %d substeps per step of %g s (more substeps)",
                currentCommunicationPoint, inst->substeps, inst->step);
            inst->phase = FAILED;
            return fmi2Error;
        }
    inst->time = currentCommunicationPoint + communicationStepSize;
    return fmi2OK;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    Instance *inst = c;
    if (inst == NULL || s != fmi2LastSuccessfulTime) return fmi2Discard;
    *value = inst->time;
    return fmi2OK;
}

/* ---------------------------------------------------------------------------------------- */
/* What this FMU does not have                                                               */
/* ---------------------------------------------------------------------------------------- */
/* FMU states and directional derivatives (canGetAndSetFMUstate and providesDirectionalDerivative
 * are false), input and output derivatives, asynchronous steps, any status but the last
 * successful time: each such function returns its answer through refuse, its arguments handed
 * on unread. */
static fmi2Status refuse(fmi2Status answer, ...) { return answer; }

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { return refuse(fmi2Error, c, s); }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { return refuse(fmi2Error, c, s); }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { return refuse(fmi2Error, c, s); }

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) {
    return refuse(fmi2Error, c, s, n);
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) {
    return refuse(fmi2Error, c, s, b, n);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n,
                                   fmi2FMUstate *s) {
    return refuse(fmi2Error, c, b, n, s);
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[],
                                        size_t nu, const fmi2ValueReference z[], size_t nz,
                                        const fmi2Real dv[], fmi2Real dz[]) {
    return refuse(fmi2Error, c, u, nu, z, nz, dv, dz);
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[]) {
    return refuse(fmi2Error, c, vr, nvr, order, value);
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[]) {
    return refuse(fmi2Error, c, vr, nvr, order, value);
}

fmi2Status fmi2CancelStep(fmi2Component c) { return refuse(fmi2Error, c); }

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    return refuse(fmi2Discard, c, s, value);
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    return refuse(fmi2Discard, c, s, value);
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    return refuse(fmi2Discard, c, s, value);
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    return refuse(fmi2Discard, c, s, value);
}
