/* The free-running LPM, with compliant or (BERTH_RIGID_PADS) rigid pads, and its fixed-step
 * integrator (berth_model.h). Each function names the Python function it mirrors; keep the
 * order of the floating-point operations the same, so that the two implementations agree to
 * rounding. */
#include "berth_model.h"
#include "berth_jaws.h"

#include <math.h>
#include <stddef.h>

#define M1 BERTH_P_M1
#define M2 BERTH_P_M2
#define M3 BERTH_P_M3
#define I1 BERTH_P_I1
#define I2 BERTH_P_I2
#define I3 BERTH_P_I3
#define B1 BERTH_P_B1
#define A3 BERTH_P_A3
#define R3 BERTH_P_R3
#define R2 BERTH_P_R2
#define KT BERTH_P_K_T
#define CT BERTH_P_C_T
#define KR BERTH_P_K_R
#define CR BERTH_P_C_R
#define KSX BERTH_P_K_SX
#define CSX BERTH_P_C_SX
#define KDX BERTH_P_K_DX
#define CDX BERTH_P_C_DX
#define MUS BERTH_P_MU_S
#define MUD BERTH_P_MU_D
#define EPSV BERTH_P_EPS_V
#define XYZ BERTH_P_SLIP_XYZ
#define ARM6 BERTH_P_ARM6
#define K0 BERTH_P_K0
#define C0 BERTH_P_C0
#define KS BERTH_P_K_SCALE
#define CS BERTH_P_C_SCALE
#define KM BERTH_P_KM
#define CM BERTH_P_CM
#define KG BERTH_P_K_G
#define CG BERTH_P_C_G
#define MINV BERTH_P_MINV
#define WIDTH BERTH_P_WIDTH
#define TORSION BERTH_P_TORSION
#define CONE BERTH_P_CONE
#define EE_RIGID BERTH_P_EE_RIGID
#define EE_POINT BERTH_P_EE_POINT

#define Q1 BERTH_Y_Q1
#define Q2 BERTH_Y_Q2
#define Q3 BERTH_Y_Q3
#define TH1 BERTH_Y_TH1
#define TH2 BERTH_Y_TH2
#define TH3 BERTH_Y_TH3
#define U1 BERTH_Y_U1
#define U2 BERTH_Y_U2
#define U3 BERTH_Y_U3
#define W1 BERTH_Y_W1
#define W2 BERTH_Y_W2
#define W3 BERTH_Y_W3
#define S BERTH_Y_S
#define SD BERTH_Y_SD
#define SIGMA BERTH_Y_SIGMA
#define N BERTH_N_STATE

static const int JAW[2] = {BERTH_P_JAW_SX, BERTH_P_JAW_DX};

/* extended._cross: c = a x b */
void berth_jaws_cross(double ax, double ay, double az, double bx, double by, double bz, double *c) {
    c[0] = ay * bz - az * by;
    c[1] = az * bx - ax * bz;
    c[2] = ax * by - ay * bx;
}

/* The point r (p[r], p[r + 1], p[r + 2]) of a body turned by y[th..th + 2] at rate
 * y[w..w + 2]: its displacement th x r and its velocity w x r from the body's rotation */
static void turned_point(const double *y, int th, int w, const double *p, int r, double *d,
                         double *v) {
    berth_jaws_cross(y[th], y[th + 1], y[th + 2], p[r], p[r + 1], p[r + 2], d);
    berth_jaws_cross(y[w], y[w + 1], y[w + 2], p[r], p[r + 1], p[r + 2], v);
}

static double clip0(double x) { return x > 0.0 ? x : 0.0; }

/* ---------------------------------------------------------------------------------------- */
/* friction.py                                                                               */
/* ---------------------------------------------------------------------------------------- */
void berth_jaws_friction_force(int mode, double vx, double vy, double vz, double fry, double frz,
                               double mu_d, double n_total, int xyz, double *ff) {
    if (mode == BERTH_STICK) {
        ff[0] = fry;
        ff[1] = frz;
        return;
    }
    if (mode == BERTH_BREAKAWAY) {
        double mag = sqrt(fry * fry + frz * frz);
        if (mag == 0.0) {
            ff[0] = ff[1] = 0.0;
            return;
        }
        double scale = mu_d * n_total / mag;
        ff[0] = scale * fry;
        ff[1] = scale * frz;
        return;
    }
    double s2 = vy * vy + vz * vz;
    if (xyz) s2 += vx * vx;
    if (s2 == 0.0) {
        ff[0] = ff[1] = 0.0;
        return;
    }
    double scale = -mu_d * n_total / sqrt(s2);
    ff[0] = scale * vy;
    ff[1] = scale * vz;
}

int berth_jaws_outside_band(double vx, double vy, double vz, double eps_v, int xyz) {
    double s2 = vy * vy + vz * vz;
    if (xyz) s2 += vx * vx;
    return s2 > eps_v * eps_v;
}

void berth_jaws_switch_functions(int mode, double vx, double vy, double vz, double fry, double frz,
                                 double mu_s, double eps_v, int xyz, double n_total, double v0x,
                                 double v0y, double v0z, double *g) {
    double eps2 = eps_v * eps_v;
    double cap = mu_s * n_total;
    double margin = cap * cap - (fry * fry + frz * frz);
    double s2 = vy * vy + vz * vz;
    if (xyz) s2 += vx * vx;
    if (mode == BERTH_STICK) {
        g[0] = margin / (1.0 + fabs(margin));
        g[1] = xyz ? (eps2 - vx * vx) / eps2 : 1.0;
        return;
    }
    if (mode == BERTH_BREAKAWAY) {
        g[0] = (eps2 - s2) / eps2;
        g[1] = -margin / (1.0 + fabs(margin));
        return;
    }
    double dot = vy * v0y + vz * v0z;
    double ref2 = v0y * v0y + v0z * v0z;
    if (xyz) {
        dot += vx * v0x;
        ref2 += v0x * v0x;
    }
    g[0] = (s2 - eps2) / eps2;
    g[1] = dot / (ref2 + eps2);
}

