/* The composed LPM, every grasp free-running, and its fixed-step scheme (berth_assembly.h).
 * Each function names the Python function it mirrors; the order of the floating-point
 * operations is the same, so that the two implementations agree to rounding.
 *
 * The jaws' physics of each grasp is berth_model.c's (the bundled FMU's jaws model, itself
 * berthcli/models/jaws.py and grasp.py), called through berth_jaws.h on the grasp's local state
 * and its jaws-model vector, as assembly_kernel calls jaws.py; berth_model.c is a unit of its
 * own in the cooperative FMU's build. */
#include "berth_assembly.h"
#include "berth_jaws.h"

#include <math.h>
#include <stddef.h>

/* the jaws model's layout (berth_layout.h), as berth_model.c names it */
#define Q2 BERTH_Y_Q2
#define Q3 BERTH_Y_Q3
#define S BERTH_Y_S
#define SD BERTH_Y_SD
#define SIGMA BERTH_Y_SIGMA
#define W2 BERTH_Y_W2
#define W3 BERTH_Y_W3
#define CG BERTH_P_C_G
#define TORSION BERTH_P_TORSION
#define CONE BERTH_P_CONE

static const int JAW[2] = {BERTH_P_JAW_SX, BERTH_P_JAW_DX};

#define A_NB BERTH_A_NB
#define A_NA BERTH_A_NA
#define A_NG BERTH_A_NG
#define A_NJ BERTH_A_NJ
#define A_ND BERTH_A_ND
#define A_O_MINV BERTH_A_O_MINV
#define A_O_ARM BERTH_A_O_ARM
#define A_O_GRASP BERTH_A_O_GRASP
#define A_O_JAW BERTH_A_O_JAW

static int mode_of(int mode, int g) {
    for (int i = 0; i < g; i++) mode /= 3;
    return mode % 3;
}

static int pow3(int g) {
    int r = 1;
    for (int i = 0; i < g; i++) r *= 3;
    return r;
}

/* assembly_pack.grasp_at */
static int grasp_at(const double *p, int g) {
    return (int)p[A_O_GRASP] + (BERTH_A_G_JAC + 5 * (int)p[A_ND]) * g;
}

/* assembly_pack.velocity_index */
static int velocity_index(int c, int half, int nj) {
    return c < half ? half + c : half + c + 2 * nj;
}

/* assembly_pack.jaws_at */
static const double *jaws_at(const double *p, int k) {
    return p + (int)p[A_O_JAW] + BERTH_A_JAW_SIZE * k;
}

/* ---------------------------------------------------------------------------------------- */
/* aux: v0 (3G) | Q (ND) | acceleration scratch (ND) | friction (2G) | F_req (2G) | W (4G^2) |  */
/* its right-hand side (2G) | the rows' grasps (G) | the solve's result (2G) | the arms' (18) |  */
/* each grasp's N, X_n (2G) | the slip rates (3J) | a local state | the free-running grasps'   */
/* tangential rows at the state (4 ND each) (assembly_kernel._aux, _turned)                   */
/* ---------------------------------------------------------------------------------------- */
typedef struct {
    int q, tmp, fr, req, rows, out, arms, clamps, slip, local, turned;
} AuxLayout;

static AuxLayout aux_layout(const double *p) {
    int nd = (int)p[A_ND], ng = (int)p[A_NG], nj = (int)p[A_NJ];
    AuxLayout a;
    a.q = 3 * ng;
    a.tmp = a.q + nd;
    a.fr = a.q + 2 * nd;
    a.req = a.fr + 2 * ng;
    a.rows = a.fr + 4 * ng + 4 * ng * ng + 2 * ng;
    a.out = a.rows + ng;
    a.arms = a.out + 2 * ng;
    a.clamps = a.rows + 3 * ng + 18;
    a.slip = a.clamps + 2 * ng;
    a.local = a.slip + 3 * nj;
    a.turned = a.local + BERTH_N_STATE;
    return a;
}

/* assembly_pack.turn_rows: each free-running grasp's tangential rows and M^-1 J_t^T at the
 * state y into block (4 ND each, as packed): the packed ones with the jaw columns at the jaws'
 * turn, u_j(s_j) / 2, and M^-1 J_t^T moved by M^-1's jaw columns times that change (where it
 * is one: the grasp pose's levers stay as packed, to the bit) */
