/* Bearingless slice motor plant (compiled twin of magbearing.plants.bsm.model).
 * State x = [i_x, i_y, i_m, x, y, phi, v_x, v_y, omega] (A, A, A, m, m, rad, m/s, m/s,
 * rad/s); input u = [u_x, u_y, u_m] (V); measured y = [i_x, i_y, i_m, x, y, phi mod 2pi,
 * omega].
 *
 * Block kernels (see model.h): n runs side by side, structure-of-arrays. Per run and
 * evaluation one sin/cos of the rotor angle; cos/sin of 2 phi by the double angle and of
 * the disturbance harmonics k phi by the rotation recurrence. The Python twin evaluates
 * each of them directly; the two agree to rounding (a few ulp). */
#include <math.h>
#include <stdlib.h>
#include "model.h"
#include "mb_sincos.h"

/* no-trapping-math and no-math-errno let the loops over runs vectorize (branch-free
 * selects, sqrt without errno); they change no value: the code neither tests
 * floating-point exceptions nor reads errno */
#define KERNEL __attribute__((optimize("no-trapping-math,no-math-errno")))
#define TILE 64     /* runs per pass through the scratch arrays */
/* the kernels' bodies, inlined into the block entry points (n at run time, loops over the
 * runs vectorized) and into the single-run ones (n = 1 known to the compiler, the loops
 * fold away): one source, two compilations */
#define BODY static inline __attribute__((always_inline))

/* Sum of the active disturbances at each location for runs l0 .. l0+m-1 (m <= TILE):
 * d[loc][0/1][l]. `c1, s1` are cos, sin of phi per run. `only` >= 0 restricts to one
 * location. */
BODY void disturbances(const bsm_plant_params *restrict p, double t, int l0, int m,
                                const double *restrict c1, const double *restrict s1,
                                const double *restrict w, int only,
                                double d[3][2][TILE])
{
    double ck[TILE], sk[TILE];
    int j, l, k, kmax = 0, loc;
    for (loc = 0; loc < 3; loc++)
        for (l = 0; l < m; l++) { d[loc][0][l] = 0.0; d[loc][1][l] = 0.0; }
    for (j = 0; j < p->n_dist; j++) {
        int h = abs(p->dist_harmonic[j]);
        if (h > kmax) kmax = h;
    }
    for (l = 0; l < m; l++) { ck[l] = 1.0; sk[l] = 0.0; }
    for (k = 0; k <= kmax; k++) {
        if (k > 0) {
            for (l = 0; l < m; l++) {   /* (c_k, s_k) = (c_k-1, s_k-1) rotated by phi */
                const double c = ck[l] * c1[l] - sk[l] * s1[l];
                sk[l] = sk[l] * c1[l] + ck[l] * s1[l];
                ck[l] = c;
            }
        }
        for (j = 0; j < p->n_dist; j++) {
            const int h = p->dist_harmonic[j], where = p->dist_location[j];
            const double sign = h < 0 ? -1.0 : 1.0;
            if (abs(h) != k || (only >= 0 && where != only)) continue;
            if (t < p->dist_t_on[j] || t >= p->dist_t_off[j]) continue;
            {
                const double *restrict amp = p->dist_amplitude[j] + l0;
                const double *restrict cp = p->dist_cos_phase[j] + l0;
                const double *restrict sp = p->dist_sin_phase[j] + l0;
                const double *restrict wref = p->dist_omega_ref[j] + l0;
                double *restrict dx = d[where][0], *restrict dy = d[where][1];
                const int sq = p->dist_speed_squared[j];
#pragma GCC ivdep
                for (l = 0; l < m; l++) {
                    const double r = w[l] / wref[l];
                    const double a = sq ? amp[l] * (r * r) : amp[l];
                    const double s = sign * sk[l];   /* sin(h phi) for h < 0 too */
                    dx[l] += a * (ck[l] * cp[l] - s * sp[l]);
                    dy[l] += a * (s * cp[l] + ck[l] * sp[l]);
                }
            }
        }
    }
}