/* friction.next_mode: the new mode, or -1 for the stick reset then band_mode */
int berth_jaws_next_mode(int mode, double g1, double g2) {
    if (mode == BERTH_STICK) return g1 <= g2 ? BERTH_BREAKAWAY : BERTH_SLIP;
    if (mode == BERTH_BREAKAWAY && g1 <= g2) return BERTH_SLIP;
    return -1;
}

int berth_jaws_band_mode(double vx, double fry, double frz, double mu_s, double eps_v, int xyz,
                         double n_total) {
    if (xyz && vx * vx > eps_v * eps_v) return BERTH_SLIP;
    double cap = mu_s * n_total;
    if (cap * cap - (fry * fry + frz * frz) > 0.0) return BERTH_STICK;
    return BERTH_BREAKAWAY;
}

/* ---------------------------------------------------------------------------------------- */
/* extended.py                                                                               */
/* ---------------------------------------------------------------------------------------- */
static void arm_forces(const double *y, const double *p, double *f) {
    double t3[3], t1[3], v3[3], v1[3];
    turned_point(y, TH3, W3, p, A3, t3, v3);
    turned_point(y, TH1, W1, p, B1, t1, v1);
    if (p[ARM6] > 0.5) {
        double d[6], v[6];
        for (int i = 0; i < 3; i++) {
            d[i] = y[Q3 + i] + t3[i] - y[Q1 + i] - t1[i];
            v[i] = y[U3 + i] + v3[i] - y[U1 + i] - v1[i];
            d[3 + i] = y[TH3 + i] - y[TH1 + i];
            v[3 + i] = y[W3 + i] - y[W1 + i];
        }
        for (int r = 0; r < 6; r++) {
            double acc = 0.0;
            for (int c = 0; c < 6; c++) acc -= p[KM + 6 * r + c] * d[c] + p[CM + 6 * r + c] * v[c];
            f[r] = acc;
        }
        return;
    }
    for (int i = 0; i < 3; i++) {
        f[i] = -p[KT + i] * (y[Q3 + i] + t3[i] - y[Q1 + i] - t1[i])
               - p[CT + i] * (y[U3 + i] + v3[i] - y[U1 + i] - v1[i]);
        f[3 + i] = -p[KR + i] * (y[TH3 + i] - y[TH1 + i]) - p[CR + i] * (y[W3 + i] - y[W1 + i]);
    }
}

/* extended.grasp_torque */
static void ext_grasp_torque(const double *y, const double *p, double *g) {
    for (int i = 0; i < 3; i++)
        g[i] = -p[KG + i] * (y[TH3 + i] - y[TH2 + i]) - p[CG + i] * (y[W3 + i] - y[W2 + i]);
}

/* extended.contact_velocity */
static void ext_contact_velocity(const double *y, const double *p, double *v) {
    double e3[3], e2[3];
    berth_jaws_cross(y[W3], y[W3 + 1], y[W3 + 2], p[R3], p[R3 + 1], p[R3 + 2], e3);
    berth_jaws_cross(y[W2], y[W2 + 1], y[W2 + 2], p[R2], p[R2 + 1], p[R2 + 2], e2);
    for (int i = 0; i < 3; i++) v[i] = y[U3 + i] + e3[i] - y[U2 + i] - e2[i];
}

/* ---------------------------------------------------------------------------------------- */
/* jaws.py                                                                                   */
/* ---------------------------------------------------------------------------------------- */
/* grasp.pad_lever: jaw jj's friction levers (y, z) turned by its closing s, u + u' s */
void berth_jaws_pad_lever(const double *p, int jj, double s, double *u) {
    int j = JAW[jj];
    u[0] = p[j + BERTH_J_FRICTION] + p[j + BERTH_J_TURN] * s;
    u[1] = p[j + BERTH_J_FRICTION + 1] + p[j + BERTH_J_TURN + 1] * s;
}

/* grasp.pad_shift: jaw jj's contact point moved along y, z at the closing s, u s + u' s^2 / 2 */
static void pad_shift(const double *p, int jj, double s, double *d) {
    int j = JAW[jj];
    d[0] = s * (p[j + BERTH_J_FRICTION] + 0.5 * p[j + BERTH_J_TURN] * s);
    d[1] = s * (p[j + BERTH_J_FRICTION + 1] + 0.5 * p[j + BERTH_J_TURN + 1] * s);
}

/* jaws.contact_velocity: the pads' mean contact point against the target's */
static void contact_velocity(const double *y, const double *p, double *v) {
    ext_contact_velocity(y, p, v);
    for (int jj = 0; jj < 2; jj++) {
        double u[2];
        berth_jaws_pad_lever(p, jj, y[S + jj], u);
        v[1] += 0.5 * u[0] * y[SD + jj];
        v[2] += 0.5 * u[1] * y[SD + jj];
    }
}

/* grasp.grasp_turn: the grasp's rotation (y, z) from the jaws, base S for the rotation (the
 * pads' shifts), SD for its rate (u(s) s') */
void berth_jaws_grasp_turn(const double *y, const double *p, int base, double *t) {
    t[0] = t[1] = 0.0;
    if (p[WIDTH] <= 0.0) return;
    double ds[2], dd[2];
    if (base == S) {
        pad_shift(p, 0, y[S], ds);
        pad_shift(p, 1, y[S + 1], dd);
    } else {
        double us[2], ud[2];
        berth_jaws_pad_lever(p, 0, y[S], us);
        berth_jaws_pad_lever(p, 1, y[S + 1], ud);
        ds[0] = us[0] * y[SD], ds[1] = us[1] * y[SD];
        dd[0] = ud[0] * y[SD + 1], dd[1] = ud[1] * y[SD + 1];
    }
    t[0] = -(dd[1] - ds[1]) / p[WIDTH];
    t[1] = (dd[0] - ds[0]) / p[WIDTH];
}

/* grasp.within_cone: the couple g inside the pads' cone of caps (cap_x, cap_yz, cap_yz) */
static void within_cone(double *g, double cap_x, double cap_yz) {
    double g2 = (g[0] / cap_x) * (g[0] / cap_x);
    if (cap_yz > 0.0) g2 += (g[1] / cap_yz) * (g[1] / cap_yz) + (g[2] / cap_yz) * (g[2] / cap_yz);
    double r = sqrt(g2);
    double f = r > 1e-8 ? tanh(r) / r : 1.0;
    g[0] *= f;
    if (cap_yz > 0.0) g[1] *= f, g[2] *= f;
}

