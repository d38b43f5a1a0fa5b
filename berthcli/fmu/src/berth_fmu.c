/* FMI 2.0 co-simulation interface of every FMU berth exports: the bundled free-running LPM
 * (berth_fmu_jaws.c over berth_model.h) and the cooperative composition (berth_fmu_coop.c over
 * berth_assembly.h), each behind the model interface of berth_fmu_model.h; the FMI logic is
 * written once, here.
 *
 * One instance holds the model's Real parameters (value reference = index; the bundled FMU's
 * are entries of berth's parameter vector, the cooperative FMU's its tunables), the initial
 * state and the absolute positions at t0 (parameters too), the step settings, the inputs
 * (external forces), the state and what the model keeps of its own. The model's derived
 * entries are computed at the end of initialisation (berth_fmu_prepare), so a master that
 * changes a parameter gets a consistent model. Nothing is static or global but the constant
 * tables of berth_config.h: two instances never share a value.
 *
 * fmi2DoStep(t, H): ceil(H / step) steps' worth of `substeps` RK4 substeps over H (at least
 * one step), each at its time since the experiment's start time; with H equal to the `step`
 * parameter that is exactly berth's `--solver fixed` step. At most BERTH_MAX_WORK substeps per
 * call: a longer step is refused, never truncated. Outputs: the trace channels of the model
 * (docs/formats.md) at the current communication point and its friction modes.
 *
 * What a call may not do is refused with fmi2Error and a logged message, and changes nothing:
 * a variable outside its declared bounds (modelDescription.xml's min and max, written from the
 * same table as berth_config.h's BERTH_PARAMETERS) or not finite, a step the FMU cannot take, a
 * call the state machine does not allow (FMI 2.0, section 4.2.4). fmi2Error lets the master
 * only get values, reset or free the instance (FMI 2.0, section 2.1.3); this FMU keeps its
 * state on such a refusal, so a master that corrects the call may carry on.
 *
 * Build (berth export fmu does this): cc -std=c99 -O2 -fPIC -shared -ffp-contract=off -I. *.c -lm
 * The FMI functions are declared in berth_fmi2.h (the project's own, from the standard); their
 * names carry no prefix, as a shared library's do.
 */
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "berth_config.h"
#include "berth_fmu_model.h"
#include "berth_fmi2.h"

/* The co-simulation states of FMI 2.0, section 4.2.4 (FAILED: stepFailed; FREED: after
 * fmi2FreeInstance, seen only by a master whose freeMemory kept the block) */
typedef enum { INSTANTIATED, INITIALISING, STEPPING, FAILED, TERMINATED, FREED } Phase;
static const char *const PHASE_NAMES[] = {"instantiated", "in initialization mode",
                                          "stepping", "failed (a step could not be taken)",
                                          "terminated", "freed"};
#define IN(phase) (1u << (phase))
#define ANY_PHASE (IN(INSTANTIATED) | IN(INITIALISING) | IN(STEPPING) | IN(FAILED) | IN(TERMINATED))
#define BEFORE_STEPPING (IN(INSTANTIATED) | IN(INITIALISING))
#define SETTABLE (BEFORE_STEPPING | IN(STEPPING)) /* inputs while stepping, parameters before */

/* What a live instance holds in `tag`: fmi2FreeInstance writes BERTH_FREED before the block
 * goes back to the master */
#define BERTH_LIVE 0x6265727468u
#define BERTH_FREED 0x6672656564u

#define N_OUTPUTS BERTH_FMU_N_OUTPUTS
#define N_STATE BERTH_FMU_N_STATE

typedef struct {
    uint64_t tag;
    fmi2CallbackFunctions cb;
    char name[256];
    int logging;
    Phase phase;
    double step;
    int substeps;
    double t0; /* the experiment's start time */
    double time;
    BerthFmuModel m;
} Instance;

static void say(Instance *c, fmi2Status status, const char *fmt, ...) {
    char text[512];
    va_list args;
    if (c == NULL || c->cb.logger == NULL) return;
    if (status == fmi2OK && !c->logging) return;
    va_start(args, fmt);
    vsnprintf(text, sizeof text, fmt, args);
    va_end(args);
    c->cb.logger(c->cb.componentEnvironment, c->name, status,
                 status == fmi2OK ? "logAll" : "logStatusError", "%s", text);
}

