/* The free-running lumped parameter model of berth (docs/models.md) and its fixed-step
 * integrator, in C: the same model, statement for statement, as berthcli/models/jaws.py (with
 * extended.py and friction.py), berthcli/models/rigid_pads.py and berthcli/integrate/fixed.py;
 * a test holds the two equal.
 *
 * Both free-running models run here, one per build: the jaws' compliant pads (eq. 2), or with
 * BERTH_RIGID_PADS = 1 (berth_layout.h; `[contact] pads = "rigid"`) the pads rigid, one linear
 * constraint per jaw. Parameter vector p and state y use berth's compiled layouts, generated
 * into berth_layout.h when the FMU is exported (never declared twice). Both LPMs run in either:
 * the paper's eq. (7) is the extended model with zero offsets and point jaws.
 *
 * Modes: BERTH_STICK, BERTH_SLIP, BERTH_BREAKAWAY (Karnopp stick-slip, eq. 3-6).
 */
#ifndef BERTH_MODEL_H
#define BERTH_MODEL_H

#include <stdint.h>

#include "berth_layout.h"

#define BERTH_STICK 0
#define BERTH_SLIP 1
#define BERTH_BREAKAWAY 2

/* External forces at the centres of mass, world axes (N): chaser x y z, then target x y z. */
#define BERTH_N_FORCES 6

/* Store the derived entries of p: the scaled 6 x 6 arm (when arm6), the jaws' inverse
 * mass matrix and the contact compliance; with rigid pads the constrained dynamics' matrices
 * at the start state y0 (its pads' closings). Returns 0, or -1 for a singular matrix. */
int berth_fill_derived(double *p, const double *y0);

/* dy/dt in mode (fext: BERTH_N_FORCES forces or NULL); F_req (y, z) and N into fr[3]. */
void berth_rhs(const double *y, const double *p, int mode, const double *fext, double *dy,
               double *fr);

/* The clamps' normal forces F_sx, F_dx: eq. (2) on the model's own penetrations, or the rigid
 * pads' constraint multipliers (under fext, BERTH_N_FORCES or NULL; stick inside the band). */
void berth_clamp_forces(const double *y, const double *p, const double *fext, double *fs,
                        double *fd);

/* The mode at t0 (y reset in place when it starts inside the stick band) and k1 = f(y). */
int berth_start(double *y, const double *p, const double *fext, double *k1);

/* One RK4 substep of h with the switch test at its end (y, k1 in place); returns the mode. */
int berth_substep(double *y, const double *p, int mode, double h, const double *fext,
                  double *k1, double work[4][BERTH_N_STATE]);

/* One communication step of `step` seconds: `substeps` substeps (counted in 64 bits: the FMU
 * bounds the count, berth_fmu.c's work_refusal); returns the mode. */
int berth_advance(double *y, double *k1, const double *p, int mode, double step,
                  int64_t substeps, const double *fext, double work[4][BERTH_N_STATE]);

/* The 18 trace channels (displacements and velocities of chaser, target, ee; the ee's of its
 * whole centre of mass, jaws included) from the state. */
void berth_trace_states(const double *y, const double *p, double *out);

#endif