/* grasp.grasp_couple: the couple the pads carry into g[0:3], the spring-damper's into g[3:6] */
void berth_jaws_grasp_couple(const double *y, const double *p, double n_total, double *g) {
    double t[2], w[2];
    berth_jaws_grasp_turn(y, p, S, t);
    berth_jaws_grasp_turn(y, p, SD, w);
    ext_grasp_torque(y, p, g);
    g[1] -= p[KG + 1] * t[0] + p[CG + 1] * w[0];
    g[2] -= p[KG + 2] * t[1] + p[CG + 2] * w[1];
    if (p[TORSION] > 0.0 && p[CONE] > 0.5)
        for (int i = 0; i < 3; i++) g[i] += p[KG + i] * y[SIGMA + i];
    for (int i = 0; i < 3; i++) g[3 + i] = g[i];
    if (p[TORSION] <= 0.0) return;
    double cap = p[TORSION] * n_total;
    if (p[CONE] > 0.5)
        within_cone(g, cap, p[MUD] * n_total * p[WIDTH] / 2.0);
    else
        g[0] = cap * tanh(g[0] / cap);
}

/* grasp.slip_rates: dy[SIGMA:SIGMA + 3] (grasp.slip_rate) */
static void slip_rates(const double *y, const double *p, double n_total, double *dy) {
    double g[6];
    for (int i = 0; i < 3; i++) dy[SIGMA + i] = 0.0;
    if (p[TORSION] <= 0.0 || p[CONE] < 0.5) return;
    berth_jaws_grasp_couple(y, p, n_total, g);
    for (int i = 0; i < 3; i++)
        if (p[CG + i] > 0.0) dy[SIGMA + i] = (g[i] - g[3 + i]) / p[CG + i];
}

/* grasp.grasp_jaw_forces (the levers at the jaws' turn) */
void berth_jaws_grasp_jaw_forces(const double *y, const double *p, double gy, double gz,
                                 double *q) {
    q[0] = q[1] = 0.0;
    if (p[WIDTH] <= 0.0) return;
    double us[2], ud[2];
    berth_jaws_pad_lever(p, 0, y[S], us);
    berth_jaws_pad_lever(p, 1, y[S + 1], ud);
    q[0] = (gy * us[1] - gz * us[0]) / p[WIDTH];
    q[1] = (-gy * ud[1] + gz * ud[0]) / p[WIDTH];
}

static void minv_times(const double *p, const double *g, double *out) {
    for (int r = 0; r < 8; r++) {
        double acc = 0.0;
        for (int c = 0; c < 8; c++) acc += p[MINV + 8 * r + c] * g[c];
        out[r] = acc;
    }
}

/* jaws._ee_response: a friction force (0, fy, fz) on the pads, shared equally (u_j(s_j) . f / 2
 * on each jaw's hinge) */
static void ee_response(const double *y, const double *p, double fy, double fz, double *acc) {
    double t[3], g[8];
    berth_jaws_cross(p[R3], p[R3 + 1], p[R3 + 2], 0.0, fy, fz, t);
    g[0] = 0.0, g[1] = fy, g[2] = fz, g[3] = t[0], g[4] = t[1], g[5] = t[2];
    for (int jj = 0; jj < 2; jj++) {
        double u[2];
        berth_jaws_pad_lever(p, jj, y[S + jj], u);
        g[6 + jj] = 0.5 * (u[0] * fy + u[1] * fz);
    }
    minv_times(p, g, acc);
}

/* jaws._contact_point_acc: the part linear in the 8 accelerations, levers at the jaws' turn */
static void contact_point_acc(const double *acc, const double *y, const double *p, double *out) {
    double e[3];
    berth_jaws_cross(acc[3], acc[4], acc[5], p[R3], p[R3 + 1], p[R3 + 2], e);
    for (int i = 0; i < 3; i++) out[i] = acc[i] + e[i];
    for (int jj = 0; jj < 2; jj++) {
        double u[2];
        berth_jaws_pad_lever(p, jj, y[S + jj], u);
        out[1] += 0.5 * u[0] * acc[6 + jj];
        out[2] += 0.5 * u[1] * acc[6 + jj];
    }
}

/* grasp.lever_bias: the contact point's acceleration (y, z) from the levers' turn at the jaws'
 * rates s', sum_j u'_j s_j'^2 / 2, into b */
void berth_jaws_lever_bias(const double *p, double rate_sx, double rate_dx, double *b) {
    int sx = JAW[0], dx = JAW[1];
    double a = rate_sx * rate_sx, c = rate_dx * rate_dx;
    b[0] = 0.5 * p[sx + BERTH_J_TURN] * a + 0.5 * p[dx + BERTH_J_TURN] * c;
    b[1] = 0.5 * p[sx + BERTH_J_TURN + 1] * a + 0.5 * p[dx + BERTH_J_TURN + 1] * c;
}

static void target_contact_acc(const double *p, double fx, double fy, double fz, double *out) {
    double t[3], e[3];
    berth_jaws_cross(p[R2], p[R2 + 1], p[R2 + 2], fx, fy, fz, t);
    double ax = t[0] / p[I2], ay = t[1] / p[I2 + 1], az = t[2] / p[I2 + 2];
    berth_jaws_cross(ax, ay, az, p[R2], p[R2 + 1], p[R2 + 2], e);
    out[0] = fx / p[M2] + e[0];
    out[1] = fy / p[M2] + e[1];
    out[2] = fz / p[M2] + e[2];
}

