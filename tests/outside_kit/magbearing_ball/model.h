/* The levitated ball (compiled twin of magbearing_ball.model): x = [g (m), v (m/s),
 * i (A)], u = [i_cmd (A)], y = [g_meas (m)]. Plain declarations only (read by cffi). */
#ifndef MAGBEARING_BALL_MODEL_H
#define MAGBEARING_BALL_MODEL_H

typedef struct {
    double mass;            /* kg */
    double k_mag;           /* N m^2/A^2, F = k_mag i^2 / g^2 */
    double gravity;         /* m/s^2 */
    double amp_omega;       /* rad/s, current amplifier corner */
    double g_min, g_max;    /* m, cover of the pole face and floor pad */
    double floor_k;         /* N/m, floor pad stiffness */
    double floor_lambda;    /* s/m, Hunt-Crossley damping factor */
} ball_params;

void ball_rhs(double t, const double *x, const double *u, const void *p, double *dx);
void ball_output(double t, const double *x, const double *u, const void *p, double *y);
double ball_event(double t, const double *x, const void *p);

#endif