static void turn_rows(const double *y, const double *p, double *block) {
    int nb = (int)p[A_NB], nd = (int)p[A_ND], om = (int)p[A_O_MINV];
    for (int g = 0; g < (int)p[A_NG]; g++) {
        int o = grasp_at(p, g), k = (int)p[o + BERTH_A_G_JAW];
        if (k < 0) continue;
        double *t = block + 4 * nd * k;
        for (int c = 0; c < 4 * nd; c++) t[c] = p[o + BERTH_A_G_JAC + nd + c];
        const double *pl = jaws_at(p, k);
        for (int jj = 0; jj < 2; jj++) {
            int col = 6 * nb + 2 * k + jj;
            double u[2];
            berth_jaws_pad_lever(pl, jj, y[12 * nb + 2 * k + jj], u);
            for (int r = 0; r < 2; r++) {
                double turned = 0.5 * u[r];
                double d = turned - t[nd * r + col];
                if (d == 0.0) continue; /* the grasp pose's levers ([friction] levers = "pose") */
                t[nd * r + col] = turned;
                for (int c = 0; c < nd; c++) t[nd * (2 + r) + c] += p[om + nd * c + col] * d;
            }
        }
    }
}

/* assembly_pack.tangent_rows: grasp g's [J_t (2 ND), M^-1 J_t^T (2 ND)], packed or (with jaws)
 * at the state (aux's block, filled by turn_rows) */
static const double *tangent_rows(const double *p, const double *aux, int g) {
    int nd = (int)p[A_ND], o = grasp_at(p, g), k = (int)p[o + BERTH_A_G_JAW];
    if (k < 0) return p + o + BERTH_A_G_JAC + nd;
    return aux + aux_layout(p).turned + 4 * nd * k;
}

/* assembly_pack.lever_bias: grasp g's tangential contact acceleration beyond J v',
 * sum_j u'_j s_j'^2 / 2 (zero without jaws or turn; grasp.lever_bias), into b */
static void lever_bias(const double *y, const double *p, int g, double *b) {
    int k = (int)p[grasp_at(p, g) + BERTH_A_G_JAW];
    b[0] = b[1] = 0.0;
    if (k < 0) return;
    int rates = 12 * (int)p[A_NB] + 2 * (int)p[A_NJ] + 2 * k;
    berth_jaws_lever_bias(jaws_at(p, k), y[rates], y[rates + 1], b);
}

/* assembly_pack.contact_velocity: J_g v at the state (the tangential rows as turn_rows left
 * them in aux) */
void berth_asm_contact_velocity(const double *y, const double *p, const double *aux, int g,
                                double *v) {
    int half = 6 * (int)p[A_NB], nd = (int)p[A_ND], nj = (int)p[A_NJ];
    int o = grasp_at(p, g) + BERTH_A_G_JAC;
    const double *t = tangent_rows(p, aux, g);
    double vn = 0.0, vt = 0.0, vb = 0.0;
    for (int c = 0; c < nd; c++) {
        double vc = y[velocity_index(c, half, nj)];
        vn += p[o + c] * vc;
        vt += t[c] * vc;
        vb += t[nd + c] * vc;
    }
    v[0] = vn, v[1] = vt, v[2] = vb;
}

/* assembly_pack.local_state: grasp (offset o, jaws k)'s jaws-model state into yl */
static void local_state(const double *y, const double *p, int o, int k, double *yl) {
    int nb = (int)p[A_NB], nj = (int)p[A_NJ];
    int e = (int)p[o + BERTH_A_G_EE], tg = (int)p[o + BERTH_A_G_TG];
    int ax = o + BERTH_A_G_AX;
    for (int blk = 0; blk < 4; blk++) { /* q, th, u, w */
        int base = 3 * nb * blk;
        for (int r = 0; r < 3; r++) {
            double ye = 0.0, yt = 0.0;
            for (int c = 0; c < 3; c++) {
                ye += p[ax + 3 * r + c] * y[base + 3 * e + c];
                yt += p[ax + 3 * r + c] * y[base + 3 * tg + c];
            }
            yl[Q3 + 9 * blk + r] = ye;
            yl[Q2 + 9 * blk + r] = yt;
        }
    }
    int n = 12 * nb;
    for (int jj = 0; jj < 2; jj++) {
        yl[S + jj] = y[n + 2 * k + jj];
        yl[SD + jj] = y[n + 2 * nj + 2 * k + jj];
    }
    for (int a = 0; a < 3; a++) yl[SIGMA + a] = y[n + 4 * nj + 3 * k + a];
}

