/* The pieces of berth_model.c's jaws model (docs/models.md: friction eq. 3-6, the grasp's
 * couple, the clamps' eq. 2) that the composition (berth_assembly.c) calls on each grasp's
 * local state and jaws-model vector, as assembly_kernel calls jaws.py, friction.py and
 * grasp.py: declared here so that both units compile on their own (no symbol twice). Not part
 * of berth_model.h's interface: the bundled FMU's own layer does not use them.
 */
#ifndef BERTH_JAWS_H
#define BERTH_JAWS_H

#include "berth_model.h"

/* extended._cross: c = a x b */
void berth_jaws_cross(double ax, double ay, double az, double bx, double by, double bz, double *c);

/* friction.friction_force: the tangential friction (ff: y, z) in mode; stuck, the required F */
void berth_jaws_friction_force(int mode, double vx, double vy, double vz, double fry, double frz,
                               double mu_d, double n_total, int xyz, double *ff);

/* friction.outside_band: 1 when the tangential (xyz: whole) velocity is beyond eps_v */
int berth_jaws_outside_band(double vx, double vy, double vz, double eps_v, int xyz);

/* friction.switch_functions: the two switch functions g[0], g[1] of the mode (eq. 3-6) */
void berth_jaws_switch_functions(int mode, double vx, double vy, double vz, double fry, double frz,
                                 double mu_s, double eps_v, int xyz, double n_total, double v0x,
                                 double v0y, double v0z, double *g);

/* friction.next_mode: the new mode, or -1 for the stick reset then berth_jaws_band_mode */
int berth_jaws_next_mode(int mode, double g1, double g2);

/* friction.band_mode: the mode inside the stick band */
int berth_jaws_band_mode(double vx, double fry, double frz, double mu_s, double eps_v, int xyz,
                         double n_total);

/* grasp.pad_lever: jaw jj's friction levers (y, z) at its closing s, u(s) = u + u' s, into u */
void berth_jaws_pad_lever(const double *p, int jj, double s, double *u);

/* grasp.lever_bias: the contact point's acceleration (y, z) from the levers' turn at the jaws'
 * rates s', sum_j u'_j s_j'^2 / 2, into b */
void berth_jaws_lever_bias(const double *p, double rate_sx, double rate_dx, double *b);

/* grasp.grasp_turn: the grasp's rotation (y, z) from the jaws, of the states at base (s, s') */
void berth_jaws_grasp_turn(const double *y, const double *p, int base, double *t);

/* grasp.grasp_couple: the couple the pads carry into g[0:3], the spring-damper's into g[3:6] */
void berth_jaws_grasp_couple(const double *y, const double *p, double n_total, double *g);

/* grasp.grasp_jaw_forces: the couple's share on each jaw (q[0], q[1]), levers at the state y */
void berth_jaws_grasp_jaw_forces(const double *y, const double *p, double gy, double gz,
                                 double *q);

/* jaws.pad_closing: the rolling sphere pad's contact point along e_j, and the lever ratio */
void berth_jaws_pad_closing(const double *p, int jj, double s, double *closing, double *ratio);

/* jaws.penetrations: the pads' penetrations (sx, dx) and their rates into out[4] */
void berth_jaws_penetrations(const double *y, const double *p, double *out);

/* jaws.clamp_forces: eq. (2) on the model's own penetrations */
void berth_jaws_clamp_forces(const double *y, const double *p, double *fs, double *fd);

#endif
