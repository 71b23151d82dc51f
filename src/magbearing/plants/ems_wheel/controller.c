/* EMS-wheel controller step and force allocation, compiled twin of
 * magbearing.plants.ems_wheel.controller and magbearing.plants.ems_wheel.allocation (same steps, same
 * order of operations). */
#include <math.h>
#include <string.h>
#include "controller.h"

void ems_ctrl_reset(ems_ctrl_state *s)
{
    memset(s, 0, sizeof(*s));
}

static const double EMS_COLS[4][3] = {{1.0, 0.0, -1.0}, {1.0, 1.0, 0.0}, {1.0, 0.0, 1.0},
                                      {1.0, -1.0, 0.0}};
/* supports in the order of itertools.combinations(range(4), k), k = 1, 2, 3 */
static const int EMS_SUP_N[14] = {1, 1, 1, 1, 2, 2, 2, 2, 2, 2, 3, 3, 3, 3};
static const int EMS_SUP[14][3] = {{0}, {1}, {2}, {3}, {0, 1}, {0, 2}, {0, 3}, {1, 2}, {1, 3},
                                   {2, 3}, {0, 1, 2}, {0, 1, 3}, {0, 2, 3}, {1, 2, 3}};

static int ems_solve_small(int n, double a[3][4], double *x)
{
    int c, r, k;
    for (c = 0; c < n; c++) {
        int piv = c;
        for (r = c + 1; r < n; r++)
            if (fabs(a[r][c]) > fabs(a[piv][c])) piv = r;
        if (fabs(a[piv][c]) < 1e-14) return 1;
        if (piv != c) {
            double tmp[4];
            memcpy(tmp, a[c], sizeof(tmp));
            memcpy(a[c], a[piv], sizeof(tmp));
            memcpy(a[piv], tmp, sizeof(tmp));
        }
        for (r = c + 1; r < n; r++) {
            double m = a[r][c] / a[c][c];
            for (k = c; k < n + 1; k++) a[r][k] -= m * a[c][k];
        }
    }
    for (r = n - 1; r >= 0; r--) {
        double s = a[r][n];
        for (k = r + 1; k < n; k++) s -= a[r][k] * x[k];
        x[r] = s / a[r][r];
    }
    return 0;
}

static void ems_nnls_scaled(const double *bs, double *best_f)
{
    double best_r = bs[0] * bs[0] + bs[1] * bs[1] + bs[2] * bs[2], best_n = 0.0;
    int q, i, j, r;
    for (j = 0; j < 4; j++) best_f[j] = 0.0;
    for (q = 0; q < 14; q++) {
        const int n = EMS_SUP_N[q];
        double a[3][4], sol[3] = {0.0, 0.0, 0.0}, f[4] = {0.0, 0.0, 0.0, 0.0}, res[3], rr, nn, tol, mn;
        for (i = 0; i < n; i++) {
            const double *ci = EMS_COLS[EMS_SUP[q][i]];
            double acc = 0.0;
            for (j = 0; j < n; j++) {
                const double *cj = EMS_COLS[EMS_SUP[q][j]];
                acc = 0.0;
                for (r = 0; r < 3; r++) acc += ci[r] * cj[r];
                a[i][j] = acc;
            }
            acc = 0.0;
            for (r = 0; r < 3; r++) acc += ci[r] * bs[r];
            a[i][n] = acc;
        }
        if (ems_solve_small(n, a, sol)) continue;
        mn = sol[0];
        for (i = 1; i < n; i++) if (sol[i] < mn) mn = sol[i];
        if (mn < 0.0) continue;
        for (i = 0; i < n; i++) f[EMS_SUP[q][i]] = sol[i];
        for (r = 0; r < 3; r++) {
            double acc = 0.0;
            for (j = 0; j < 4; j++) acc += EMS_COLS[j][r] * f[j];
            res[r] = bs[r] - acc;
        }
        rr = res[0] * res[0] + res[1] * res[1] + res[2] * res[2];
        nn = f[0] * f[0] + f[1] * f[1] + f[2] * f[2] + f[3] * f[3];
        tol = 1e-12 * best_r;
        if (rr < best_r - tol || (rr <= best_r + tol && nn < best_n)) {
            memcpy(best_f, f, sizeof(f));
            best_r = rr;
            best_n = nn;
        }
    }
}