/* Gauss-Jordan inverse with partial pivoting of the 8 x 8 matrix m (destroyed). */
static int invert8(double m[8][8], double inv[8][8]) {
    for (int r = 0; r < 8; r++)
        for (int c = 0; c < 8; c++) inv[r][c] = r == c ? 1.0 : 0.0;
    for (int col = 0; col < 8; col++) {
        int piv = col;
        for (int r = col + 1; r < 8; r++)
            if (fabs(m[r][col]) > fabs(m[piv][col])) piv = r;
        if (m[piv][col] == 0.0) return -1;
        for (int c = 0; c < 8; c++) {
            double t = m[col][c];
            m[col][c] = m[piv][c];
            m[piv][c] = t;
            t = inv[col][c];
            inv[col][c] = inv[piv][c];
            inv[piv][c] = t;
        }
        double d = m[col][col];
        for (int c = 0; c < 8; c++) {
            m[col][c] /= d;
            inv[col][c] /= d;
        }
        for (int r = 0; r < 8; r++) {
            if (r == col) continue;
            double f = m[r][col];
            if (f == 0.0) continue;
            for (int c = 0; c < 8; c++) {
                m[r][c] -= f * m[col][c];
                inv[r][c] -= f * inv[col][c];
            }
        }
    }
    return 0;
}

/* jaws.fill_derived (with extended.fill_derived): the scaled 6 x 6 arm, the jaws' inverse
 * mass matrix (the stick compliance is per state, stick_compliance); 0, or -1 for a singular
 * matrix */
static int jaws_fill_derived(double *p) {
    /* extended.fill_derived: the scaled 6 x 6 arm */
    if (p[ARM6] > 0.5) {
        for (int r = 0; r < 6; r++)
            for (int c = 0; c < 6; c++) {
                p[KM + 6 * r + c] = sqrt(p[KS + r] * p[KS + c]) * p[K0 + 6 * r + c];
                p[CM + 6 * r + c] = sqrt(p[CS + r] * p[CS + c]) * p[C0 + 6 * r + c];
            }
    }
    /* jaws.fill_derived: the 8 x 8 mass matrix of (a3, al3, s_sx'', s_dx'') */
    double m[8][8] = {{0.0}}, minv[8][8];
    for (int i = 0; i < 3; i++) {
        m[i][i] = p[M3];
        m[3 + i][3 + i] = p[I3 + i];
    }
    for (int jj = 0; jj < 2; jj++) {
        int j = JAW[jj];
        double lever = p[j + BERTH_J_LEVER], mass = p[j + BERTH_J_MASS];
        const double *gam = p + j + BERTH_J_GAMMA, *ax = p + j + BERTH_J_AXIS;
        double r[3];
        berth_jaws_cross(p[j + BERTH_J_COM], p[j + BERTH_J_COM + 1], p[j + BERTH_J_COM + 2],
                         gam[0], gam[1], gam[2], r);
        double spin = p[j + BERTH_J_INERTIA] / lever;
        double b[6] = {mass * gam[0], mass * gam[1], mass * gam[2], mass * r[0] + spin * ax[0],
                       mass * r[1] + spin * ax[1], mass * r[2] + spin * ax[2]};
        for (int i = 0; i < 6; i++) m[i][6 + jj] = m[6 + jj][i] = b[i];
        m[6 + jj][6 + jj] = p[j + BERTH_J_HINGE_INERTIA] / (lever * lever);
    }
    if (invert8(m, minv) != 0) return -1;
    for (int r = 0; r < 8; r++)
        for (int c = 0; c < 8; c++) p[MINV + 8 * r + c] = minv[r][c];
    return 0;
}

/* jaws._unit_response: the relative contact acceleration (y, z) of a friction force (0, fy, fz) */
static void unit_response(const double *y, const double *p, double fy, double fz, double *w) {
    double acc[8], a3[3], a2[3];
    ee_response(y, p, fy, fz, acc);
    contact_point_acc(acc, y, p, a3);
    target_contact_acc(p, 0.0, -fy, -fz, a2);
    w[0] = a3[1] - a2[1];
    w[1] = a3[2] - a2[2];
}

/* jaws.stick_compliance: W^-1 (its entries 00, 01, 11) at the jaws' turn in y, W the relative
 * contact acceleration per unit friction (0, fy, fz) on the pads (its opposite on the target) */
static void stick_compliance(const double *y, const double *p, double *wi) {
    double c0[2], c1[2];
    unit_response(y, p, 1.0, 0.0, c0);
    unit_response(y, p, 0.0, 1.0, c1);
    double det = c0[0] * c1[1] - c1[0] * c0[1];
    wi[0] = c1[1] / det;
    wi[1] = -c1[0] / det;
    wi[2] = c0[0] / det;
}

/* jaws.pad_closing: the rolling sphere pad's contact point along e_j, and the lever ratio */
void berth_jaws_pad_closing(const double *p, int jj, double s, double *closing, double *ratio) {
    double curl = p[JAW[jj] + BERTH_J_CURL];
    *closing = s + 0.5 * curl * s * s;
    *ratio = 1.0 + curl * s;
}

void berth_jaws_penetrations(const double *y, const double *p, double *out) {
    double e3[3], e2[3], w3[3], w2[3];
    turned_point(y, TH3, W3, p, R3, e3, w3);
    turned_point(y, TH2, W2, p, R2, e2, w2);
    double rel = y[Q3] + e3[0] - y[Q2] - e2[0];
    double rel_v = y[U3] + w3[0] - y[U2] - w2[0];
    for (int jj = 0; jj < 2; jj++) {
        int j = JAW[jj];
        double k = jj == 0 ? p[KSX] : p[KDX];
        double closing, ratio;
        berth_jaws_pad_closing(p, jj, y[S + jj], &closing, &ratio);
        out[jj] = p[j + BERTH_J_PRELOAD] / k + closing + p[j + BERTH_J_CLOSING] * rel;
        out[2 + jj] = ratio * y[SD + jj] + p[j + BERTH_J_CLOSING] * rel_v;
    }
}

/* jaws.clamp_forces: eq. (2) on the model's own penetrations */
void berth_jaws_clamp_forces(const double *y, const double *p, double *fs, double *fd) {
    double d[4];
    berth_jaws_penetrations(y, p, d);
    *fs = clip0(p[KSX] * d[0] + p[CSX] * d[2]);
    *fd = clip0(p[KDX] * d[1] + p[CDX] * d[3]);
}

/* jaws.accelerations (not locked), with optional external forces at the chaser's and the
 * target's centres of mass: dy[18:36] and dy[38:40]; F_req y, z and N into fr. */
