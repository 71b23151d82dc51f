/* The levitated ball, compiled twin of magbearing_ball/model.py (same operations in the
 * same order, so that both round alike). */
#include "model.h"

static double ball_floor_force(double g, double v, const ball_params *p)
{
    const double d = g - p->g_max;
    if (d > 0.0) {
        const double n = p->floor_k * d * (1.0 + p->floor_lambda * v);
        if (n > 0.0) return n;
    }
    return 0.0;
}

static double ball_magnet_force(double g, double i, const ball_params *p)
{
    const double gf = g > 0.5 * p->g_min ? g : 0.5 * p->g_min;
    return p->k_mag * i * i / (gf * gf);
}

void ball_rhs(double t, const double *x, const double *u, const void *pv, double *dx)
{
    const ball_params *p = (const ball_params *)pv;
    const double g = x[0], v = x[1], i = x[2];
    (void)t;
    dx[0] = v;
    dx[1] = p->gravity - (ball_magnet_force(g, i, p) + ball_floor_force(g, v, p)) / p->mass;
    dx[2] = p->amp_omega * (u[0] - i);
}

void ball_output(double t, const double *x, const double *u, const void *pv, double *y)
{
    (void)t; (void)u; (void)pv;
    y[0] = x[0];
}

double ball_event(double t, const double *x, const void *pv)
{
    const ball_params *p = (const ball_params *)pv;
    (void)t;
    return x[0] - p->g_min;
}
