/* EMS magnetic-bearing wheel plant (compiled twin of magbearing.plants.ems_wheel.model).
 * cffi-parseable: plain declarations only. */
#ifndef EMS_WHEEL_H
#define EMS_WHEEL_H

typedef struct {
    double mass, inertia, gravity;          /* kg, kg m^2, m/s^2 */
    double k_mag;                           /* N m^2/A^2: f = k_mag i^2 / l^2 */
    double gap_rest, sensor_gap_rest;       /* m */
    double cover_clearance;                 /* m, rise of a rim point to the cover stop */
    double contact_k, contact_c, contact_depth;  /* N/m, N s/m, m (per rim node) */
    double amp_omega;                       /* rad/s, amplifier corner */
    int amp_lag;                            /* 0 ideal current source, 1 first-order lag */
    double gap_floor;                       /* m, smallest gap in the force law */
    double bound;                           /* m, divergence bound of the event */
    double rotor_radius;                    /* m */
    double mx[4], my[4];                    /* magnet positions, m */
    double sx[4], sy[4];                    /* sensor positions, m */
    double contact_radius;                  /* m, radius of the rim contact line */
    int n_rim;                              /* rim nodes (<= 64) */
    double rim_cos[64], rim_sin[64];        /* 1, angle of node j from the lowest rim point */
    int n_push;
    double push_t0[8], push_T[8], push_peak[8], push_x[8], push_y[8];  /* s, s, N, m, m */
} ems_plant_params;

void ems_rhs(double t, const double *x, const double *u, const void *p, double *dx);
void ems_output(double t, const double *x, const double *u, const void *p, double *y);
double ems_event(double t, const double *x, const void *p);
double ems_contact_force(double depth, double rate, const ems_plant_params *p);

#endif
