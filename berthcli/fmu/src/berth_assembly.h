/* The composed LPM of berth (docs/models.md, "Assembly: bodies and couplings") with every grasp
 * free-running, and its fixed-step scheme, in C: the same model, statement for statement, as
 * berthcli/models/assembly_kernel.py (with assembly_pack.py and assembly_jaws.py) and the
 * composition's fixed-step scheme of berthcli/integrate/fixed.py; a test holds them equal.
 *
 * p is the packed vector of assembly_pack.pack (sizes and block offsets in its header, dense
 * M^-1, the arms, the grasps with J and M^-1 J_t^T, each grasp's jaws-model vector in its own
 * frame); its layout constants are generated into berth_assembly_layout.h when the FMU is
 * exported, the jaws model's into berth_layout.h (each grasp's jaws pieces are berth_model.c's
 * on a per-grasp local state). y = [q, th, u, w of the bodies, s, s', sigma of the jaws];
 * mode = sum m_g 3^g over the grasps (0: every grasp stuck). aux is BERTH_A_N_AUX doubles of
 * scratch, laid out as the kernel's.
 */
#ifndef BERTH_ASSEMBLY_H
#define BERTH_ASSEMBLY_H

#include <stdint.h>

#include "berth_assembly_layout.h"

/* fext: 3 forces (N, world axes, at the centre of mass) per body, or NULL. */

/* dy/dt in the coded mode at tau (s since t0); each grasp's N, X_n, F_req in aux. */
void berth_asm_rhs(const double *y, const double *p, double *aux, int mode, double tau,
                   const double *fext, double *dy);

/* Grasp g's contact velocity J_g v (normal, tangents) at the state: its jaws' columns as the
 * last evaluation at y left them in aux (assembly_pack.turn_rows). */
void berth_asm_contact_velocity(const double *y, const double *p, const double *aux, int g,
                                double *v);

/* Every grasp's contact velocity into aux[3 g .. 3 g + 2] (the reversal tests' v0). */
void berth_asm_velocity(const double *y, const double *p, double *aux);

/* Every grasp's two switch functions into sw (2 G) at y in mode (v0 from berth_asm_velocity). */
void berth_asm_switches(int mode, const double *y, const double *p, double *aux, double tau,
                        const double *fext, double *sw);

/* The joint stick impulse of the grasps `entering` (bit mask) and the stuck ones (y in place);
 * returns the mode of the others. */
int berth_asm_stop(double *y, const double *p, double *aux, int entering, int mode);

/* The mode after the grasps `entering` reach the band (y reset in place). */
int berth_asm_enter(double *y, const double *p, double *aux, double tau, const double *fext,
                    int entering, int mode);

/* The mode at t0 (y reset in place for the grasps inside the band). */
int berth_asm_initial_mode(double *y, const double *p, double *aux, double tau,
                           const double *fext);

/* The mode after a located switch (the adaptive kernel's next_mode; y reset in place). */
int berth_asm_next_mode(int mode, double *y, const double *p, double *aux, double tau,
                        const double *fext);

/* The fixed-step scheme: the mode at t0 and k1 = f(y) (y reset in place). */
int berth_asm_start(double *y, const double *p, double *aux, double tau, const double *fext,
                    double *k1);

/* One RK4 substep of h from tau with the switch test at its end (y, k1 in place). */
int berth_asm_substep(double *y, const double *p, double *aux, int mode, double tau, double h,
                      const double *fext, double *k1, double work[4][BERTH_A_N_STATE]);

/* One communication step of `step` seconds from tau: `substeps` substeps, the j-th from
 * tau + j h; returns the mode. */
int berth_asm_advance(double *y, double *k1, const double *p, double *aux, int mode, double tau,
                      double step, int64_t substeps, const double *fext,
                      double work[4][BERTH_A_N_STATE]);

/* Grasp g's clamp forces (F_sx, F_dx), penetrations and their rates (eq. 2 on its jaws). */
void berth_asm_clamps(const double *y, const double *p, int g, double *force, double *pen,
                      double *rate);

#endif
