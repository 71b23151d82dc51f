/* Batched sampled-data engine: n runs of one loop structure (same plant kernels, timing,
 * converters and limits; own parameters, controller, noise and initial state) advanced
 * together, state laid out structure-of-arrays so that the plant kernels vectorize across
 * runs.
 *
 * Per run it follows the single-run engine (engine.c, contract in magbearing.sim.engine)
 * operation for operation: the same sensor, controller, actuator and delay order, the same
 * RK4 expressions, the same finiteness and event checks after each RK4 step. A plant whose
 * kernels are block kernels run with n = 1 by the single-run engine therefore gives the
 * same numbers in either engine (tests/unit/test_batch_engine.py). A run that stops keeps
 * its last state and takes no further part; the block ends when every run has stopped or
 * the last sample is done. Faults (cfg->faults) are not supported here (the caller
 * refuses them). */
#include <math.h>
#include <string.h>
#include "magbearing.h"
#include "batch.h"

#define KERNEL __attribute__((optimize("no-trapping-math")))

/* the block's plant: block kernels, or the single-run plants one run at a time */
static void rhs_all(const mb_block_plant *pl, int n, double t, const double *x, const double *u,
                    double *dx, double *scratch)
{
    int l, i;
    if (pl->rhs) { pl->rhs(n, t, x, u, pl->params, dx); return; }
    for (l = 0; l < n; l++) {
        double *xl = scratch, *ul = xl + pl->nx, *dl = ul + pl->nu;
        for (i = 0; i < pl->nx; i++) xl[i] = x[i * n + l];
        for (i = 0; i < pl->nu; i++) ul[i] = u[i * n + l];
        pl->lanes[l].rhs(t, xl, ul, pl->lanes[l].params, dl);
        for (i = 0; i < pl->nx; i++) dx[i * n + l] = dl[i];
    }
}

static void output_all(const mb_block_plant *pl, int n, double t, const double *x,
                       const double *u, double *y, double *scratch)
{
    int l, i;
    if (pl->output) { pl->output(n, t, x, u, pl->params, y); return; }
    for (l = 0; l < n; l++) {
        double *xl = scratch, *ul = xl + pl->nx, *yl = ul + pl->nu;
        for (i = 0; i < pl->nx; i++) xl[i] = x[i * n + l];
        for (i = 0; i < pl->nu; i++) ul[i] = u[i * n + l];
        pl->lanes[l].output(t, xl, ul, pl->lanes[l].params, yl);
        for (i = 0; i < pl->ny; i++) y[i * n + l] = yl[i];
    }
}

static int has_event(const mb_block_plant *pl)
{
    return pl->rhs ? pl->event != NULL : pl->has_event;
}

static void event_all(const mb_block_plant *pl, int n, double t, const double *x, double *g,
                      double *scratch)
{
    int l, i;
    if (pl->rhs) { pl->event(n, t, x, pl->params, g); return; }
    for (l = 0; l < n; l++) {
        double *xl = scratch;
        for (i = 0; i < pl->nx; i++) xl[i] = x[i * n + l];
        g[l] = pl->lanes[l].event(t, xl, pl->lanes[l].params);
    }
}

/* one classical RK4 step of every run; runs with live[l] == 0 keep their state */
static KERNEL void rk4_block(const mb_block_plant *pl, int n, double t, double h, double *x,
                             const double *u, const double *live, double *k1, double *k2,
                             double *k3, double *k4, double *xt, double *scratch)
{
    const int m = pl->nx * n;
    int i, r, l;
    rhs_all(pl, n, t, x, u, k1, scratch);
    for (i = 0; i < m; i++) xt[i] = x[i] + 0.5 * h * k1[i];
    rhs_all(pl, n, t + 0.5 * h, xt, u, k2, scratch);
    for (i = 0; i < m; i++) xt[i] = x[i] + 0.5 * h * k2[i];
    rhs_all(pl, n, t + 0.5 * h, xt, u, k3, scratch);
    for (i = 0; i < m; i++) xt[i] = x[i] + h * k3[i];
    rhs_all(pl, n, t + h, xt, u, k4, scratch);
    for (r = 0; r < pl->nx; r++) {
        for (l = 0; l < n; l++) {
            const int j = r * n + l;
            const double xn = x[j] + h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
            x[j] = live[l] != 0.0 ? xn : x[j];
        }
    }
}

