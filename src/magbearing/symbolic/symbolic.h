/* The functions of a machine generated from a sympy description (magbearing.symbolic):
 * the same names and signatures for every description, each built into a library of its
 * own. x [nx], u [nu], p [number of parameters] (const double *, passed as void *),
 * dx [nx], y [ny]; the Jacobians row-major: A [nx][nx], B [nx][nu], C [ny][nx], D [ny][nu].
 * Plain declarations only (read by cffi). */
#ifndef MAGBEARING_SYMBOLIC_H
#define MAGBEARING_SYMBOLIC_H

void mbsym_rhs(double t, const double *x, const double *u, const void *pv, double *dx);
void mbsym_output(double t, const double *x, const double *u, const void *pv, double *y);
double mbsym_event(double t, const double *x, const void *pv);
void mbsym_jacobians(double t, const double *x, const double *u, const void *pv, double *A,
                     double *B, double *C, double *D);

#endif