static void jaws_accelerations(const double *y, const double *p, int mode, const double *fext,
                               double *dy, double *fr) {
    double fs, fd;
    berth_jaws_clamp_forces(y, p, &fs, &fd);
    double n_total = fs + fd;
    double xn = fs - fd;
    double fw[6], a[3], c[3], gt[3], g[8], acc[8], b[3], t2[3], al2[3], a2[3], p3[3], e2[3];
    arm_forces(y, p, fw);
    berth_jaws_cross(p[A3], p[A3 + 1], p[A3 + 2], fw[0], fw[1], fw[2], a);
    berth_jaws_cross(p[R3], p[R3 + 1], p[R3 + 2], -xn, 0.0, 0.0, c);
    g[0] = fw[0] - xn, g[1] = fw[1], g[2] = fw[2];
    double couple[6];
    berth_jaws_grasp_couple(y, p, n_total, couple);
    for (int i = 0; i < 3; i++) gt[i] = couple[i];
    for (int i = 0; i < 3; i++) g[3 + i] = a[i] + fw[3 + i] + c[i] + gt[i];
    double q_grasp[2];
    berth_jaws_grasp_jaw_forces(y, p, gt[1], gt[2], q_grasp);
    for (int jj = 0; jj < 2; jj++) {
        int j = JAW[jj];
        double force = jj == 0 ? fs : fd;
        double lever = p[j + BERTH_J_LEVER], closing, ratio;
        berth_jaws_pad_closing(p, jj, y[S + jj], &closing, &ratio);
        g[6 + jj] = p[j + BERTH_J_PRELOAD] - force * ratio + q_grasp[jj]
                    - p[j + BERTH_J_DAMPING] / (lever * lever) * y[SD + jj];
    }
    minv_times(p, g, acc);
    /* chaser: the arm's reaction at b1 */
    berth_jaws_cross(p[B1], p[B1 + 1], p[B1 + 2], fw[0], fw[1], fw[2], b);
    for (int i = 0; i < 3; i++) {
        dy[18 + i] = -fw[i] / p[M1];
        dy[27 + i] = (-b[i] - fw[3 + i]) / p[I1 + i];
    }
    if (fext != NULL)
        for (int i = 0; i < 3; i++) dy[18 + i] += fext[i] / p[M1];
    /* target: X_n at r2 (and its external force), before friction */
    berth_jaws_cross(p[R2], p[R2 + 1], p[R2 + 2], xn, 0.0, 0.0, t2);
    for (int i = 0; i < 3; i++) al2[i] = (t2[i] - gt[i]) / p[I2 + i];
    a2[0] = xn / p[M2], a2[1] = 0.0, a2[2] = 0.0;
    if (fext != NULL)
        for (int i = 0; i < 3; i++) a2[i] += fext[3 + i] / p[M2];
    /* friction at the contact point: the stick force from the free relative acceleration and
     * the levers' turn */
    double bias[2], wi[3];
    contact_point_acc(acc, y, p, p3);
    berth_jaws_lever_bias(p, y[SD], y[SD + 1], bias);
    berth_jaws_cross(al2[0], al2[1], al2[2], p[R2], p[R2 + 1], p[R2 + 2], e2);
    double acy = p3[1] + bias[0] - (a2[1] + e2[1]);
    double acz = p3[2] + bias[1] - (a2[2] + e2[2]);
    stick_compliance(y, p, wi);
    double fry = -(wi[0] * acy + wi[1] * acz);
    double frz = -(wi[1] * acy + wi[2] * acz);
    double vc[3], ff[2], fric[8], tf[3];
    contact_velocity(y, p, vc);
    berth_jaws_friction_force(mode, vc[0], vc[1], vc[2], fry, frz, p[MUD], n_total, p[XYZ] > 0.5,
                              ff);
    ee_response(y, p, ff[0], ff[1], fric);
    for (int i = 0; i < 8; i++) acc[i] += fric[i];
    berth_jaws_cross(p[R2], p[R2 + 1], p[R2 + 2], 0.0, -ff[0], -ff[1], tf);
    dy[21] = a2[0];
    dy[22] = a2[1] + -ff[0] / p[M2];
    dy[23] = a2[2] + -ff[1] / p[M2];
    for (int i = 0; i < 3; i++) {
        dy[30 + i] = al2[i] + tf[i] / p[I2 + i];
        dy[24 + i] = acc[i];
        dy[33 + i] = acc[3 + i];
    }
    dy[SD] = acc[6];
    dy[SD + 1] = acc[7];
    fr[0] = fry;
    fr[1] = frz;
    fr[2] = n_total;
}

/* ---------------------------------------------------------------------------------------- */
/* rigid_pads.py: the pads rigid, one linear constraint per jaw (BERTH_RIGID_PADS)           */
/* ---------------------------------------------------------------------------------------- */
#define NZ BERTH_NZ
static const int Z_STATE[NZ] = BERTH_Z_STATE;

/* rigid_pads._constraints: G (2 x 14), each pad's penetration rate per z, and Gc (2 x 14), the
 * contact points' relative velocity (y, z) per z, at the start state y0 */
static void rigid_constraints(const double *p, const double *y0, double g[2][NZ],
                              double gc[2][NZ]) {
    double r3x = p[R3], r3y = p[R3 + 1], r3z = p[R3 + 2];
    double r2x = p[R2], r2y = p[R2 + 1], r2z = p[R2 + 2];
    for (int r = 0; r < 2; r++)
        for (int c = 0; c < NZ; c++) g[r][c] = gc[r][c] = 0.0;
    for (int jj = 0; jj < 2; jj++) {
        double e = p[JAW[jj] + BERTH_J_CLOSING], closing, ratio;
        g[jj][0] = e, g[jj][4] = e * r3z, g[jj][5] = -e * r3y;
        berth_jaws_pad_closing(p, jj, y0[S + jj], &closing, &ratio);
        g[jj][6 + jj] = ratio;
        g[jj][8] = -e, g[jj][12] = -e * r2z, g[jj][13] = e * r2y;
        gc[0][6 + jj] = 0.5 * p[JAW[jj] + BERTH_J_FRICTION];
        gc[1][6 + jj] = 0.5 * p[JAW[jj] + BERTH_J_FRICTION + 1];
    }
    gc[0][1] = 1.0, gc[0][3] = -r3z, gc[0][5] = r3x;
    gc[1][2] = 1.0, gc[1][3] = r3y, gc[1][4] = -r3x;
    gc[0][9] = -1.0, gc[0][11] = r2z, gc[0][13] = -r2x;
    gc[1][10] = -1.0, gc[1][11] = -r2y, gc[1][12] = r2x;
}