static void load_start_values(Instance *c) {
    BerthFmuModel *m = &c->m;
    memcpy(m->par, BERTH_PAR_START, sizeof m->par);
    memcpy(m->x0, BERTH_X0_START, sizeof m->x0);
    memcpy(m->origin, BERTH_ORIGIN_START, sizeof m->origin);
    c->step = BERTH_STEP_START;
    c->substeps = BERTH_SUBSTEPS_START;
    memset(m->in, 0, sizeof m->in);
    memcpy(m->y, m->x0, sizeof m->y);
    memset(m->own, 0, sizeof m->own);
    m->mode = BERTH_FMU_MODE_START;
    c->t0 = c->time = 0.0;
}

/* The instance behind `c` if `function` may be called on it now (FMI 2.0, section 4.2.4: the
 * states in which each function is allowed), else NULL with the reason logged. */
static Instance *entered(fmi2Component c, const char *function, unsigned phases) {
    Instance *inst = c;
    if (inst == NULL) return NULL;
    if (inst->tag == BERTH_FREED) {
        say(inst, fmi2Error, "%s: the instance was freed (fmi2FreeInstance)", function);
        return NULL;
    }
    if (inst->tag != BERTH_LIVE) return NULL; /* not an instance of this FMU: nothing to trust */
    if (!(IN(inst->phase) & phases)) {
        say(inst, fmi2Error, "%s: not allowed while the instance is %s (FMI 2.0, section 4.2.4)",
            function, PHASE_NAMES[inst->phase]);
        return NULL;
    }
    return inst;
}

/* ---------------------------------------------------------------------------------------- */
/* value references (modelDescription.xml): Real parameters 0..N_PAR-1 (the model's index),   */
/* x0 VR_X0 + i, origin VR_ORIGIN + i, step VR_STEP, outputs VR_OUT + i, inputs VR_IN + i;     */
/* Integer substeps VR_SUBSTEPS, the friction modes VR_MODE + g                                */
/* ---------------------------------------------------------------------------------------- */
typedef enum { NOT_REAL, PARAMETER, START, ORIGIN, STEP, OUTPUT, INPUT } RealKind;

/* What the Real value reference vr is, and its index within its kind */
static RealKind real_kind(fmi2ValueReference vr, int *index) {
    if (vr < BERTH_FMU_N_PAR && BERTH_PARAMETERS[vr].name != NULL) {
        *index = (int)vr;
        return PARAMETER;
    }
    if (vr >= BERTH_VR_X0 && vr < BERTH_VR_X0 + N_STATE) {
        *index = (int)(vr - BERTH_VR_X0);
        return START;
    }
    if (vr >= BERTH_VR_ORIGIN && vr < BERTH_VR_ORIGIN + BERTH_FMU_N_ORIGIN) {
        *index = (int)(vr - BERTH_VR_ORIGIN);
        return ORIGIN;
    }
    if (vr == BERTH_VR_STEP) {
        *index = 0;
        return STEP;
    }
    if (vr >= BERTH_VR_OUT && vr < BERTH_VR_OUT + N_OUTPUTS) {
        *index = (int)(vr - BERTH_VR_OUT);
        return OUTPUT;
    }
    if (vr >= BERTH_VR_IN && vr < BERTH_VR_IN + BERTH_FMU_N_INPUTS) {
        *index = (int)(vr - BERTH_VR_IN);
        return INPUT;
    }
    return NOT_REAL;
}

static const char *real_name(fmi2ValueReference vr) {
    int i;
    switch (real_kind(vr, &i)) {
    case PARAMETER: return BERTH_PARAMETERS[i].name;
    case START: return BERTH_START_NAMES[i];
    case ORIGIN: return BERTH_ORIGIN_NAMES[i];
    case STEP: return "step";
    case OUTPUT: return BERTH_OUTPUT_NAMES[i];
    case INPUT: return BERTH_INPUT_NAMES[i];
    default: return "?";
    }
}