/* assembly_jaws.jaw_terms: (G_x, G_y, G_z, Q_sx, Q_dx, sigma'_x, sigma'_y, sigma'_z) */
static void jaw_terms(const double *yl, const double *pl, double fs, double fd, int captured,
                      double *t) {
    double gx = 0.0, gy = 0.0, gz = 0.0, share[2] = {0.0, 0.0}, rx = 0.0, ry = 0.0, rz = 0.0;
    if (captured) {
        double full[6];
        berth_jaws_grasp_couple(yl, pl, fs + fd, full);
        gx = full[0], gy = full[1], gz = full[2];
        berth_jaws_grasp_jaw_forces(yl, pl, gy, gz, share);
        if (pl[TORSION] > 0.0 && pl[CONE] > 0.5) { /* grasp.has_cone, grasp.slip_rate */
            rx = pl[CG] > 0.0 ? (full[0] - full[3]) / pl[CG] : 0.0;
            ry = pl[CG + 1] > 0.0 ? (full[1] - full[4]) / pl[CG + 1] : 0.0;
            rz = pl[CG + 2] > 0.0 ? (full[2] - full[5]) / pl[CG + 2] : 0.0;
        }
    } else if (pl[TORSION] > 0.0 && pl[CONE] > 0.5) { /* grasp.open_slip_rates */
        double w[2];
        berth_jaws_grasp_turn(yl, pl, SD, w);
        rx = yl[W3] - yl[W2];
        ry = yl[W3 + 1] - yl[W2 + 1] + w[0];
        rz = yl[W3 + 2] - yl[W2 + 2] + w[1];
    }
    int sx = JAW[0], dx = JAW[1];
    double a_sx = captured ? pl[sx + BERTH_J_PRELOAD] : 0.0;
    double a_dx = captured ? pl[dx + BERTH_J_PRELOAD] : 0.0;
    double closing, ratio_sx, ratio_dx;
    berth_jaws_pad_closing(pl, 0, yl[S], &closing, &ratio_sx);
    berth_jaws_pad_closing(pl, 1, yl[S + 1], &closing, &ratio_dx);
    double lsx = pl[sx + BERTH_J_LEVER], ldx = pl[dx + BERTH_J_LEVER];
    t[0] = gx, t[1] = gy, t[2] = gz;
    t[3] = a_sx - fs * ratio_sx + share[0] - pl[sx + BERTH_J_DAMPING] / (lsx * lsx) * yl[SD];
    t[4] = a_dx - fd * ratio_dx + share[1] - pl[dx + BERTH_J_DAMPING] / (ldx * ldx) * yl[SD + 1];
    t[5] = rx, t[6] = ry, t[7] = rz;
}

/* assembly_kernel._arms: q (ND) = the arms' wrenches at their points */
static void arms(const double *y, const double *p, double *q, double *scratch) {
    int nb = (int)p[A_NB], na = (int)p[A_NA];
    for (int i = 0; i < (int)p[A_ND]; i++) q[i] = 0.0;
    int th = 3 * nb, u = 6 * nb, w = 9 * nb;
    double *d = scratch, *v = scratch + 6, *wr = scratch + 12;
    for (int a = 0; a < na; a++) {
        int o = (int)p[A_O_ARM] + BERTH_A_ARM_SIZE * a;
        int rt = (int)p[o], tp = (int)p[o + 1];
        double b0 = p[o + 2], b1 = p[o + 3], b2 = p[o + 4];
        double a0 = p[o + 5], a1 = p[o + 6], a2 = p[o + 7];
        double ta[3], tb[3], va[3], vb[3], mt[3], mr[3];
        berth_jaws_cross(y[th + 3 * tp], y[th + 3 * tp + 1], y[th + 3 * tp + 2], a0, a1, a2, ta);
        berth_jaws_cross(y[th + 3 * rt], y[th + 3 * rt + 1], y[th + 3 * rt + 2], b0, b1, b2, tb);
        berth_jaws_cross(y[w + 3 * tp], y[w + 3 * tp + 1], y[w + 3 * tp + 2], a0, a1, a2, va);
        berth_jaws_cross(y[w + 3 * rt], y[w + 3 * rt + 1], y[w + 3 * rt + 2], b0, b1, b2, vb);
        for (int k = 0; k < 3; k++) {
            d[k] = y[3 * tp + k] + ta[k] - y[3 * rt + k] - tb[k];
            d[3 + k] = y[th + 3 * tp + k] - y[th + 3 * rt + k];
            v[k] = y[u + 3 * tp + k] + va[k] - y[u + 3 * rt + k] - vb[k];
            v[3 + k] = y[w + 3 * tp + k] - y[w + 3 * rt + k];
        }
        for (int r = 0; r < 6; r++) {
            double acc = 0.0;
            for (int c = 0; c < 6; c++)
                acc -= p[o + 8 + 6 * r + c] * d[c] + p[o + 44 + 6 * r + c] * v[c];
            wr[r] = acc;
        }
        berth_jaws_cross(a0, a1, a2, wr[0], wr[1], wr[2], mt);
        berth_jaws_cross(b0, b1, b2, wr[0], wr[1], wr[2], mr);
        for (int k = 0; k < 3; k++) {
            q[3 * tp + k] += wr[k];
            q[3 * rt + k] -= wr[k];
            q[th + 3 * tp + k] += mt[k] + wr[3 + k];
            q[th + 3 * rt + k] -= mr[k] + wr[3 + k];
        }
    }
}

