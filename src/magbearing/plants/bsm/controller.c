/* Slice-motor controller step, compiled twin of magbearing.plants.bsm.controller. */
#include <math.h>
#include <string.h>
#include "magbearing.h"

void bsm_ctrl_reset(bsm_ctrl_state *s)
{
    memset(s, 0, sizeof(*s));
}

double bsm_speed_reference(const bsm_ctrl_config *c, double t, double *w_dot)
{
    const double *v = c->prof;
    *w_dot = 0.0;
    if (c->profile == 1) {
        if (t <= v[2]) return v[0];
        if (t >= v[3]) return v[1];
        *w_dot = (v[1] - v[0]) / (v[3] - v[2]);
        return v[0] + *w_dot * (t - v[2]);
    }
    if (c->profile == 2) {
        double arg = 2.0 * 3.141592653589793 * v[2] * t;
        *w_dot = v[1] * 2.0 * 3.141592653589793 * v[2] * cos(arg);
        return v[0] + v[1] * sin(arg);
    }
    return v[0];
}

int bsm_ctrl_step(void *sv, const void *cv, double t, const double *y, double *u)
{
    bsm_ctrl_state *s = (bsm_ctrl_state *)sv;
    const bsm_ctrl_config *c = (const bsm_ctrl_config *)cv;
    const int n = c->nxi;
    const double i_x = y[0], i_y = y[1], i_m = y[2], px = y[3], py = y[4], phi = y[5], w = y[6];
    double a[2], out[2][2], alpha[2], beta, f = 0.0, xi_new[40], wc = w;
    double m_a[40 * 40], m_b[40 * 2], m_c[2 * 40], m_d[4];
    int j = 0, ax, r, k;
    const double *Ac0, *Bc0, *Cc0, *Dc0;
    const double c2 = cos(2.0 * phi), s2 = sin(2.0 * phi);
    bsm_accel(c, i_x, i_y, px, py, c2, s2, a);
    if (c->n_omega > 1) {
        const double *g = c->omega_grid;
        if (!(wc >= g[0] && wc <= g[c->n_omega - 1])) {
            s->clamped++;
            wc = (wc > g[c->n_omega - 1]) ? g[c->n_omega - 1] : g[0];
        }
        while (j < c->n_omega - 2 && wc >= g[j + 1]) j++;
        f = (wc - g[j]) / (g[j + 1] - g[j]);
    }
    {
        const int off = t >= c->im_off_time;
        Ac0 = (off ? c->Ac_off : c->Ac) + (long)j * n * n;
        Bc0 = (off ? c->Bc_off : c->Bc) + (long)j * n * 2;
        Cc0 = (off ? c->Cc_off : c->Cc) + (long)j * 2 * n;
        Dc0 = (off ? c->Dc_off : c->Dc) + (long)j * 4;
    }
    if (f != 0.0) {
        /* interpolate the tables first (as the Python twin does), then one product */
        const int na = n * n, nb = n * 2, nd = 4;
        for (k = 0; k < na; k++) m_a[k] = (1.0 - f) * Ac0[k] + f * Ac0[na + k];
        for (k = 0; k < nb; k++) m_b[k] = (1.0 - f) * Bc0[k] + f * Bc0[nb + k];
        for (k = 0; k < nb; k++) m_c[k] = (1.0 - f) * Cc0[k] + f * Cc0[nb + k];
        for (k = 0; k < nd; k++) m_d[k] = (1.0 - f) * Dc0[k] + f * Dc0[nd + k];
        Ac0 = m_a; Bc0 = m_b; Cc0 = m_c; Dc0 = m_d;
    }
    for (ax = 0; ax < 2; ax++) {
        const double ym[2] = { ax == 0 ? px : py, a[ax] };
        double *xi = s->xi[ax];
        for (r = 0; r < 2; r++) {
            double acc = 0.0;
            for (k = 0; k < n; k++) acc += Cc0[r * n + k] * xi[k];
            for (k = 0; k < 2; k++) acc += Dc0[r * 2 + k] * ym[k];
            out[ax][r] = acc;
        }
        for (r = 0; r < n; r++) {
            double acc = 0.0;
            for (k = 0; k < n; k++) acc += Ac0[r * n + k] * xi[k];
            for (k = 0; k < 2; k++) acc += Bc0[r * 2 + k] * ym[k];
            xi_new[r] = acc;
        }
        memcpy(xi, xi_new, sizeof(double) * n);
    }
    /* the linearizing feedback uses the speed as clamped to the schedule */
    bsm_alpha(c, i_x, i_y, px, py, c2, s2, out[0][1], out[1][1], wc, alpha, &beta);
    u[0] = alpha[0] + beta * out[0][0];
    u[1] = alpha[1] + beta * out[1][0];
    s->last_nu[0] = out[0][0];
    s->last_nu[1] = out[1][0];
    s->last_vhat[0] = out[0][1];
    s->last_vhat[1] = out[1][1];
    {
        double w_dot, w_ref = bsm_speed_reference(c, t, &w_dot);
        double i_ff = (c->drive_k_load * w_ref * fabs(w_ref) + c->drive_inertia * w_dot)
                      / c->drive_k_torque;
        double u_ff = c->drive_R_A * i_ff + c->drive_k_emf * w_ref;
        double e = w - w_ref;
        u[2] = u_ff - c->k_drive[0] * (i_m - i_ff) - c->k_drive[1] * e - c->k_drive[2] * s->sigma;
        s->sigma += c->ts * e;
    }
    return 0;
}