/* Output i at the current state */
static double output(const Instance *c, int i) {
    double out[N_OUTPUTS];
    berth_fmu_outputs(&c->m, out);
    return out[i];
}

/* 1 when every output is finite at the current state */
static int outputs_finite(const Instance *c) {
    double out[N_OUTPUTS];
    berth_fmu_outputs(&c->m, out);
    for (int i = 0; i < N_OUTPUTS; i++)
        if (!isfinite(out[i])) return 0;
    return 1;
}

static int all_finite(const double *v, int n) {
    for (int i = 0; i < n; i++)
        if (!isfinite(v[i])) return 0;
    return 1;
}

/* One Real variable per call: NULL when read, else why not (the tail of the message) */
static const char *get_real(const Instance *c, fmi2ValueReference vr, fmi2Real *value) {
    int i;
    switch (real_kind(vr, &i)) {
    case PARAMETER: *value = c->m.par[i]; return NULL;
    case START: *value = c->m.x0[i]; return NULL;
    case ORIGIN: *value = c->m.origin[i]; return NULL;
    case STEP: *value = c->step; return NULL;
    case INPUT: *value = c->m.in[i]; return NULL;
    case OUTPUT:
        *value = output(c, i);
        /* never an fmi2OK with a non-finite output: the parameters overflow the model here */
        return isfinite(*value) ? NULL : "is not finite at this state (check the parameters)";
    default: return "is not a Real variable";
    }
}

/* ---------------------------------------------------------------------------------------- */
/* What fmi2SetReal accepts: one helper per check, each NULL or why not                      */
/* ---------------------------------------------------------------------------------------- */
static char *refusal(char *why, size_t size, const char *fmt, ...) {
    va_list args;
    va_start(args, fmt);
    vsnprintf(why, size, fmt, args);
    va_end(args);
    return why;
}

/* Every Real this FMU takes is a finite number: NaN or infinity is no value of a berth
 * parameter, start value, step or force */
static const char *not_finite(double value) {
    if (isnan(value)) return "is not a number (NaN)";
    if (isinf(value)) return "is infinite";
    return NULL;
}

/* The declared min and max of a parameter (modelDescription.xml), inclusive; +-DBL_MAX: none */
static const char *outside_bounds(const BerthParameter *b, double value, char *why,
                                  size_t size) {
    char min[40] = "", max[40] = "";
    if (value >= b->min && value <= b->max) return NULL;
    if (b->min == b->max)
        return refusal(why, size, "= %.17g: must stay %.17g (%s)", value, b->min, b->text);
    if (b->min > -DBL_MAX) snprintf(min, sizeof min, " min %.17g", b->min);
    if (b->max < DBL_MAX) snprintf(max, sizeof max, " max %.17g", b->max);
    return refusal(why, size, "= %.17g is out of bounds: must be %s (declared%s%s)", value,
                   b->text, min, max);
}

/* A switch is 0 or 1, a closing direction -1 or +1 (their bounds alone allow 0.5, 0) */
static const char *not_one_of_its_values(const BerthParameter *b, double value, char *why,
                                         size_t size) {
    if (b->values == BERTH_SWITCH && value != 0.0 && value != 1.0)
        return refusal(why, size, "= %.17g: must be 0 or 1", value);
    if (b->values == BERTH_SIGN && value != -1.0 && value != 1.0)
        return refusal(why, size, "= %.17g: must be -1 or +1", value);
    return NULL;
}

/* The communication step of the scheme (modelDescription.xml's min and max of `step`) */
static const char *step_outside_bounds(double value, char *why, size_t size) {
    if (value >= BERTH_STEP_MIN && value <= BERTH_STEP_MAX) return NULL;
    return refusal(why, size, "= %.17g s is out of bounds: %g to %g s", value, BERTH_STEP_MIN,
                   BERTH_STEP_MAX);
}