/* assembly_kernel._applied, every grasp free-running; then the external forces on the bodies'
 * translations (fext, 3 per body, or NULL) */
static void applied(const double *y, const double *p, double *aux, double tau,
                    const double *fext, double *q) {
    int nb = (int)p[A_NB], ng = (int)p[A_NG];
    int half = 6 * nb, th = 3 * nb;
    AuxLayout al = aux_layout(p);
    turn_rows(y, p, aux + al.turned);
    arms(y, p, q, aux + al.arms);
    double *clamps = aux + al.clamps, *slip = aux + al.slip, *yl = aux + al.local;
    for (int g = 0; g < ng; g++) {
        int o = grasp_at(p, g);
        int e = (int)p[o + BERTH_A_G_EE], tg = (int)p[o + BERTH_A_G_TG];
        int ax = o + BERTH_A_G_AX;
        int k = (int)p[o + BERTH_A_G_JAW];
        const double *pl = jaws_at(p, k);
        double fs, fd, t[8];
        local_state(y, p, o, k, yl);
        berth_jaws_clamp_forces(yl, pl, &fs, &fd);
        clamps[2 * g] = fs + fd, clamps[2 * g + 1] = fs - fd;
        jaw_terms(yl, pl, fs, fd, tau >= p[o + BERTH_A_G_CAP], t);
        for (int i = 0; i < 3; i++) {
            double c = p[ax + i] * t[0] + p[ax + 3 + i] * t[1] + p[ax + 6 + i] * t[2];
            q[th + 3 * e + i] += c;
            q[th + 3 * tg + i] -= c;
            slip[3 * k + i] = t[5 + i];
        }
        for (int c = 0; c < half; c++) q[c] -= (fs - fd) * p[o + BERTH_A_G_JAC + c];
        q[half + 2 * k] += t[3];
        q[half + 2 * k + 1] += t[4];
    }
    if (fext != NULL)
        for (int i = 0; i < 3 * nb; i++) q[i] += fext[i];
}

/* assembly_kernel._add_friction: q += J_t,g^T (fy, fz) */
static void add_friction(const double *p, const double *aux, int g, double fy, double fz,
                         double *q) {
    const double *t = tangent_rows(p, aux, g);
    for (int c = 0; c < (int)p[A_ND]; c++) q[c] += t[c] * fy + t[(int)p[A_ND] + c] * fz;
}

/* assembly_kernel._solve_rows: -W^-1 (J_t x + b) over the tangential rows of rows[:n_rows] at
 * y (weighted: x = M^-1 vec, b the jaws' lever bias; else x = vec, b = 0) */