/* x = a^-1 b of a 2 x 2 matrix a for n right-hand sides b (2 x n, row-major), by LU with
 * partial pivoting (LAPACK's gesv); 0, or -1 for a singular a */
static int solve2(const double a[2][2], const double *b, int n, double *x) {
    int top = fabs(a[1][0]) > fabs(a[0][0]);
    double a00 = a[top][0], a01 = a[top][1], a10 = a[1 - top][0], a11 = a[1 - top][1];
    if (a00 == 0.0) return -1;
    double l = a10 * (1.0 / a00), u11 = a11 - l * a01;
    if (u11 == 0.0) return -1;
    for (int c = 0; c < n; c++) {
        double b0 = b[top * n + c], b1 = b[(1 - top) * n + c] - l * b[top * n + c];
        x[n + c] = b1 / u11;
        x[c] = (b0 - x[n + c] * a01) / a00;
    }
    return 0;
}

/* rigid_pads.fill_derived after jaws.fill_derived: the constrained dynamics' constant matrices
 * P, P Gc^T, W, R, R Gc^T, N_pre and h'_j(t0) at the pads' start closings y0[S]; 0 or -1 */
static int rigid_fill_derived(double *p, const double *y0) {
    double minv[NZ][NZ] = {{0.0}}, g[2][NZ], gc[2][NZ], mg[NZ][2], a[2][2], r[2][NZ];
    double proj[NZ][NZ], pg[NZ][2], w[2][2], rg[2][2];
    for (int i = 0; i < 8; i++)
        for (int j = 0; j < 8; j++) minv[i][j] = p[MINV + 8 * i + j];
    for (int i = 0; i < 3; i++) {
        minv[8 + i][8 + i] = 1.0 / p[M2];
        minv[11 + i][11 + i] = 1.0 / p[I2 + i];
    }
    rigid_constraints(p, y0, g, gc);
    for (int i = 0; i < NZ; i++) /* M^-1 G^T */
        for (int j = 0; j < 2; j++) {
            double acc = 0.0;
            for (int k = 0; k < NZ; k++) acc += minv[i][k] * g[j][k];
            mg[i][j] = acc;
        }
    for (int i = 0; i < 2; i++) /* G M^-1 G^T */
        for (int j = 0; j < 2; j++) {
            double acc = 0.0;
            for (int k = 0; k < NZ; k++) acc += g[i][k] * mg[k][j];
            a[i][j] = acc;
        }
    double mgt[2][NZ];
    for (int i = 0; i < 2; i++)
        for (int k = 0; k < NZ; k++) mgt[i][k] = mg[k][i];
    if (solve2(a, &mgt[0][0], NZ, &r[0][0]) != 0) return -1;
    for (int i = 0; i < NZ; i++)
        for (int j = 0; j < NZ; j++) proj[i][j] = minv[i][j] - (mg[i][0] * r[0][j]
                                                                + mg[i][1] * r[1][j]);
    for (int i = 0; i < NZ; i++)
        for (int j = 0; j < 2; j++) {
            double acc = 0.0;
            for (int k = 0; k < NZ; k++) acc += proj[i][k] * gc[j][k];
            pg[i][j] = acc;
        }
    for (int i = 0; i < 2; i++)
        for (int j = 0; j < 2; j++) {
            double acc = 0.0, racc = 0.0;
            for (int k = 0; k < NZ; k++) {
                acc += gc[i][k] * pg[k][j];
                racc += r[i][k] * gc[j][k];
            }
            a[i][j] = acc;
            rg[i][j] = racc;
        }
    const double eye[4] = {1.0, 0.0, 0.0, 1.0};
    if (solve2(a, eye, 2, &w[0][0]) != 0) return -1;
    for (int i = 0; i < NZ; i++) {
        for (int j = 0; j < NZ; j++) p[BERTH_P_PROJ + NZ * i + j] = proj[i][j];
        p[BERTH_P_PG + 2 * i] = pg[i][0];
        p[BERTH_P_PG + 2 * i + 1] = pg[i][1];
    }
    p[BERTH_P_W] = w[0][0], p[BERTH_P_W + 1] = w[0][1], p[BERTH_P_W + 2] = w[1][1];
    for (int i = 0; i < 2; i++)
        for (int k = 0; k < NZ; k++) p[BERTH_P_R + NZ * i + k] = r[i][k];
    for (int i = 0; i < 4; i++) p[BERTH_P_RG + i] = rg[i / 2][i % 2];
    p[BERTH_P_N_PRE] = p[JAW[0] + BERTH_J_PRELOAD] / g[0][6] + p[JAW[1] + BERTH_J_PRELOAD] / g[1][7];
    p[BERTH_P_H0] = g[0][6], p[BERTH_P_H0 + 1] = g[1][7];
    return 0;
}

/* rigid_pads.lever_ratio: h'_j(t0) / h'(s_j), a force on the closing s_j on its state y[S + j] */
static double lever_ratio(const double *p, int jj, const double *y) {
    double h0 = p[BERTH_P_H0 + jj];
    return h0 / sqrt(1.0 + 2.0 * p[JAW[jj] + BERTH_J_CURL] * h0 * y[S + jj]);
}

/* rigid_pads.applied_forces: every force but the pads' normal forces and friction (chaser u1,
 * w1, then z), the grasp's couple bounded by n_grasp; the target's external force (at its
 * centre of mass) on its u2 rows, so that the constraint carries it */