/* Everything a value of vr must satisfy on its own (NULL: settable now to value) */
static const char *real_refusal(const Instance *c, fmi2ValueReference vr, double value,
                                char *why, size_t size) {
    int i;
    RealKind kind = real_kind(vr, &i);
    const char *bad;
    if (kind == NOT_REAL) return "is not a Real variable of this FMU";
    if (kind == OUTPUT) return "is an output: not settable";
    if (kind != INPUT && !(IN(c->phase) & BEFORE_STEPPING))
        return "is a parameter (variability fixed): settable only before "
               "fmi2ExitInitializationMode (FMI 2.0, section 4.2.4)";
    if ((bad = not_finite(value)) != NULL) return bad;
    if (kind == PARAMETER) {
        if ((bad = outside_bounds(&BERTH_PARAMETERS[i], value, why, size)) != NULL) return bad;
        return not_one_of_its_values(&BERTH_PARAMETERS[i], value, why, size);
    }
    if (kind == STEP) return step_outside_bounds(value, why, size);
    return NULL;
}

/* The value vr will have after a call that sets vrs[0..n) to values (the last one wins) */
static double value_after(const Instance *c, fmi2ValueReference vr,
                          const fmi2ValueReference vrs[], size_t n, const fmi2Real values[]) {
    double v = c->m.par[vr];
    for (size_t i = 0; i < n; i++)
        if (vrs[i] == vr) v = values[i];
    return v;
}

/* Karnopp friction: the dynamic coefficient is at most the static one (docs/models.md; the
 * scenario reader's rule), checked on the values the whole call leaves */
static const char *friction_order(const Instance *c, const fmi2ValueReference vrs[], size_t n,
                                  const fmi2Real values[], char *why, size_t size) {
    for (int g = 0; g < BERTH_FMU_N_FRICTION; g++) {
        int is = BERTH_MU_S_OF[g], id = BERTH_MU_D_OF[g];
        double mu_s = value_after(c, (fmi2ValueReference)is, vrs, n, values);
        double mu_d = value_after(c, (fmi2ValueReference)id, vrs, n, values);
        if (mu_d <= mu_s) continue;
        return refusal(why, size, "variable %d (%s) = %.17g must be <= variable %d (%s) = %.17g "
                       "(to lower mu_s below mu_d, set both in one call)", id,
                       BERTH_PARAMETERS[id].name, mu_d, is, BERTH_PARAMETERS[is].name, mu_s);
    }
    return NULL;
}

static void store_real(Instance *c, fmi2ValueReference vr, double value) {
    int i;
    switch (real_kind(vr, &i)) {
    case PARAMETER: c->m.par[i] = value; break;
    case START: c->m.x0[i] = c->m.y[i] = value; break;
    case ORIGIN: c->m.origin[i] = value; break;
    case STEP: c->step = value; break;
    case INPUT: c->m.in[i] = value; break;
    default: break;
    }
}

/* A call with values must give them (FMI 2.0, section 2.1.7) */
static int arrays_missing(Instance *c, const char *function, const void *vr, size_t nvr,
                          const void *value) {
    if (nvr == 0 || (vr != NULL && value != NULL)) return 0;
    say(c, fmi2Error, "%s: %zu values asked for with a NULL array", function, nvr);
    return 1;
}

/* ---------------------------------------------------------------------------------------- */
/* What fmi2DoStep takes                                                                     */
/* ---------------------------------------------------------------------------------------- */
/* FMI 2.0, section 4.2.2 (fmi2DoStep): communicationStepSize "must be > 0.0", so a zero step is
 * no no-op but a call outside the standard: refused like a negative or non-finite one. */
static const char *step_size_refusal(double h) {
    if (isnan(h)) return "is not a number (NaN)";
    if (isinf(h)) return "is infinite";
    if (h == 0.0) return "is zero: FMI 2.0 (section 4.2.2) requires communicationStepSize > 0";
    if (h < 0.0) return "is negative: FMI 2.0 (section 4.2.2) requires communicationStepSize > 0";
    return NULL;
}

/* The work bound: a step of h takes ceil(h / step) communication steps of `substeps` RK4
 * substeps; more than BERTH_MAX_WORK in one call is refused, counted in double (exact far
 * beyond the bound) and 64 bits, never in int. */
