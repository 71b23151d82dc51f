/* The plant between two samples: one source for the single-run engine (engine.c, through
 * the plant's function pointers) and for a kit's fused entry point (mb_plant.advance: its
 * kernels inlined, the state size known to the compiler), so the two cannot drift apart.
 *
 * `substeps` classical RK4 steps of h from t_k with the input u held; after each step the
 * finiteness of the state, then the event function g (the run stops at g <= 0, the event
 * time interpolated linearly between the two steps). Returns 0 (every step done), 1 (event)
 * or 2 (a state not finite); *t_x is then the time of x, *t_event the time of the stop.
 * `work` holds 5 nx doubles. Included by C sources only (not a cffi declaration). */
#ifndef MB_ADVANCE_H
#define MB_ADVANCE_H
#include <math.h>
#include "magbearing.h"

static inline __attribute__((always_inline))
int mb_advance_inline(mb_rhs_fn rhs, mb_event_fn event, const void *p, int nx, double tk,
                      double h, int substeps, double *x, const double *u, double *work,
                      double *t_x, double *t_event)
{
    double *k1 = work, *k2 = k1 + nx, *k3 = k2 + nx, *k4 = k3 + nx, *xt = k4 + nx;
    double g_prev = event ? event(tk, x, p) : 1.0;
    int s, i;
    for (s = 0; s < substeps; s++) {
        const double ta = tk + s * h;
        rhs(ta, x, u, p, k1);
        for (i = 0; i < nx; i++) xt[i] = x[i] + 0.5 * h * k1[i];
        rhs(ta + 0.5 * h, xt, u, p, k2);
        for (i = 0; i < nx; i++) xt[i] = x[i] + 0.5 * h * k2[i];
        rhs(ta + 0.5 * h, xt, u, p, k3);
        for (i = 0; i < nx; i++) xt[i] = x[i] + h * k3[i];
        rhs(ta + h, xt, u, p, k4);
        for (i = 0; i < nx; i++)
            x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        *t_x = tk + (s + 1) * h;
        for (i = 0; i < nx; i++)
            if (!isfinite(x[i])) { *t_event = *t_x; return 2; }
        if (event) {
            const double g = event(*t_x, x, p);
            if (g <= 0.0) {
                const double frac = (g_prev > 0.0) ? g_prev / (g_prev - g) : 0.0;
                *t_event = ta + frac * h;
                return 1;
            }
            g_prev = g;
        }
    }
    return 0;
}

#endif
