/* What the FMI layer (berth_fmu_model.h) needs to know of the bundled FMU's model
 * (berth_fmu_jaws.c): its Real parameters are berth's parameter vector (berth_layout.h), its
 * inputs the 6 external forces (chaser x y z, target x y z), its outputs the 18 trace channels,
 * fn_sx and fn_dx, its one friction mode starts in slip. Included by the generated
 * berth_config.h, after berth_layout.h. */
#ifndef BERTH_FMU_JAWS_H
#define BERTH_FMU_JAWS_H

#define BERTH_FMU_N_PAR BERTH_N_PARAMS
#define BERTH_FMU_N_STATE BERTH_N_STATE
#define BERTH_FMU_N_ORIGIN 9
#define BERTH_FMU_N_INPUTS 6
#define BERTH_FMU_N_OUTPUTS 20
#define BERTH_FMU_N_MODES 1
#define BERTH_FMU_MODE_START 1 /* BERTH_SLIP */
#define BERTH_FMU_N_FRICTION 1
#define BERTH_FMU_N_MODEL 1 /* (nothing of its own: the parameter vector is its vector) */
#define BERTH_PAR_START BERTH_P_START

static const int BERTH_MU_S_OF[] = {BERTH_P_MU_S};
static const int BERTH_MU_D_OF[] = {BERTH_P_MU_D};
static const char *const BERTH_MODE_NAMES[] = {"friction_mode"};

#endif
