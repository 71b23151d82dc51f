/* EMS magnetic-bearing wheel plant, compiled twin of magbearing.plants.ems_wheel.model
 * (same formulas, same order of operations). The stops act on the rim: n_rim nodes on the
 * rim circle, placed from the lowest rim point (direction (theta, -phi)/rho of the tilt).
 * State x = [z, phi, theta, v_z, w_phi, w_theta, (i_1..i_4 if amp_lag), p_base, p_cover];
 * input u = coil current commands (A); output y = the four sensor gaps (m). */
#include <math.h>
#include "model.h"

double ems_contact_force(double depth, double rate, const ems_plant_params *p)
{
    double fade, f;
    if (depth <= 0.0) return 0.0;
    fade = (depth < p->contact_depth) ? depth / p->contact_depth : 1.0;
    f = p->contact_k * depth + p->contact_c * rate * fade;
    return (f > 0.0) ? f : 0.0;
}

void ems_rhs(double t, const double *x, const double *u, const void *pv, double *dx)
{
    const ems_plant_params *p = (const ems_plant_params *)pv;
    const double z = x[0], phi = x[1], th = x[2], vz = x[3], wp = x[4], wt = x[5];
    const double *cur = p->amp_lag ? x + 6 : u;
    const int ip = p->amp_lag ? 10 : 6;
    const double m = (fabs(phi) > fabs(th)) ? fabs(phi) : fabs(th);
    double fz = 0.0, tx = 0.0, ty = 0.0, pb = 0.0, pc = 0.0, ex = 1.0, ey = 0.0;
    int j;
    for (j = 0; j < 4; j++) {
        double gap = p->gap_rest - (z + p->my[j] * phi - p->mx[j] * th);
        double l = (gap > p->gap_floor) ? gap : p->gap_floor;
        double f = p->k_mag * cur[j] * cur[j] / (l * l);
        fz += f;
        tx += p->my[j] * f;
        ty -= p->mx[j] * f;
    }
    if (m > 0.0) {   /* unit vector to the lowest rim point, scaled so tiny tilts do not underflow */
        const double a = phi / m, b = th / m, r = sqrt(a * a + b * b);
        ex = b / r;
        ey = -a / r;
    }
    /* rim nodes in diametrically opposite pairs (node j + n_rim/2 at minus node j), so that a
     * level rotor gets exactly no torque from the stops */
    for (j = 0; j < p->n_rim / 2; j++) {
        const double cx = p->contact_radius * (p->rim_cos[j] * ex - p->rim_sin[j] * ey);
        const double cy = p->contact_radius * (p->rim_cos[j] * ey + p->rim_sin[j] * ex);
        const double za = z + cy * phi - cx * th;
        const double zb = z - cy * phi + cx * th;
        const double va = vz + cy * wp - cx * wt;
        const double vb = vz - cy * wp + cx * wt;
        const double fba = ems_contact_force(-za, -va, p), fbb = ems_contact_force(-zb, -vb, p);
        const double fca = ems_contact_force(za - p->cover_clearance, va, p);
        const double fcb = ems_contact_force(zb - p->cover_clearance, vb, p);
        const double fna = fba - fca, fnb = fbb - fcb;
        fz += fna + fnb;
        tx += cy * (fna - fnb);
        ty -= cx * (fna - fnb);
        pb += fba + fbb;
        pc += fca + fcb;
    }
    for (j = 0; j < p->n_push; j++) {
        double f;
        if (t < p->push_t0[j] || t >= p->push_t0[j] + p->push_T[j]) continue;
        f = p->push_peak[j] * sin(3.141592653589793 * (t - p->push_t0[j]) / p->push_T[j]);
        fz += f;
        tx += p->push_y[j] * f;
        ty -= p->push_x[j] * f;
    }
    dx[0] = vz;
    dx[1] = wp;
    dx[2] = wt;
    dx[3] = fz / p->mass - p->gravity;
    dx[4] = tx / p->inertia;
    dx[5] = ty / p->inertia;
    if (p->amp_lag) {
        for (j = 0; j < 4; j++) dx[6 + j] = p->amp_omega * (u[j] - cur[j]);
    }
    dx[ip] = pb;
    dx[ip + 1] = pc;
}

void ems_output(double t, const double *x, const double *u, const void *pv, double *y)
{
    const ems_plant_params *p = (const ems_plant_params *)pv;
    int j;
    (void)t;
    (void)u;
    for (j = 0; j < 4; j++)
        y[j] = p->sensor_gap_rest - (x[0] + p->sy[j] * x[1] - p->sx[j] * x[2]);
}

double ems_event(double t, const double *x, const void *pv)
{
    const ems_plant_params *p = (const ems_plant_params *)pv;
    double a = fabs(x[0]), b = p->rotor_radius * fabs(x[1]), c = p->rotor_radius * fabs(x[2]);
    double m = a;
    (void)t;
    if (b > m) m = b;
    if (c > m) m = c;
    return 1.0 - m / p->bound;
}