static void solve_rows(const double *y, const double *p, double *aux, const double *rows,
                       int n_rows, const double *vec, int weighted, double *out) {
    int ng = (int)p[A_NG], nd = (int)p[A_ND];
    int m = 2 * n_rows;
    double *w = aux + 3 * ng + 2 * nd + 4 * ng;
    double *b = w + 4 * ng * ng;
    for (int i = 0; i < m; i++) {
        int gi = (int)rows[i / 2];
        const double *ti = tangent_rows(p, aux, gi);
        int oi = nd * (i % 2), ki = 2 * nd + nd * (i % 2);
        int src = weighted ? ki : oi; /* J_t M^-1 vec = (M^-1 J_t^T)^T vec, M symmetric */
        double acc = 0.0;
        for (int c = 0; c < nd; c++) acc += ti[src + c] * vec[c];
        if (weighted && (int)p[grasp_at(p, gi) + BERTH_A_G_JAW] >= 0) {
            double bias[2];
            lever_bias(y, p, gi, bias);
            if (bias[i % 2] != 0.0) acc += bias[i % 2]; /* the levers turn */
        }
        b[i] = -acc;
        for (int j = 0; j < m; j++) {
            const double *tj = tangent_rows(p, aux, (int)rows[j / 2]);
            int kj = 2 * nd + nd * (j % 2);
            double acc2 = 0.0;
            for (int c = 0; c < nd; c++) acc2 += ti[oi + c] * tj[kj + c];
            w[i * m + j] = acc2;
        }
    }
    for (int k = 0; k < m; k++) { /* elimination with partial pivoting */
        int piv = k;
        for (int i = k + 1; i < m; i++)
            if (fabs(w[i * m + k]) > fabs(w[piv * m + k])) piv = i;
        if (piv != k) {
            for (int j = 0; j < m; j++) {
                double tmp = w[k * m + j];
                w[k * m + j] = w[piv * m + j];
                w[piv * m + j] = tmp;
            }
            double tmp = b[k];
            b[k] = b[piv];
            b[piv] = tmp;
        }
        for (int i = k + 1; i < m; i++) {
            double f = w[i * m + k] / w[k * m + k];
            for (int j = k; j < m; j++) w[i * m + j] -= f * w[k * m + j];
            b[i] -= f * b[k];
        }
    }
    for (int i = m - 1; i >= 0; i--) {
        double acc = b[i];
        for (int j = i + 1; j < m; j++) acc -= w[i * m + j] * out[j];
        out[i] = acc / w[i * m + i];
    }
}

/* assembly_kernel._friction: friction into q (the applied forces), each grasp's friction and
 * F_req into aux */
static void asm_friction(const double *y, const double *p, double *aux, int mode, double *q) {
    int ng = (int)p[A_NG], nd = (int)p[A_ND];
    AuxLayout al = aux_layout(p);
    double *fr = aux + al.fr, *req = aux + al.req, *rows = aux + al.rows, *tmp = aux + al.tmp;
    double *out = aux + al.out, *normal = aux + al.clamps;
    int n_stuck = 0;
    for (int g = 0; g < ng; g++) {
        fr[2 * g] = fr[2 * g + 1] = req[2 * g] = req[2 * g + 1] = 0.0;
        if (mode_of(mode, g) == BERTH_STICK) rows[n_stuck++] = g;
    }
    for (int g = 0; g < ng; g++) {
        if (mode_of(mode, g) == BERTH_SLIP) {
            int o = grasp_at(p, g);
            double v[3], ff[2];
            berth_asm_contact_velocity(y, p, aux, g, v);
            berth_jaws_friction_force(BERTH_SLIP, v[0], v[1], v[2], 0.0, 0.0, p[o + BERTH_A_G_MUD],
                           normal[2 * g], p[o + BERTH_A_G_XYZ] > 0.5, ff);
            fr[2 * g] = ff[0], fr[2 * g + 1] = ff[1];
        }
    }
    for (int g = 0; g < ng; g++) {
        if (mode_of(mode, g) != BERTH_STICK) {
            for (int c = 0; c < nd; c++) tmp[c] = q[c];
            for (int k = 0; k < ng; k++)
                if (k != g && mode_of(mode, k) == BERTH_SLIP)
                    add_friction(p, aux, k, fr[2 * k], fr[2 * k + 1], tmp);
            rows[n_stuck] = g;
            solve_rows(y, p, aux, rows, n_stuck + 1, tmp, 1, out);
            req[2 * g] = out[2 * n_stuck], req[2 * g + 1] = out[2 * n_stuck + 1];
        }
    }
    for (int g = 0; g < ng; g++) {
        if (mode_of(mode, g) == BERTH_BREAKAWAY) {
            int o = grasp_at(p, g);
            double v[3], ff[2];
            berth_asm_contact_velocity(y, p, aux, g, v);
            berth_jaws_friction_force(BERTH_BREAKAWAY, v[0], v[1], v[2], req[2 * g], req[2 * g + 1],
                           p[o + BERTH_A_G_MUD], normal[2 * g], p[o + BERTH_A_G_XYZ] > 0.5, ff);
            fr[2 * g] = ff[0], fr[2 * g + 1] = ff[1];
        }
    }
    for (int g = 0; g < ng; g++)
        if (mode_of(mode, g) != BERTH_STICK) add_friction(p, aux, g, fr[2 * g], fr[2 * g + 1], q);
    n_stuck = 0;
    for (int g = 0; g < ng; g++) /* rows[] was overwritten by the F_req solves */
        if (mode_of(mode, g) == BERTH_STICK) rows[n_stuck++] = g;
    if (n_stuck > 0) {
        solve_rows(y, p, aux, rows, n_stuck, q, 1, out);
        for (int i = 0; i < n_stuck; i++) {
            int g = (int)rows[i];
            fr[2 * g] = req[2 * g] = out[2 * i];
            fr[2 * g + 1] = req[2 * g + 1] = out[2 * i + 1];
            add_friction(p, aux, g, out[2 * i], out[2 * i + 1], q);
        }
    }
}

