/* EMS-wheel controller: pose from gap sensors, PID, force allocation, force-to-current
 * law (compiled twin of magbearing.plants.ems_wheel.controller). cffi-parseable declarations. */
#ifndef EMS_PID_H
#define EMS_PID_H

typedef struct {
    double ts;                  /* s */
    double mass, gravity;       /* kg, m/s^2: gravity feedforward */
    double k_mag;               /* N m^2/A^2 */
    double w_e, w_s;            /* m: magnet radius W_e, sensor offset W_s */
    double gap_rest, sensor_gap_rest;   /* m: L_e, L_s */
    double current_limit;       /* A */
    double gap_floor;           /* m */
    double ref[3];              /* m, rad, rad */
    double ramp_time;           /* s, 0: step */
    double kp[3], ki[3], kd[3], tf[3];
    int deriv_on_measurement;   /* 1: derivative of -y, 0: of e */
    int anti_windup;            /* 0 none, 1 clamp, 2 back-calculation */
    double tracking_time;       /* s */
} ems_ctrl_config;

typedef struct {
    double integ[3], dfilt[3], xprev[3];
    double u_dem[3], u_ach[3];  /* last demanded / achieved (f_z, T_x, T_y) */
    double force[4];            /* last allocated forces, N */
    int sat[3];
    int started;
    int last_case;              /* 0 plain (13), 1 null-space shift, 2 NNLS */
    long samples, shifted, nnls, clipped, gap_floor;
} ems_ctrl_state;

int ems_ctrl_step(void *state, const void *config, double t, const double *y, double *u);
void ems_ctrl_reset(ems_ctrl_state *s);
int ems_allocate(const double *b, double w_e, double *f);

#endif
