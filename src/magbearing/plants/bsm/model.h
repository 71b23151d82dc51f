/* Bearingless slice motor plant (compiled twin of magbearing.plants.bsm.model).
 * cffi-parseable: plain declarations only (lines starting with '#' are dropped). */
#ifndef BSM_MODEL_H
#define BSM_MODEL_H

typedef struct {
    double mass, k_s, c_s, k_i, R, L, R_A, L_A, k_torque, k_emf, inertia, k_load, clearance;
    int n_dist;
    int dist_location[16];      /* 0 force [N], 1 current [A], 2 measurement [m] */
    int dist_harmonic[16];
    double dist_amplitude[16];
    double dist_phase[16];      /* [rad] */
    int dist_speed_squared[16]; /* amplitude grows with (omega/omega_ref)^2 */
    double dist_omega_ref[16];  /* [rad/s] */
    double dist_t_on[16], dist_t_off[16];
} bsm_plant_params;

void bsm_rhs(double t, const double *x, const double *u, const void *p, double *dx);
void bsm_output(double t, const double *x, const double *u, const void *p, double *y);
double bsm_event(double t, const double *x, const void *p);

#endif