/* assembly_kernel.rhs */
void berth_asm_rhs(const double *y, const double *p, double *aux, int mode, double tau,
                   const double *fext, double *dy) {
    int half = 6 * (int)p[A_NB], n_dof = (int)p[A_ND], nj = (int)p[A_NJ];
    AuxLayout al = aux_layout(p);
    double *q = aux + al.q;
    applied(y, p, aux, tau, fext, q);
    asm_friction(y, p, aux, mode, q);
    int om = (int)p[A_O_MINV];
    for (int i = 0; i < half; i++) dy[i] = y[half + i];
    for (int i = 0; i < 2 * nj; i++) dy[2 * half + i] = y[2 * half + 2 * nj + i];
    for (int i = 0; i < n_dof; i++) {
        double acc = 0.0;
        for (int c = 0; c < n_dof; c++) acc += p[om + n_dof * i + c] * q[c];
        dy[velocity_index(i, half, nj)] = acc;
    }
    for (int i = 0; i < 3 * nj; i++) dy[2 * half + 4 * nj + i] = aux[al.slip + i];
}

/* assembly_kernel.velocity */
void berth_asm_velocity(const double *y, const double *p, double *aux) {
    turn_rows(y, p, aux + aux_layout(p).turned);
    for (int g = 0; g < (int)p[A_NG]; g++) berth_asm_contact_velocity(y, p, aux, g, aux + 3 * g);
}

/* assembly_kernel._grasp_switches (F_req and N in aux from the last solve at y) */
static void grasp_switches(int mode, const double *y, const double *p, const double *aux, int g,
                           double *sw) {
    int o = grasp_at(p, g);
    AuxLayout al = aux_layout(p);
    double v[3];
    berth_asm_contact_velocity(y, p, aux, g, v);
    berth_jaws_switch_functions(mode_of(mode, g), v[0], v[1], v[2], aux[al.req + 2 * g],
                     aux[al.req + 2 * g + 1], p[o + BERTH_A_G_MUS], p[o + BERTH_A_G_EPS],
                     p[o + BERTH_A_G_XYZ] > 0.5, aux[al.clamps + 2 * g], aux[3 * g],
                     aux[3 * g + 1], aux[3 * g + 2], sw);
}

/* assembly_kernel.switches, each grasp's pair */
void berth_asm_switches(int mode, const double *y, const double *p, double *aux, double tau,
                        const double *fext, double *sw) {
    AuxLayout al = aux_layout(p);
    applied(y, p, aux, tau, fext, aux + al.q);
    asm_friction(y, p, aux, mode, aux + al.q);
    for (int g = 0; g < (int)p[A_NG]; g++) grasp_switches(mode, y, p, aux, g, sw + 2 * g);
}

/* assembly_kernel._stop */
int berth_asm_stop(double *y, const double *p, double *aux, int entering, int mode) {
    int ng = (int)p[A_NG], half = 6 * (int)p[A_NB], n_dof = (int)p[A_ND], nj = (int)p[A_NJ];
    AuxLayout al = aux_layout(p);
    double *rows = aux + al.rows, *vel = aux + al.tmp, *out = aux + al.out;
    int n_rows = 0, new_mode = 0;
    for (int g = 0; g < ng; g++) {
        int m = mode_of(mode, g);
        if (((entering >> g) & 1) || m == BERTH_STICK)
            rows[n_rows++] = g;
        else
            new_mode += m * pow3(g);
    }
    for (int c = 0; c < n_dof; c++) vel[c] = y[velocity_index(c, half, nj)];
    turn_rows(y, p, aux + al.turned);
    solve_rows(y, p, aux, rows, n_rows, vel, 0, out);
    for (int i = 0; i < n_rows; i++) { /* v += M^-1 J_t^T impulse */
        const double *t = tangent_rows(p, aux, (int)rows[i]);
        for (int c = 0; c < n_dof; c++)
            y[velocity_index(c, half, nj)] += (t[2 * n_dof + c] * out[2 * i]
                                               + t[3 * n_dof + c] * out[2 * i + 1]);
    }
    return new_mode;
}

