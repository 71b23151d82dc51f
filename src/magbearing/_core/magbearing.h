/* magbearing compiled core: declarations shared by the engine, the plants and the
 * controllers. Kept free of preprocessor logic besides the include guard so that the
 * same text serves as the cffi declaration (lines starting with '#' are dropped). */
#ifndef MAGBEARING_H
#define MAGBEARING_H

/* ---- generic engine ---------------------------------------------------------- */
typedef void (*mb_rhs_fn)(double t, const double *x, const double *u, const void *p, double *dx);
typedef void (*mb_output_fn)(double t, const double *x, const double *u, const void *p, double *y);
typedef double (*mb_event_fn)(double t, const double *x, const void *p);
typedef int (*mb_step_fn)(void *state, const void *config, double t, const double *y, double *u);

typedef struct {
    int nx, nu, ny;
    mb_rhs_fn rhs;
    mb_output_fn output;
    mb_event_fn event;      /* event function g(t, x); the run stops when g <= 0 (may be NULL) */
    const void *params;
} mb_plant;

typedef struct {
    mb_step_fn step;
    void *state;
    const void *config;
} mb_controller;

typedef struct {
    double ts;              /* control sample time [s] */
    int substeps;           /* RK4 steps per sample */
    int delay;              /* 0: u_k held from t_k; 1: held from t_k + ts */
    long n_samples;         /* samples of the whole run (rows of noise and logs) */
    const double *noise;    /* [n_samples][ny] additive sensor noise, or NULL */
    const int *adc_bits;    /* [ny], 0 = ideal */
    const double *adc_lo, *adc_hi;  /* [ny] */
    const int *dac_bits;    /* [nu], 0 = ideal */
    const double *u_lo, *u_hi;      /* [nu] saturation */
    int controller_on;      /* 0: the input stays at u_init */
    const double *injection; /* [n_samples][nu] test signal added to the command before
                                saturation (an excitation at the controller output), or NULL */
} mb_config;

typedef struct {
    long k;                 /* next sample index */
    double t;               /* time of x [s] */
    double *x;              /* [nx] plant state */
    double *u_held;         /* [nu] input applied now */
    double *u_next;         /* [nu] command waiting for the delay */
    double t_event;         /* time of the stopping event [s] */
    int status;             /* 0 running/completed, 1 event, 2 diverged */
    long faults;            /* samples where the controller raised its fault flag */
} mb_run_state;

typedef struct {
    double *t;              /* [n_samples] */
    double *x;              /* [n_samples][nx] */
    double *y;              /* [n_samples][ny] */
    double *u_cmd;          /* [n_samples][nu] */
    double *u_app;          /* [n_samples][nu] */
} mb_log;

int mb_run(const mb_plant *plant, const mb_controller *ctrl, const mb_config *cfg,
           mb_run_state *rs, mb_log *log, long k_stop, double *work);
double mb_quantize(double v, int bits, double lo, double hi);

/* ---- bearingless slice motor plant ------------------------------------------- */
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

/* ---- bearingless slice motor controller ------------------------------------- */
typedef struct {
    double mass, k_s, c_s, k_i, R, L;   /* model constants of the linearizing feedback */
    double ts;                  /* [s] */
    int nxi;                    /* per-axis linear controller state dimension (<= 40) */
    int n_omega;                /* schedule table entries (1: not scheduled) */
    const double *omega_grid;   /* [n_omega] rad/s, increasing */
    const double *Ac;           /* [n_omega][nxi][nxi] */
    const double *Bc;           /* [n_omega][nxi][2]   inputs: position, acceleration */
    const double *Cc;           /* [n_omega][2][nxi]   outputs: nu, velocity estimate */
    const double *Dc;           /* [n_omega][2][2] */
    const double *Ac_off, *Bc_off, *Cc_off, *Dc_off;  /* tables used from im_off_time on */
    double im_off_time;         /* [s]; the internal-model part is switched off from then on */
    double k_drive[3];          /* drive state feedback: i_m error, speed error, integral */
    double drive_R_A, drive_k_emf, drive_k_torque, drive_k_load, drive_inertia;
    int profile;                /* 0 constant, 1 ramp, 2 heartbeat */
    double prof[4];             /* constant: w; ramp: w0, w1, t0, t1; heartbeat: w_mean, dw, f_rate */
} bsm_ctrl_config;

typedef struct {
    double xi[2][40];
    double sigma;               /* integral of the speed error [rad] */
    long clamped;               /* samples with the measured speed outside the table */
    double last_nu[2];
    double last_vhat[2];
} bsm_ctrl_state;

int bsm_ctrl_step(void *state, const void *config, double t, const double *y, double *u);
void bsm_ctrl_reset(bsm_ctrl_state *s);
double bsm_speed_reference(const bsm_ctrl_config *c, double t, double *w_dot);

/* derived symbolically (sympy) from the plant model, see magbearing.plants.bsm.linearize */
/* c2 = cos(2 phi), s2 = sin(2 phi) */
void bsm_accel(const bsm_ctrl_config *c, double i_x, double i_y, double x, double y,
               double c2, double s2, double *a);
void bsm_alpha(const bsm_ctrl_config *c, double i_x, double i_y, double x, double y,
               double c2, double s2, double v_x, double v_y, double omega, double *alpha,
               double *beta);

#endif
