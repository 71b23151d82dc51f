/* Bearingless slice motor plant (compiled twin of magbearing.plants.bsm.model).
 * State x = [i_x, i_y, i_m, x, y, phi, v_x, v_y, omega] (A, A, A, m, m, rad, m/s, m/s,
 * rad/s); input u = [u_x, u_y, u_m] (V); measured y = [i_x, i_y, i_m, x, y, phi mod 2pi,
 * omega]. */
#include <math.h>
#include "model.h"

/* sum of the active disturbances per location; only >= 0 restricts to one location */
static void bsm_disturbance(const bsm_plant_params *p, double t, double phi, double omega,
                            int only, double d[3][2])
{
    int j;
    for (j = 0; j < 3; j++) { d[j][0] = 0.0; d[j][1] = 0.0; }
    for (j = 0; j < p->n_dist; j++) {
        double a, ang;
        if (only >= 0 && p->dist_location[j] != only) continue;
        if (t < p->dist_t_on[j] || t >= p->dist_t_off[j]) continue;
        a = p->dist_amplitude[j];
        if (p->dist_speed_squared[j]) {
            double r = omega / p->dist_omega_ref[j];
            a *= r * r;
        }
        ang = p->dist_harmonic[j] * phi + p->dist_phase[j];
        d[p->dist_location[j]][0] += a * cos(ang);
        d[p->dist_location[j]][1] += a * sin(ang);
    }
}

void bsm_rhs(double t, const double *x, const double *u, const void *pv, double *dx)
{
    const bsm_plant_params *p = (const bsm_plant_params *)pv;
    const double i_x = x[0], i_y = x[1], i_m = x[2], px = x[3], py = x[4], phi = x[5];
    const double v_x = x[6], v_y = x[7], w = x[8];
    const double c2 = cos(2.0 * phi), s2 = sin(2.0 * phi);
    double d[3][2];
    bsm_disturbance(p, t, phi, w, -1, d);
    dx[0] = (u[0] - p->R * i_x - p->k_i * v_x) / p->L;
    dx[1] = (u[1] - p->R * i_y - p->k_i * v_y) / p->L;
    dx[2] = (u[2] - p->R_A * i_m - p->k_emf * w) / p->L_A;
    dx[3] = v_x;
    dx[4] = v_y;
    dx[5] = w;
    dx[6] = (p->k_i * (i_x + d[1][0]) + p->k_s * ((1.0 + p->c_s * c2) * px + p->c_s * s2 * py)
             + d[0][0]) / p->mass;
    dx[7] = (p->k_i * (i_y + d[1][1]) + p->k_s * (p->c_s * s2 * px + (1.0 - p->c_s * c2) * py)
             + d[0][1]) / p->mass;
    dx[8] = (p->k_torque * i_m - p->k_load * w * fabs(w)) / p->inertia;
}

void bsm_output(double t, const double *x, const double *u, const void *pv, double *y)
{
    const bsm_plant_params *p = (const bsm_plant_params *)pv;
    const double two_pi = 6.283185307179586;
    double d[3][2];
    (void)u;
    bsm_disturbance(p, t, x[5], x[8], 2, d);     /* the sensors see measurement ones only */
    y[0] = x[0];
    y[1] = x[1];
    y[2] = x[2];
    y[3] = x[3] + d[2][0];
    y[4] = x[4] + d[2][1];
    y[5] = x[5] - two_pi * floor(x[5] / two_pi);
    y[6] = x[8];
}

double bsm_event(double t, const double *x, const void *pv)
{
    const bsm_plant_params *p = (const bsm_plant_params *)pv;
    (void)t;
    return p->clearance - sqrt(x[3] * x[3] + x[4] * x[4]);
}