static const char *work_refusal(const Instance *c, double h, int64_t *substeps, char *why,
                                size_t size) {
    double steps = ceil(h / c->step - 1e-9);
    if (steps < 1.0) steps = 1.0;
    double total = steps * (double)c->substeps;
    if (total <= (double)BERTH_MAX_WORK) {
        *substeps = (int64_t)total;
        return NULL;
    }
    return refusal(why, size, "needs %.6g RK4 substeps (%.6g steps of %g s, %d substeps each): "
                   "this FMU takes at most %d per call; call fmi2DoStep with shorter steps",
                   total, steps, c->step, c->substeps, BERTH_MAX_WORK);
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
    Instance *inst = entered(c, "fmi2SetDebugLogging", ANY_PHASE);
    if (inst == NULL) return fmi2Error;
    inst->logging = loggingOn;
    return fmi2OK;
}

/* The instance's memory: the master's allocateMemory and freeMemory when it gives them (FMI
 * 2.0, section 2.1.5; modelDescription.xml: canNotUseMemoryManagementFunctions="false",
 * section 4.3.1), else calloc and free */
static Instance *allocate(const fmi2CallbackFunctions *functions) {
    if (functions != NULL && functions->allocateMemory != NULL && functions->freeMemory != NULL)
        return functions->allocateMemory(1, sizeof(Instance));
    return calloc(1, sizeof(Instance));
}

static void release(Instance *c) {
    void (*give_back)(void *) = c->cb.allocateMemory != NULL ? c->cb.freeMemory : NULL;
    if (give_back != NULL) give_back(c);
    else free(c);
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    (void)fmuResourceLocation;
    (void)visible;
    Instance *c = allocate(functions);
    if (c == NULL) return NULL;
    memset(c, 0, sizeof *c);
    if (functions != NULL) c->cb = *functions;
    if (c->cb.freeMemory == NULL) c->cb.allocateMemory = NULL; /* released with free() */
    snprintf(c->name, sizeof c->name, "%s", instanceName ? instanceName : "berth");
    c->logging = loggingOn;
    if (fmuType != fmi2CoSimulation) {
        say(c, fmi2Error, "%s supports co-simulation only", BERTH_MODEL_IDENTIFIER);
        release(c);
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, BERTH_GUID) != 0) {
        say(c, fmi2Error, "GUID %s does not match this binary's %s", fmuGUID ? fmuGUID : "(none)",
            BERTH_GUID);
        release(c);
        return NULL;
    }
    load_start_values(c);
    c->tag = BERTH_LIVE;
    c->phase = INSTANTIATED;
    return c;
}

/* The tag says "freed" before the block goes back: a master whose freeMemory keeps it gets
 * fmi2Error and a message from any later call, not a step on a dead instance. */
void fmi2FreeInstance(fmi2Component c) {
    Instance *inst = entered(c, "fmi2FreeInstance", ANY_PHASE);
    if (inst == NULL) return;
    inst->tag = BERTH_FREED;
    inst->phase = FREED;
    release(inst);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    Instance *inst = entered(c, "fmi2SetupExperiment", IN(INSTANTIATED));
    if (inst == NULL) return fmi2Error;
    if (!isfinite(startTime)) {
        say(inst, fmi2Error, "fmi2SetupExperiment: startTime %g is not finite", startTime);
        return fmi2Error;
    }
    inst->t0 = inst->time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    Instance *inst = entered(c, "fmi2EnterInitializationMode", IN(INSTANTIATED));
    if (inst == NULL) return fmi2Error;
    inst->phase = INITIALISING;
    return fmi2OK;
}

/* The model's derived entries, the mode at t0 and its derivative: a parameter set that gives
 * no finite model fails here, with the instance FAILED (fmi2Reset to start again). */
fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Instance *inst = entered(c, "fmi2ExitInitializationMode", IN(INITIALISING));
    if (inst == NULL) return fmi2Error;
    BerthFmuModel *m = &inst->m;
    const char *why = berth_fmu_prepare(m);
    if (why != NULL) {
        say(inst, fmi2Error, "fmi2ExitInitializationMode: %s", why);
        inst->phase = FAILED;
        return fmi2Error;
    }
    memcpy(m->y, m->x0, sizeof m->y);
    m->mode = berth_fmu_start(m);
    if (!all_finite(m->y, N_STATE) || !all_finite(m->k1, N_STATE) ||
        !outputs_finite(inst)) {
        say(inst, fmi2Error, "fmi2ExitInitializationMode: the initial state gives a non-finite "
            "derivative or output: the parameters, start values or inputs overflow the model");
        inst->phase = FAILED;
        return fmi2Error;
    }
    inst->phase = STEPPING;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    Instance *inst = entered(c, "fmi2Terminate", IN(STEPPING) | IN(FAILED));
    if (inst == NULL) return fmi2Error;
    inst->phase = TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    Instance *inst = entered(c, "fmi2Reset", ANY_PHASE);
    if (inst == NULL) return fmi2Error;
    load_start_values(inst);
    inst->phase = INSTANTIATED;
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {
    Instance *inst = entered(c, "fmi2GetReal", ANY_PHASE);
    if (inst == NULL || arrays_missing(inst, "fmi2GetReal", vr, nvr, value)) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        const char *why = get_real(inst, vr[i], &value[i]);
        if (why != NULL) {
            say(inst, fmi2Error, "fmi2GetReal: variable %u (%s) %s", vr[i], real_name(vr[i]), why);
            return fmi2Error;
        }
    }
    return fmi2OK;
}

/* All or nothing: every value checked (on its own, then mu_d <= mu_s on what the call leaves)
 * before any is stored, so a refused call keeps every previous value. */
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
    char why[256];
    const char *bad;
    Instance *inst = entered(c, "fmi2SetReal", SETTABLE);
    if (inst == NULL || arrays_missing(inst, "fmi2SetReal", vr, nvr, value)) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        if ((bad = real_refusal(inst, vr[i], value[i], why, sizeof why)) != NULL) {
            say(inst, fmi2Error, "fmi2SetReal: variable %u (%s) %s; nothing set", vr[i],
                real_name(vr[i]), bad);
            return fmi2Error;
        }
    }
    if ((bad = friction_order(inst, vr, nvr, value, why, sizeof why)) != NULL) {
        say(inst, fmi2Error, "fmi2SetReal: %s; nothing set", bad);
        return fmi2Error;
    }
    for (size_t i = 0; i < nvr; i++) store_real(inst, vr[i], value[i]);
    return fmi2OK;
}

static const char *get_integer(const Instance *c, fmi2ValueReference vr, fmi2Integer *value) {
    if (vr == BERTH_VR_SUBSTEPS) *value = c->substeps;
    else if (vr >= BERTH_VR_MODE && vr < BERTH_VR_MODE + BERTH_FMU_N_MODES) {
        int m = c->m.mode;
        for (fmi2ValueReference g = BERTH_VR_MODE; g < vr; g++) m /= 3;
        *value = m % 3;
    }
    else return "is not an Integer variable";
    return NULL;
}

/* substeps: modelDescription.xml's min and max, before initialisation ends */
static const char *integer_refusal(const Instance *c, fmi2ValueReference vr, fmi2Integer value,
                                   char *why, size_t size) {
    if (vr >= BERTH_VR_MODE && vr < BERTH_VR_MODE + BERTH_FMU_N_MODES)
        return refusal(why, size, "(%s) is an output: not settable",
                       BERTH_MODE_NAMES[vr - BERTH_VR_MODE]);
    if (vr != BERTH_VR_SUBSTEPS) return "is not an Integer variable of this FMU";
    if (!(IN(c->phase) & BEFORE_STEPPING))
        return "(substeps) is a parameter (variability fixed): settable only before "
               "fmi2ExitInitializationMode (FMI 2.0, section 4.2.4)";
    if (value >= BERTH_SUBSTEPS_MIN && value <= BERTH_SUBSTEPS_MAX) return NULL;
    return refusal(why, size, "(substeps) = %d is out of bounds: %d to %d", value,
                   BERTH_SUBSTEPS_MIN, BERTH_SUBSTEPS_MAX);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[]) {
    Instance *inst = entered(c, "fmi2GetInteger", ANY_PHASE);
    if (inst == NULL || arrays_missing(inst, "fmi2GetInteger", vr, nvr, value)) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        const char *why = get_integer(inst, vr[i], &value[i]);
        if (why != NULL) {
            say(inst, fmi2Error, "fmi2GetInteger: variable %u %s", vr[i], why);
            return fmi2Error;
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    char why[256];
    Instance *inst = entered(c, "fmi2SetInteger", SETTABLE);
    if (inst == NULL || arrays_missing(inst, "fmi2SetInteger", vr, nvr, value)) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        const char *bad = integer_refusal(inst, vr[i], value[i], why, sizeof why);
        if (bad != NULL) {
            say(inst, fmi2Error, "fmi2SetInteger: variable %u %s; nothing set", vr[i], bad);
            return fmi2Error;
        }
    }
    for (size_t i = 0; i < nvr; i++) inst->substeps = value[i];
    return fmi2OK;
}