/* assembly_kernel._enter */
int berth_asm_enter(double *y, const double *p, double *aux, double tau, const double *fext,
                    int entering, int mode) {
    int stuck = berth_asm_stop(y, p, aux, entering, mode);
    AuxLayout al = aux_layout(p);
    applied(y, p, aux, tau, fext, aux + al.q);
    asm_friction(y, p, aux, stuck, aux + al.q);
    int new_mode = stuck;
    for (int g = 0; g < (int)p[A_NG]; g++) {
        if ((entering >> g) & 1) {
            int o = grasp_at(p, g);
            double v[3];
            berth_asm_contact_velocity(y, p, aux, g, v);
            int m = berth_jaws_band_mode(v[0], aux[al.req + 2 * g], aux[al.req + 2 * g + 1],
                              p[o + BERTH_A_G_MUS], p[o + BERTH_A_G_EPS],
                              p[o + BERTH_A_G_XYZ] > 0.5, aux[al.clamps + 2 * g]);
            new_mode += m * pow3(g);
        }
    }
    return new_mode;
}

/* assembly_kernel.initial_mode */
int berth_asm_initial_mode(double *y, const double *p, double *aux, double tau,
                           const double *fext) {
    int entering = 0, mode = 0;
    turn_rows(y, p, aux + aux_layout(p).turned);
    for (int g = 0; g < (int)p[A_NG]; g++) {
        int o = grasp_at(p, g);
        double v[3];
        berth_asm_contact_velocity(y, p, aux, g, v);
        if (berth_jaws_outside_band(v[0], v[1], v[2], p[o + BERTH_A_G_EPS],
                                    p[o + BERTH_A_G_XYZ] > 0.5))
            mode += BERTH_SLIP * pow3(g);
        else
            entering |= 1 << g;
    }
    return entering ? berth_asm_enter(y, p, aux, tau, fext, entering, mode) : mode;
}

/* assembly_kernel.next_mode */
int berth_asm_next_mode(int mode, double *y, const double *p, double *aux, double tau,
                        const double *fext) {
    AuxLayout al = aux_layout(p);
    applied(y, p, aux, tau, fext, aux + al.q);
    asm_friction(y, p, aux, mode, aux + al.q);
    int new_mode = 0, entering = 0;
    for (int g = 0; g < (int)p[A_NG]; g++) {
        int m = mode_of(mode, g);
        double sw[2];
        grasp_switches(mode, y, p, aux, g, sw);
        if ((sw[0] < sw[1] ? sw[0] : sw[1]) <= BERTH_A_SIMULTANEOUS) {
            m = berth_jaws_next_mode(m, sw[0], sw[1]);
            if (m < 0) {
                entering |= 1 << g;
                m = BERTH_STICK; /* berth_asm_enter decides */
            }
        }
        new_mode += m * pow3(g);
    }
    return entering ? berth_asm_enter(y, p, aux, tau, fext, entering, new_mode) : new_mode;
}

/* assembly.jaw_channels of grasp g: jaws.clamp_forces and jaws.penetrations on its state */
void berth_asm_clamps(const double *y, const double *p, int g, double *force, double *pen,
                      double *rate) {
    double yl[BERTH_N_STATE] = {0.0}, d[4];
    int o = grasp_at(p, g), k = (int)p[o + BERTH_A_G_JAW];
    const double *pl = jaws_at(p, k);
    local_state(y, p, o, k, yl);
    berth_jaws_clamp_forces(yl, pl, &force[0], &force[1]);
    berth_jaws_penetrations(yl, pl, d);
    pen[0] = d[0], pen[1] = d[1], rate[0] = d[2], rate[1] = d[3];
}

/* ---------------------------------------------------------------------------------------- */
/* integrate/fixed.py over the composition: every stage at its own time since t0 (tau), each  */
/* slip grasp's reversal test against its own v0, the joint band entry at the substep's end   */
/* ---------------------------------------------------------------------------------------- */
int berth_asm_start(double *y, const double *p, double *aux, double tau, const double *fext,
                    double *k1) {
    int mode = berth_asm_initial_mode(y, p, aux, tau, fext);
    berth_asm_rhs(y, p, aux, mode, tau, fext, k1);
    return mode;
}

