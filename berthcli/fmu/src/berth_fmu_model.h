/* What the FMI 2.0 co-simulation layer (berth_fmu.c, one for every FMU berth exports) asks of
 * the model it serves: each model's source implements the four functions below over the
 * BerthFmuModel it is given, berth_fmu_jaws.c the bundled free-running LPM (berth_model.h),
 * berth_fmu_coop.c the cooperative composition (berth_assembly.h); docs/cli.md, "berth export
 * fmu". The sizes and tables come from berth_config.h (the cooperative FMU's generated, the
 * bundled FMU's from berth_fmu_jaws.h, which its berth_config.h includes):
 *
 * BERTH_FMU_N_PAR     the Real parameters' vector (value reference = index; an entry whose
 *                     BERTH_PARAMETERS name is NULL is no variable), started from BERTH_PAR_START
 * BERTH_FMU_N_STATE   the state (start.* are its start values)
 * BERTH_FMU_N_ORIGIN  the absolute positions at t0 (origin.*)
 * BERTH_FMU_N_INPUTS  the inputs (external forces, N)
 * BERTH_FMU_N_OUTPUTS the Real outputs
 * BERTH_FMU_N_MODES   the Integer outputs: the friction modes, the base-3 digits of the mode
 *                     (one per grasp), named BERTH_MODE_NAMES; BERTH_FMU_MODE_START before
 *                     initialisation
 * BERTH_FMU_N_FRICTION the (mu_s, mu_d) pairs BERTH_MU_S_OF, BERTH_MU_D_OF: mu_d <= mu_s
 * BERTH_FMU_N_MODEL   the doubles the model keeps of its own (its vector, scratch)
 */
#ifndef BERTH_FMU_MODEL_H
#define BERTH_FMU_MODEL_H

#include <stddef.h> /* NULL, in berth_config.h's tables */
#include <stdint.h>

#include "berth_config.h"

/* What an instance holds of the model: its variables as the FMI layer sets and reads them,
 * the state, the RK4 scratch and the model's own doubles. */
typedef struct {
    double par[BERTH_FMU_N_PAR];
    double x0[BERTH_FMU_N_STATE];
    double origin[BERTH_FMU_N_ORIGIN];
    double in[BERTH_FMU_N_INPUTS];
    double y[BERTH_FMU_N_STATE];
    double k1[BERTH_FMU_N_STATE];
    double work[4][BERTH_FMU_N_STATE];
    double own[BERTH_FMU_N_MODEL];
    int mode;
} BerthFmuModel;

/* At the end of initialisation: the model's vector from the parameters (the derived entries);
 * NULL, or why the parameters give no model (the tail of fmi2ExitInitializationMode's message). */
const char *berth_fmu_prepare(BerthFmuModel *m);

/* The mode at t0 and k1 = f(y) from y = x0 (y reset in place when it starts in a stick band). */
int berth_fmu_start(BerthFmuModel *m);

/* One communication step of h seconds from tau (s since the experiment's start time):
 * `substeps` RK4 substeps under the current inputs (y, k1 in place); returns the mode. */
int berth_fmu_advance(BerthFmuModel *m, double tau, double h, int64_t substeps);

/* Every Real output (BERTH_FMU_N_OUTPUTS) at the current state and inputs into out. */
void berth_fmu_outputs(const BerthFmuModel *m, double *out);

#endif