static void rigid_applied_forces(const double *y, const double *p, double n_grasp,
                                 const double *fext, double *q) {
    double fw[6], a[3], b[3], couple[6], qg[2];
    arm_forces(y, p, fw);
    berth_jaws_cross(p[A3], p[A3 + 1], p[A3 + 2], fw[0], fw[1], fw[2], a);
    berth_jaws_cross(p[B1], p[B1 + 1], p[B1 + 2], fw[0], fw[1], fw[2], b);
    berth_jaws_grasp_couple(y, p, n_grasp, couple);
    berth_jaws_grasp_jaw_forces(y, p, couple[1], couple[2], qg);
    for (int i = 0; i < 3; i++) {
        q[i] = -fw[i];
        q[3 + i] = -b[i] - fw[3 + i];
        q[6 + i] = fw[i];
        q[9 + i] = a[i] + fw[3 + i] + couple[i];
        q[14 + i] = fext != NULL ? fext[3 + i] : 0.0;
        q[17 + i] = -couple[i];
    }
    for (int jj = 0; jj < 2; jj++) {
        int j = JAW[jj];
        double k = lever_ratio(p, jj, y), lever = p[j + BERTH_J_LEVER];
        q[12 + jj] = k * (p[j + BERTH_J_PRELOAD] + qg[jj]
                          - k * p[j + BERTH_J_DAMPING] / (lever * lever) * y[SD + jj]);
    }
}

/* rigid_pads._row: row r of the 14-column matrix at p[start] times the z part of q */
static double zrow(const double *p, int start, int r, const double *q) {
    double acc = 0.0;
    for (int c = 0; c < NZ; c++) acc += p[start + NZ * r + c] * q[6 + c];
    return acc;
}

/* rigid_pads.solve's contact acceleration: column col of P Gc^T dotted with the z part of q */
static double pg_dot(const double *p, int col, const double *q) {
    double acc = 0.0;
    for (int k = 0; k < NZ; k++) acc += p[BERTH_P_PG + 2 * k + col] * q[6 + k];
    return acc;
}

/* rigid_pads.solve: dy[18:36] and dy[38:40] in mode; F_req y, z and N into fr, each pad's
 * normal force (the constraints' multipliers) into pads */
static void rigid_solve(const double *y, const double *p, int mode, const double *fext,
                        double *dy, double *fr, double *pads) {
    double q[20], vc[3], u[2];
    rigid_applied_forces(y, p, p[BERTH_P_N_PRE], fext, q);
    for (int i = 0; i < 3; i++) { /* chaser: the arm's reaction at b1 */
        dy[18 + i] = q[i] / p[M1];
        dy[27 + i] = q[3 + i] / p[I1 + i];
    }
    if (fext != NULL)
        for (int i = 0; i < 3; i++) dy[18 + i] += fext[i] / p[M1];
    double acy = pg_dot(p, 0, q), acz = pg_dot(p, 1, q);
    const double *w = p + BERTH_P_W, *rg = p + BERTH_P_RG;
    double fry = -(w[0] * acy + w[1] * acz);
    double frz = -(w[1] * acy + w[2] * acz);
    double n_sx = zrow(p, BERTH_P_R, 0, q), n_dx = zrow(p, BERTH_P_R, 1, q);
    double gy_n = rg[0] + rg[2], gz_n = rg[1] + rg[3], ffy, ffz, n_total;
    contact_velocity(y, p, vc);
    if (mode == BERTH_STICK) {
        ffy = fry, ffz = frz;
        n_total = n_sx + n_dx + gy_n * ffy + gz_n * ffz;
    } else {
        berth_jaws_friction_force(mode, vc[0], vc[1], vc[2], fry, frz, p[MUD], 1.0, p[XYZ] > 0.5,
                                  u);
        n_total = (n_sx + n_dx) / (1.0 - gy_n * u[0] - gz_n * u[1]);
        ffy = n_total * u[0], ffz = n_total * u[1];
    }
    for (int k = 0; k < NZ; k++)
        dy[Z_STATE[k]] = (zrow(p, BERTH_P_PROJ, k, q) + p[BERTH_P_PG + 2 * k] * ffy
                          + p[BERTH_P_PG + 2 * k + 1] * ffz);
    pads[0] = n_sx + rg[0] * ffy + rg[1] * ffz;
    pads[1] = n_dx + rg[2] * ffy + rg[3] * ffz;
    fr[0] = fry;
    fr[1] = frz;
    fr[2] = n_total;
}

/* rigid_pads.stick_reset: the impulse -W v_c at the contact, on the constraint: z += P Gc^T p */
static void rigid_stick_reset(double *y, const double *p) {
    double v[3];
    const double *w = p + BERTH_P_W;
    contact_velocity(y, p, v);
    double py = -(w[0] * v[1] + w[1] * v[2]);
    double pz = -(w[1] * v[1] + w[2] * v[2]);
    for (int k = 0; k < NZ; k++)
        y[Z_STATE[k]] += p[BERTH_P_PG + 2 * k] * py + p[BERTH_P_PG + 2 * k + 1] * pz;
}

/* ---------------------------------------------------------------------------------------- */
/* The model of this build: the jaws' compliant pads, or rigid pads (BERTH_RIGID_PADS)        */
/* ---------------------------------------------------------------------------------------- */
int berth_fill_derived(double *p, const double *y0) {
    if (jaws_fill_derived(p) != 0) return -1;
    return BERTH_RIGID_PADS ? rigid_fill_derived(p, y0) : 0;
}

static void accelerations(const double *y, const double *p, int mode, const double *fext,
                          double *dy, double *fr) {
    double pads[2];
    if (BERTH_RIGID_PADS)
        rigid_solve(y, p, mode, fext, dy, fr, pads);
    else
        jaws_accelerations(y, p, mode, fext, dy, fr);
}

/* Compliant: eq. (2) (jaws.clamp_forces). Rigid: the constraints' multipliers with the
 * friction of the mode the contact velocity gives, stick inside the band and slip outside
 * (rigid_pads.pad_forces, what berth simulate writes). */
void berth_clamp_forces(const double *y, const double *p, const double *fext, double *fs,
                        double *fd) {
    if (!BERTH_RIGID_PADS) {
        berth_jaws_clamp_forces(y, p, fs, fd);
        return;
    }
    double v[3], scratch[N], fr[3], pads[2];
    contact_velocity(y, p, v);
    int slips = berth_jaws_outside_band(v[0], v[1], v[2], p[EPSV], p[XYZ] > 0.5);
    int mode = slips ? BERTH_SLIP : BERTH_STICK;
    rigid_solve(y, p, mode, fext, scratch, fr, pads);
    *fs = pads[0];
    *fd = pads[1];
}

