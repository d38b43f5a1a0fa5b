/* The bundled FMU's model behind the FMI layer (berth_fmu_model.h): berth's free-running LPM
 * (berth_model.h). Its Real parameters are berth's parameter vector itself (the exported
 * entries; the derived ones are filled here at the end of initialisation, with rigid pads from
 * the start state too), its inputs the BERTH_N_FORCES external forces, its outputs the 18 trace
 * channels (docs/formats.md; origin + displacement for the positions), fn_sx and fn_dx. */
#include <math.h>

#include "berth_model.h"
#include "berth_fmu_model.h"

const char *berth_fmu_prepare(BerthFmuModel *m) {
    int finite = berth_fill_derived(m->par, m->x0) == 0;
    for (int i = 0; finite && i < BERTH_N_PARAMS; i++) finite = isfinite(m->par[i]);
    if (finite) return NULL;
    return "the jaws' mass matrix (or the rigid pads' constraints) is singular or its inverse "
           "not finite: check the jaw and end-effector parameters (lever, mass, inertia, "
           "com_distance, I3)";
}

int berth_fmu_start(BerthFmuModel *m) { return berth_start(m->y, m->par, m->in, m->k1); }

int berth_fmu_advance(BerthFmuModel *m, double tau, double h, int64_t substeps) {
    (void)tau; /* the free-running LPM is autonomous */
    return berth_advance(m->y, m->k1, m->par, m->mode, h, substeps, m->in, m->work);
}

void berth_fmu_outputs(const BerthFmuModel *m, double *out) {
    double s[18];
    berth_trace_states(m->y, m->par, s);
    for (int i = 0; i < 18; i++) out[i] = i < 9 ? m->origin[i] + s[i] : s[i];
    berth_clamp_forces(m->y, m->par, m->in, &out[18], &out[19]);
}
