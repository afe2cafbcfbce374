/* The plain C interface between the parts of the native benchmark (benches/bench_native.py).
 *
 * Every implementation of every quantity is called as  f(q, qd, qdd, out):  the arguments it does
 * not need are ignored, and out receives the quantity row-major (H[i*n+k], Cmat[i*n+k],
 * C[(i*n+k)*n+l] for the Christoffel symbols of NAME_model, after H, followed by hG; the
 * regressor Y[i*10n+j] and the base regressor Yb[i*b+j], the base columns of Y). Forward dynamics
 * (quantity fd) takes the joint forces tau in the place of qdd and fills q''; Minv fills H^-1[i*n+k]. */
#ifndef BENCH_NATIVE_H
#define BENCH_NATIVE_H

#ifdef __cplusplus
extern "C" {
#endif

typedef void (*bench_fn)(const double *q, const double *qd, const double *qdd, double *out);

/* One implementation of one quantity, as a generated library (impl_ROBOT.c) lists them. */
struct bench_impl {
    const char *quantity; /* tau, H, hG, nle, c, Cmat, model, Y, Yb, fd, Minv, empty */
    const char *impl;     /* calcgraph, casadi, empty */
    const char *via;      /* the function called, e.g. "NAME_tau" */
    bench_fn fn;
};

/* Exported by each generated library: its implementations and the flags it was compiled with. */
typedef const struct bench_impl *(*bench_list_fn)(int *count);

/* pinocchio_impl.cpp */
int pin_load(const char *path, char *error, int size);
void pin_tau(const double *q, const double *qd, const double *qdd, double *out);
void pin_inertia(const double *q, const double *qd, const double *qdd, double *out);
void pin_gravity(const double *q, const double *qd, const double *qdd, double *out);
void pin_nle(const double *q, const double *qd, const double *qdd, double *out);
void pin_c(const double *q, const double *qd, const double *qdd, double *out);
void pin_coriolis(const double *q, const double *qd, const double *qdd, double *out);
void pin_model_reference(const double *q, const double *qd, const double *qdd, double *out);
void pin_regressor(const double *q, const double *qd, const double *qdd, double *out);
void pin_base_regressor(const double *q, const double *qd, const double *qdd, double *out);
void pin_aba(const double *q, const double *qd, const double *tau, double *out); /* tau: the third array */
void pin_minverse(const double *q, const double *qd, const double *qdd, double *out);
int pin_base_count(void); /* the base columns the model file lists (0: no regressor rows) */
int pin_bodies(void);     /* the bodies with inertial parameters (the joints, a free-flyer's included) */
int pin_nq(void);         /* the length of q: nv, or nv + 1 for a free-flyer (its unit quaternion) */

#ifdef __cplusplus
}
#endif

#endif