BODY void rhs_kernel(int n, double t, const double *restrict x, const double *restrict u,
                      const void *pv, double *restrict dx)
{
    const bsm_plant_params *restrict p = (const bsm_plant_params *)pv;
    double c1[TILE], s1[TILE], d[3][2][TILE];
    int l0, l;
    for (l0 = 0; l0 < n; l0 += TILE) {
        const int m = n - l0 < TILE ? n - l0 : TILE;
        const double *restrict phi = x + 5 * n + l0, *restrict w = x + 8 * n + l0;
        for (l = 0; l < m; l++) mb_sincos(phi[l], &s1[l], &c1[l]);
        disturbances(p, t, l0, m, c1, s1, w, -1, d);
        {
            const double *restrict i_x = x + l0, *restrict i_y = x + n + l0;
            const double *restrict i_m = x + 2 * n + l0, *restrict px = x + 3 * n + l0;
            const double *restrict py = x + 4 * n + l0, *restrict v_x = x + 6 * n + l0;
            const double *restrict v_y = x + 7 * n + l0;
            const double *restrict u_x = u + l0, *restrict u_y = u + n + l0;
            const double *restrict u_m = u + 2 * n + l0;
            const double *restrict R = p->R + l0, *restrict L = p->L + l0;
            const double *restrict ki = p->k_i + l0, *restrict ks = p->k_s + l0;
            const double *restrict cs = p->c_s + l0, *restrict mass = p->mass + l0;
            const double *restrict R_A = p->R_A + l0, *restrict L_A = p->L_A + l0;
            const double *restrict k_emf = p->k_emf + l0, *restrict k_t = p->k_torque + l0;
            const double *restrict k_load = p->k_load + l0, *restrict J = p->inertia + l0;
            double *restrict d0 = dx + l0, *restrict d1 = dx + n + l0, *restrict d2 = dx + 2 * n + l0;
            double *restrict d3 = dx + 3 * n + l0, *restrict d4 = dx + 4 * n + l0;
            double *restrict d5 = dx + 5 * n + l0, *restrict d6 = dx + 6 * n + l0;
            double *restrict d7 = dx + 7 * n + l0, *restrict d8 = dx + 8 * n + l0;
#pragma GCC ivdep
            for (l = 0; l < m; l++) {
                const double c2 = c1[l] * c1[l] - s1[l] * s1[l], s2 = 2.0 * s1[l] * c1[l];
                const double om = w[l];
                d0[l] = (u_x[l] - R[l] * i_x[l] - ki[l] * v_x[l]) / L[l];
                d1[l] = (u_y[l] - R[l] * i_y[l] - ki[l] * v_y[l]) / L[l];
                d2[l] = (u_m[l] - R_A[l] * i_m[l] - k_emf[l] * om) / L_A[l];
                d3[l] = v_x[l];
                d4[l] = v_y[l];
                d5[l] = om;
                d6[l] = (ki[l] * (i_x[l] + d[1][0][l])
                         + ks[l] * ((1.0 + cs[l] * c2) * px[l] + cs[l] * s2 * py[l])
                         + d[0][0][l]) / mass[l];
                d7[l] = (ki[l] * (i_y[l] + d[1][1][l])
                         + ks[l] * (cs[l] * s2 * px[l] + (1.0 - cs[l] * c2) * py[l])
                         + d[0][1][l]) / mass[l];
                d8[l] = (k_t[l] * i_m[l] - k_load[l] * om * fabs(om)) / J[l];
            }
        }
    }
}

BODY void output_kernel(int n, double t, const double *restrict x, const double *restrict u,
                         const void *pv, double *restrict y)
{
    const bsm_plant_params *restrict p = (const bsm_plant_params *)pv;
    const double two_pi = 6.283185307179586;
    double c1[TILE], s1[TILE], d[3][2][TILE];
    int l0, l;
    (void)u;
    for (l0 = 0; l0 < n; l0 += TILE) {
        const int m = n - l0 < TILE ? n - l0 : TILE;
        const double *restrict phi = x + 5 * n + l0, *restrict w = x + 8 * n + l0;
        for (l = 0; l < m; l++) mb_sincos(phi[l], &s1[l], &c1[l]);
        disturbances(p, t, l0, m, c1, s1, w, 2, d);   /* the sensors see measurement ones */
        {
            double *restrict y0 = y + l0, *restrict y1 = y + n + l0, *restrict y2 = y + 2 * n + l0;
            double *restrict y3 = y + 3 * n + l0, *restrict y4 = y + 4 * n + l0;
            double *restrict y5 = y + 5 * n + l0, *restrict y6 = y + 6 * n + l0;
            const double *restrict i_x = x + l0, *restrict i_y = x + n + l0;
            const double *restrict i_m = x + 2 * n + l0, *restrict px = x + 3 * n + l0;
            const double *restrict py = x + 4 * n + l0;
#pragma GCC ivdep
            for (l = 0; l < m; l++) {
                y0[l] = i_x[l];
                y1[l] = i_y[l];
                y2[l] = i_m[l];
                y3[l] = px[l] + d[2][0][l];
                y4[l] = py[l] + d[2][1][l];
                y5[l] = phi[l] - two_pi * floor(phi[l] / two_pi);
                y6[l] = w[l];
            }
        }
    }
}

BODY void event_kernel(int n, double t, const double *restrict x, const void *pv,
                        double *restrict g)
{
    const bsm_plant_params *restrict p = (const bsm_plant_params *)pv;
    const double *restrict px = x + 3 * n, *restrict py = x + 4 * n;
    const double *restrict clearance = p->clearance;
    int l;
    (void)t;
#pragma GCC ivdep
    for (l = 0; l < n; l++) g[l] = clearance[l] - sqrt(px[l] * px[l] + py[l] * py[l]);
}

KERNEL void bsm_rhs_block(int n, double t, const double *x, const double *u, const void *p,
                          double *dx)
{
    rhs_kernel(n, t, x, u, p, dx);
}

KERNEL void bsm_output_block(int n, double t, const double *x, const double *u, const void *p,
                             double *y)
{
    output_kernel(n, t, x, u, p, y);
}

KERNEL void bsm_event_block(int n, double t, const double *x, const void *p, double *g)
{
    event_kernel(n, t, x, p, g);
}

/* the single-run engine's entry points: the block of one */
KERNEL void bsm_rhs(double t, const double *x, const double *u, const void *p, double *dx)
{
    rhs_kernel(1, t, x, u, p, dx);
}

KERNEL void bsm_output(double t, const double *x, const double *u, const void *p, double *y)
{
    output_kernel(1, t, x, u, p, y);
}

KERNEL double bsm_event(double t, const double *x, const void *p)
{
    double g;
    event_kernel(1, t, x, p, &g);
    return g;
}