int mb_run_block(const mb_block_plant *pl, const mb_controller *ctrl, const mb_config *cfg,
                 mb_block_run *br, double *work)
{
    const int nx = pl->nx, nu = pl->nu, ny = pl->ny, n = br->n;
    const long ns = cfg->n_samples;
    const double h = cfg->ts / cfg->substeps;
    double *k1 = work, *k2 = k1 + nx * n, *k3 = k2 + nx * n, *k4 = k3 + nx * n;
    double *xt = k4 + nx * n, *y = xt + nx * n, *ucmd = y + ny * n, *live = ucmd + nu * n;
    double *g_prev = live + n, *g = g_prev + n, *scratch = g + n;   /* scratch: nx+nu+ny+nx */
    double *yl = scratch + 2 * nx + nu + ny, *ul = yl + ny;
    const int event = has_event(pl);
    long k;
    int l, i, s, n_live = 0, stopped = 0;
    for (l = 0; l < n; l++) {
        live[l] = br->status[l] == 0 ? 1.0 : 0.0;
        n_live += br->status[l] == 0;
        for (i = 0; i < nx; i++) br->peak[i * n + l] = 0.0;
        br->samples[l] = 0;
        br->faults[l] = 0;
    }
    for (k = 0; k < ns && n_live > 0; k++) {
        const double tk = (double)k * cfg->ts;
        output_all(pl, n, tk, br->x, br->u_held, y, scratch);
        for (l = 0; l < n; l++) {
            if (live[l] == 0.0) continue;
            /* sensors */
            for (i = 0; i < ny; i++) {
                double v = y[i * n + l];
                if (br->noise) v += br->noise[((long)l * ns + k) * ny + i];
                yl[i] = mb_quantize(v, cfg->adc_bits[i], cfg->adc_lo[i], cfg->adc_hi[i]);
            }
            /* controller and actuators */
            if (cfg->controller_on) {
                if (ctrl[l].step(ctrl[l].state, ctrl[l].config, tk, yl, ul)) br->faults[l]++;
                for (i = 0; i < nu; i++) {
                    double v = ul[i];
                    if (!(v == v)) v = 0.0;
                    if (cfg->injection) v += cfg->injection[k * nu + i];
                    if (v < cfg->u_lo[i]) v = cfg->u_lo[i];
                    if (v > cfg->u_hi[i]) v = cfg->u_hi[i];
                    ul[i] = mb_quantize(v, cfg->dac_bits[i], cfg->u_lo[i], cfg->u_hi[i]);
                }
            } else {
                for (i = 0; i < nu; i++) ul[i] = br->u_held[i * n + l];
            }
            for (i = 0; i < nu; i++) {
                ucmd[i * n + l] = ul[i];
                if (cfg->delay) {
                    br->u_held[i * n + l] = br->u_next[i * n + l];
                    br->u_next[i * n + l] = ul[i];
                } else {
                    br->u_held[i * n + l] = ul[i];
                }
            }
            /* log and peaks of the sample */
            for (i = 0; i < nx; i++) {
                const double a = fabs(br->x[i * n + l]);
                if (a > br->peak[i * n + l]) br->peak[i * n + l] = a;
            }
            if (br->log_x) {
                const long r = (long)l * ns + k;
                for (i = 0; i < nx; i++) br->log_x[r * nx + i] = br->x[i * n + l];
                for (i = 0; i < ny; i++) br->log_y[r * ny + i] = yl[i];
                for (i = 0; i < nu; i++) br->log_u_cmd[r * nu + i] = ul[i];
                for (i = 0; i < nu; i++) br->log_u_app[r * nu + i] = br->u_held[i * n + l];
            }
            br->samples[l] = k + 1;
        }
        /* plant between samples */
        if (event) event_all(pl, n, tk, br->x, g_prev, scratch);
        for (s = 0; s < cfg->substeps; s++) {
            const double ta = tk + s * h, tb = tk + (s + 1) * h;
            rk4_block(pl, n, ta, h, br->x, br->u_held, live, k1, k2, k3, k4, xt, scratch);
            if (event) event_all(pl, n, tb, br->x, g, scratch);
            for (l = 0; l < n; l++) {
                int finite = 1;
                if (live[l] == 0.0) continue;
                for (i = 0; i < nx; i++) finite &= isfinite(br->x[i * n + l]) != 0;
                if (!finite) {
                    br->status[l] = 2; br->t_end[l] = tb;
                } else if (event && g[l] <= 0.0) {
                    const double frac = (g_prev[l] > 0.0) ? g_prev[l] / (g_prev[l] - g[l]) : 0.0;
                    br->status[l] = 1; br->t_end[l] = ta + frac * h;
                } else {
                    if (event) g_prev[l] = g[l];
                    continue;
                }
                live[l] = 0.0; n_live--; stopped++;
            }
        }
    }
    for (l = 0; l < n; l++)
        if (br->status[l] == 0) br->t_end[l] = (double)br->samples[l] * cfg->ts;
    return stopped;
}