/* The FMU has no Boolean or String variables: only an empty request of them succeeds */
static fmi2Status no_such_variables(fmi2Component c, const char *function, size_t nvr) {
    Instance *inst = entered(c, function, ANY_PHASE);
    if (inst == NULL) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    say(inst, fmi2Error, "%s: this FMU has no Boolean or String variables", function);
    return fmi2Error;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[]) {
    (void)vr;
    (void)value;
    return no_such_variables(c, "fmi2GetBoolean", nvr);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    (void)vr;
    (void)value;
    return no_such_variables(c, "fmi2SetBoolean", nvr);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[]) {
    (void)vr;
    (void)value;
    return no_such_variables(c, "fmi2GetString", nvr);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    (void)vr;
    (void)value;
    return no_such_variables(c, "fmi2SetString", nvr);
}

/* A refused step changes nothing; a step whose state or outputs stop being finite is undone
 * (the outputs stay those of the last communication point) and fails the instance: FMI 2.0,
 * section 4.2.2, fmi2Error: "the communication step could not be carried out at all". */
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentCommunicationPoint) {
    (void)noSetFMUStatePriorToCurrentCommunicationPoint;
    char why[256];
    const char *bad;
    int64_t substeps = 0;
    Instance *inst = entered(c, "fmi2DoStep", IN(STEPPING));
    if (inst == NULL) return fmi2Error;
    if ((bad = step_size_refusal(communicationStepSize)) != NULL) {
        say(inst, fmi2Error, "fmi2DoStep: the step size %g %s; nothing done",
            communicationStepSize, bad);
        return fmi2Error;
    }
    if (!isfinite(currentCommunicationPoint)) {
        say(inst, fmi2Error, "fmi2DoStep: the communication point %g is not finite; nothing done",
            currentCommunicationPoint);
        return fmi2Error;
    }
    if ((bad = work_refusal(inst, communicationStepSize, &substeps, why, sizeof why)) != NULL) {
        say(inst, fmi2Error, "fmi2DoStep: a step of %g s %s; nothing done", communicationStepSize,
            bad);
        return fmi2Error;
    }
    BerthFmuModel *m = &inst->m;
    double y[N_STATE], k1[N_STATE];
    int mode = m->mode;
    memcpy(y, m->y, sizeof y);
    memcpy(k1, m->k1, sizeof k1);
    m->mode = berth_fmu_advance(m, currentCommunicationPoint - inst->t0, communicationStepSize,
                                substeps);
    if (!all_finite(m->y, N_STATE) || !outputs_finite(inst)) {
        memcpy(m->y, y, sizeof y);
        memcpy(m->k1, k1, sizeof k1);
        m->mode = mode;
        say(inst, fmi2Error, "fmi2DoStep: the state is not finite after t = %.9g s: unstable at "
            "%d substeps per step of %g s (more substeps), or the inputs overflow the model; "
            "the outputs stay those at t = %.9g s", currentCommunicationPoint + communicationStepSize,
            inst->substeps, inst->step, currentCommunicationPoint);
        inst->phase = FAILED;
        return fmi2Error;
    }
    inst->time = currentCommunicationPoint + communicationStepSize;
    return fmi2OK;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    Instance *inst = entered(c, "fmi2GetRealStatus", ANY_PHASE);
    if (inst == NULL) return fmi2Error;
    if (s != fmi2LastSuccessfulTime || value == NULL) return fmi2Discard;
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