int ems_allocate(const double *b, double w_e, double *f)
{
    const double q = 0.25 * b[0];
    double lo, hi, mn;
    int j;
    f[0] = q - 0.5 * b[2] / w_e;
    f[1] = q + 0.5 * b[1] / w_e;
    f[2] = q + 0.5 * b[2] / w_e;
    f[3] = q - 0.5 * b[1] / w_e;
    mn = f[0];
    for (j = 1; j < 4; j++) if (f[j] < mn) mn = f[j];
    if (mn >= 0.0) return 0;
    lo = (-f[0] > -f[2]) ? -f[0] : -f[2];
    hi = (f[1] < f[3]) ? f[1] : f[3];
    if (lo <= hi) {
        double a = (lo > 0.0) ? lo : ((hi < 0.0) ? hi : 0.0);
        f[0] += a;
        f[1] -= a;
        f[2] += a;
        f[3] -= a;
        for (j = 0; j < 4; j++) if (!(f[j] > 0.0)) f[j] = 0.0;
        return 1;
    }
    {
        double bs[3];
        bs[0] = b[0];
        bs[1] = b[1] / w_e;
        bs[2] = b[2] / w_e;
        ems_nnls_scaled(bs, f);
    }
    return 2;
}

int ems_ctrl_step(void *sv, const void *cv, double t, const double *y, double *u)
{
    ems_ctrl_state *s = (ems_ctrl_state *)sv;
    const ems_ctrl_config *c = (const ems_ctrl_config *)cv;
    const double l1 = y[0], l2 = y[1], l3 = y[2], l4 = y[3];
    double meas[3], b[3], force[4], gaps[4], f_ach[4], ramp, weight, tol, w;
    int j, kase, clipped = 0, floored = 0;
    meas[0] = (4.0 * c->sensor_gap_rest - (l1 + l2 + l3 + l4)) / 4.0;
    meas[1] = (l3 + l4 - l1 - l2) / (4.0 * c->w_s);
    meas[2] = (l1 + l4 - l2 - l3) / (4.0 * c->w_s);
    if (c->ramp_time <= 0.0) {
        ramp = 1.0;
    } else {
        ramp = t / c->ramp_time;
        if (ramp > 1.0) ramp = 1.0;
    }
    for (j = 0; j < 3; j++) {
        const double e = c->ref[j] * ramp - meas[j];
        const double xd = c->deriv_on_measurement ? -meas[j] : e;
        const double excess = s->u_dem[j] - s->u_ach[j];
        double a;
        if (!s->started) s->xprev[j] = xd;
        if (c->anti_windup == 1 && s->sat[j] && e * excess > 0.0) {
            /* clamp: hold the integral */
        } else if (c->anti_windup == 2 && s->sat[j] && c->ki[j] > 0.0) {
            s->integ[j] += c->ts * (e - excess / (c->ki[j] * c->tracking_time));
        } else {
            s->integ[j] += c->ts * e;
        }
        a = c->tf[j] / (c->tf[j] + c->ts);
        s->dfilt[j] = a * s->dfilt[j] + (xd - s->xprev[j]) / (c->tf[j] + c->ts);
        s->xprev[j] = xd;
        s->u_dem[j] = c->kp[j] * e + c->ki[j] * s->integ[j] + c->kd[j] * s->dfilt[j];
    }
    s->started = 1;
    weight = c->mass * c->gravity;
    b[0] = s->u_dem[0] + weight;
    b[1] = s->u_dem[1];
    b[2] = s->u_dem[2];
    kase = ems_allocate(b, c->w_e, force);
    s->samples++;
    if (kase == 1) s->shifted++;
    if (kase == 2) s->nnls++;
    s->last_case = kase;
    w = c->w_e;
    gaps[0] = c->gap_rest - meas[0] + w * meas[2];
    gaps[1] = c->gap_rest - meas[0] - w * meas[1];
    gaps[2] = c->gap_rest - meas[0] - w * meas[2];
    gaps[3] = c->gap_rest - meas[0] + w * meas[1];
    for (j = 0; j < 4; j++) {
        double gap = gaps[j], i;
        if (gap <= c->gap_floor) {
            gap = c->gap_floor;
            floored = 1;
        }
        i = gap * sqrt(force[j] / c->k_mag);
        if (i > c->current_limit) {
            i = c->current_limit;
            clipped = 1;
        }
        u[j] = i;
        f_ach[j] = c->k_mag * i * i / (gap * gap);
        s->force[j] = force[j];
    }
    s->clipped += clipped;
    s->gap_floor += floored;
    s->u_ach[0] = f_ach[0] + f_ach[1] + f_ach[2] + f_ach[3] - weight;
    s->u_ach[1] = w * (f_ach[1] - f_ach[3]);
    s->u_ach[2] = w * (f_ach[2] - f_ach[0]);
    tol = 1e-9 * (1.0 + fabs(b[0]));
    for (j = 0; j < 3; j++) {
        double lim = (j == 0) ? tol : tol * w;
        s->sat[j] = fabs(s->u_dem[j] - s->u_ach[j]) > lim;
    }
    return (kase == 2 || clipped) ? 1 : 0;
}