/* jaws.rhs, rigid_pads.rhs (the grasp's cone bounded by N_pre there) */
void berth_rhs(const double *y, const double *p, int mode, const double *fext, double *dy,
               double *fr) {
    for (int i = 0; i < 18; i++) dy[i] = y[18 + i];
    dy[S] = y[SD];
    dy[S + 1] = y[SD + 1];
    accelerations(y, p, mode, fext, dy, fr);
    slip_rates(y, p, BERTH_RIGID_PADS ? p[BERTH_P_N_PRE] : fr[2], dy);
}

static void switch_values_with(int mode, const double *y, const double *p, const double *fr,
                               const double *v0, double *g) {
    double v[3];
    contact_velocity(y, p, v);
    berth_jaws_switch_functions(mode, v[0], v[1], v[2], fr[0], fr[1], p[MUS], p[EPSV], p[XYZ] > 0.5,
                     fr[2], v0[0], v0[1], v0[2], g);
}

static void stick_reset(double *y, const double *p) {
    double v[3], d[8], t[3], wi[3];
    if (BERTH_RIGID_PADS) {
        rigid_stick_reset(y, p);
        return;
    }
    contact_velocity(y, p, v);
    stick_compliance(y, p, wi);
    double py = -(wi[0] * v[1] + wi[1] * v[2]);
    double pz = -(wi[1] * v[1] + wi[2] * v[2]);
    ee_response(y, p, py, pz, d);
    for (int i = 0; i < 3; i++) {
        y[U3 + i] += d[i];
        y[W3 + i] += d[3 + i];
    }
    y[SD] += d[6];
    y[SD + 1] += d[7];
    y[U2 + 1] -= py / p[M2];
    y[U2 + 2] -= pz / p[M2];
    berth_jaws_cross(p[R2], p[R2 + 1], p[R2 + 2], 0.0, -py, -pz, t);
    for (int i = 0; i < 3; i++) y[W2 + i] += t[i] / p[I2 + i];
}

static int enter_band(double *y, const double *p, const double *fext) {
    double scratch[N], fr[3], v[3];
    stick_reset(y, p);
    accelerations(y, p, BERTH_STICK, fext, scratch, fr);
    contact_velocity(y, p, v);
    return berth_jaws_band_mode(v[0], fr[0], fr[1], p[MUS], p[EPSV], p[XYZ] > 0.5, fr[2]);
}

static int initial_mode(double *y, const double *p, const double *fext) {
    double v[3];
    contact_velocity(y, p, v);
    if (berth_jaws_outside_band(v[0], v[1], v[2], p[EPSV], p[XYZ] > 0.5)) return BERTH_SLIP;
    return enter_band(y, p, fext);
}

void berth_trace_states(const double *y, const double *p, double *out) {
    for (int i = 0; i < 9; i++) {
        out[i] = y[i];
        out[9 + i] = y[18 + i];
    }
    if (p[EE_RIGID] > 0.5) { /* extended.channels: a point rigid with the gripper */
        double d[3], v[3];
        turned_point(y, TH3, W3, p, EE_POINT, d, v);
        for (int i = 0; i < 3; i++) {
            out[6 + i] += d[i];
            out[15 + i] += v[i];
        }
        return;
    }
    for (int jj = 0; jj < 2; jj++) { /* jaws.ee_com_shift: the whole centre of mass */
        int j = JAW[jj];
        for (int i = 0; i < 3; i++) {
            double g = p[j + BERTH_J_MASS] * p[j + BERTH_J_GAMMA + i] / p[M3];
            out[6 + i] += y[S + jj] * g;
            out[15 + i] += y[SD + jj] * g;
        }
    }
}

/* ---------------------------------------------------------------------------------------- */
/* integrate/fixed.py                                                                        */
/* ---------------------------------------------------------------------------------------- */
static int reverses(const double *tmp, const double *p, const double *v0) {
    double v[3];
    contact_velocity(tmp, p, v);
    return v[1] * v0[1] + v[2] * v0[2] <= 0.0;
}

int berth_start(double *y, const double *p, const double *fext, double *k1) {
    double fr[3];
    int mode = initial_mode(y, p, fext);
    berth_rhs(y, p, mode, fext, k1, fr);
    return mode;
}

int berth_substep(double *y, const double *p, int mode, double h, const double *fext,
                  double *k1, double work[4][BERTH_N_STATE]) {
    double *k2 = work[0], *k3 = work[1], *k4 = work[2], *tmp = work[3];
    double v0[3], fr[3], g[2];
    int slip = mode == BERTH_SLIP, crossed = 0;
    contact_velocity(y, p, v0);
    /* fixed.rk4_update */
    for (int i = 0; i < N; i++) tmp[i] = y[i] + 0.5 * h * k1[i];
    crossed |= slip && reverses(tmp, p, v0);
    berth_rhs(tmp, p, mode, fext, k2, fr);
    for (int i = 0; i < N; i++) tmp[i] = y[i] + 0.5 * h * k2[i];
    crossed |= slip && reverses(tmp, p, v0);
    berth_rhs(tmp, p, mode, fext, k3, fr);
    for (int i = 0; i < N; i++) tmp[i] = y[i] + h * k3[i];
    crossed |= slip && reverses(tmp, p, v0);
    berth_rhs(tmp, p, mode, fext, k4, fr);
    for (int i = 0; i < N; i++) y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    berth_rhs(y, p, mode, fext, k1, fr);
    /* fixed.switch */
    switch_values_with(mode, y, p, fr, v0, g);
    if (crossed) g[1] = -1.0;
    if ((g[0] < g[1] ? g[0] : g[1]) > 0.0) return mode;
    int next = berth_jaws_next_mode(mode, g[0], g[1]);
    if (next < 0) next = enter_band(y, p, fext);
    berth_rhs(y, p, next, fext, k1, fr);
    return next;
}

int berth_advance(double *y, double *k1, const double *p, int mode, double step,
                  int64_t substeps, const double *fext, double work[4][BERTH_N_STATE]) {
    double h = step / (double)substeps;
    for (int64_t i = 0; i < substeps; i++) mode = berth_substep(y, p, mode, h, fext, k1, work);
    return mode;
}
