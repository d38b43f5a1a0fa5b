/* The cooperative FMU's model behind the FMI layer (berth_fmu_model.h): berth's composed LPM,
 * every grasp free-running (berth_assembly.h). Its own doubles are the packed vector of the
 * composition (berth_config.h's start: masses, geometry, links, M^-1 and the contact Jacobians
 * baked in at export), the forces on each body and the kernel's scratch; its Real parameters
 * are the tunables (each arm's stiffness and damping scales over its baked 6 x 6 priors, each
 * grasp's couple K_g, C_g, contact law, friction and preload), written into the packed vector
 * at the end of initialisation; its inputs the forces on the rigid bodies; its outputs the
 * N-body trace columns (docs/formats.md). Each stage runs at its time since the experiment's
 * start time (the jaws' actuators step at each grasp's capture). */
#include <math.h>
#include <string.h>

#include "berth_assembly.h"
#include "berth_fmu_model.h"

/* where the packed vector, the forces (3 per body) and the scratch sit in the model's own */
#define OWN_P 0
#define OWN_FEXT BERTH_A_N_PARAMS
#define OWN_AUX (OWN_FEXT + 3 * BERTH_A_N_BODIES)

/* The tunables into the packed vector: each copied to its entries (a grasp's K_g and C_g into
 * its block and its jaws' vector, mu_d into both, the preload into both jaws), each arm's
 * K = D K0 D and C from its scales, D = diag(sqrt(scale)) (fit.coop._matrix) */
const char *berth_fmu_prepare(BerthFmuModel *m) {
    double *p = m->own + OWN_P;
    memcpy(p, BERTH_P_START, sizeof BERTH_P_START);
    for (int i = 0; i < BERTH_C_N_COPIES; i++) p[BERTH_COPIES[i][1]] = m->par[BERTH_COPIES[i][0]];
    for (int a = 0; a < BERTH_C_N_ARMS; a++) {
        const double *ks = m->par + BERTH_ARM_K_SCALE[a], *cs = m->par + BERTH_ARM_C_SCALE[a];
        const double *k0 = BERTH_ARM_K0 + 36 * a, *c0 = BERTH_ARM_C0 + 36 * a;
        for (int r = 0; r < 6; r++)
            for (int k = 0; k < 6; k++) {
                p[BERTH_ARM_K_AT[a] + 6 * r + k] = sqrt(ks[r]) * k0[6 * r + k] * sqrt(ks[k]);
                p[BERTH_ARM_C_AT[a] + 6 * r + k] = sqrt(cs[r]) * c0[6 * r + k] * sqrt(cs[k]);
            }
    }
    return NULL;
}

/* The inputs (forces on the rigid bodies) as 3 forces per body of the composition */
static double *external_forces(BerthFmuModel *m) {
    double *fext = m->own + OWN_FEXT;
    memset(fext, 0, 3 * BERTH_A_N_BODIES * sizeof *fext);
    for (int i = 0; i < BERTH_C_N_INPUTS; i++)
        fext[3 * BERTH_INPUT_BODY[i / 3] + i % 3] = m->in[i];
    return fext;
}

int berth_fmu_start(BerthFmuModel *m) {
    double *fext = external_forces(m);
    return berth_asm_start(m->y, m->own + OWN_P, m->own + OWN_AUX, 0.0, fext, m->k1);
}

int berth_fmu_advance(BerthFmuModel *m, double tau, double h, int64_t substeps) {
    double *fext = external_forces(m);
    return berth_asm_advance(m->y, m->k1, m->own + OWN_P, m->own + OWN_AUX, m->mode, tau, h,
                             substeps, fext, m->work);
}

/* Each body's recorded point (origin + displacement, the jaws' share of an end-effector's
 * centre of mass included), its velocity, each grasp's clamp forces, penetrations and their
 * rates (assembly.channels, assembly.jaw_channels) */
void berth_fmu_outputs(const BerthFmuModel *m, double *out) {
    int nb = BERTH_A_N_BODIES, nj = BERTH_A_N_JAWED, half = 6 * nb;
    const double *y = m->y;
    for (int r = 0; r < 3 * nb; r++) {
        double d = 0.0, v = 0.0;
        for (int k = 0; k < half; k++) {
            d += BERTH_RECORDED[half * r + k] * y[k];
            v += BERTH_RECORDED[half * r + k] * y[half + k];
        }
        for (int k = 0; k < 2 * nj; k++) {
            d += BERTH_RECORDED_JAWS[2 * nj * r + k] * y[2 * half + k];
            v += BERTH_RECORDED_JAWS[2 * nj * r + k] * y[2 * half + 2 * nj + k];
        }
        out[r] = m->origin[r] + d;
        out[3 * nb + r] = v;
    }
    for (int g = 0; g < BERTH_A_N_GRASPS; g++) {
        double *o = out + 6 * nb + 6 * g;
        berth_asm_clamps(y, m->own + OWN_P, g, o, o + 2, o + 4);
    }
}