/* the slip grasps whose contact velocity (y, z) at the stage state tmp points against their
 * v0 (aux[3 g ..], the substep's start), as a bit mask */
static int reversed(const double *tmp, const double *p, double *aux, int mode) {
    int mask = 0;
    turn_rows(tmp, p, aux + aux_layout(p).turned);
    for (int g = 0; g < (int)p[A_NG]; g++) {
        if (mode_of(mode, g) != BERTH_SLIP) continue;
        double v[3];
        berth_asm_contact_velocity(tmp, p, aux, g, v);
        if (v[1] * aux[3 * g + 1] + v[2] * aux[3 * g + 2] <= 0.0) mask |= 1 << g;
    }
    return mask;
}

/* the switch test at the substep's end (F_req and N in aux from the last rhs at y in mode):
 * the new mode (y reset in place where grasps enter the band), *any = 1 when a grasp switched */
static int switched(double *y, const double *p, double *aux, int mode, double tau,
                    const double *fext, int crossed, int *any) {
    int ng = (int)p[A_NG], new_mode = 0, entering = 0;
    double sw[2 * BERTH_A_N_GRASPS];
    turn_rows(y, p, aux + aux_layout(p).turned);
    for (int g = 0; g < ng; g++) {
        grasp_switches(mode, y, p, aux, g, sw + 2 * g);
        if ((crossed >> g) & 1) sw[2 * g + 1] = -1.0; /* a reversal within the substep */
        if ((sw[2 * g] < sw[2 * g + 1] ? sw[2 * g] : sw[2 * g + 1]) <= 0.0) *any = 1;
    }
    if (!*any) return mode;
    for (int g = 0; g < ng; g++) {
        int m = mode_of(mode, g);
        if ((sw[2 * g] < sw[2 * g + 1] ? sw[2 * g] : sw[2 * g + 1]) <= 0.0) {
            m = berth_jaws_next_mode(m, sw[2 * g], sw[2 * g + 1]);
            if (m < 0) {
                entering |= 1 << g;
                m = BERTH_STICK; /* berth_asm_enter decides */
            }
        }
        new_mode += m * pow3(g);
    }
    return entering ? berth_asm_enter(y, p, aux, tau, fext, entering, new_mode) : new_mode;
}

int berth_asm_substep(double *y, const double *p, double *aux, int mode, double tau, double h,
                      const double *fext, double *k1, double work[4][BERTH_A_N_STATE]) {
    double *k2 = work[0], *k3 = work[1], *k4 = work[2], *tmp = work[3];
    int n = BERTH_A_N_STATE, crossed = 0;
    berth_asm_velocity(y, p, aux);
    for (int i = 0; i < n; i++) tmp[i] = y[i] + 0.5 * h * k1[i];
    crossed |= reversed(tmp, p, aux, mode);
    berth_asm_rhs(tmp, p, aux, mode, tau + 0.5 * h, fext, k2);
    for (int i = 0; i < n; i++) tmp[i] = y[i] + 0.5 * h * k2[i];
    crossed |= reversed(tmp, p, aux, mode);
    berth_asm_rhs(tmp, p, aux, mode, tau + 0.5 * h, fext, k3);
    for (int i = 0; i < n; i++) tmp[i] = y[i] + h * k3[i];
    crossed |= reversed(tmp, p, aux, mode);
    berth_asm_rhs(tmp, p, aux, mode, tau + h, fext, k4);
    for (int i = 0; i < n; i++) y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    berth_asm_rhs(y, p, aux, mode, tau + h, fext, k1);
    int any = 0, next = switched(y, p, aux, mode, tau + h, fext, crossed, &any);
    if (any) berth_asm_rhs(y, p, aux, next, tau + h, fext, k1);
    return next;
}

int berth_asm_advance(double *y, double *k1, const double *p, double *aux, int mode, double tau,
                      double step, int64_t substeps, const double *fext,
                      double work[4][BERTH_A_N_STATE]) {
    double h = step / (double)substeps;
    for (int64_t j = 0; j < substeps; j++)
        mode = berth_asm_substep(y, p, aux, mode, tau + (double)j * h, h, fext, k1, work);
    return mode;
}
