/* mmtrack's compiled dynamics: loops over the generated functions (mm_f, mm_step,
 * mm_step_jac; see functions.py), so that one call from Python does a whole control
 * period of the plant or a whole horizon of linearizations.
 *
 * Arrays are row-major doubles; x (nx), u (nu), p (the parameters), h [s].
 * Work memory is on the stack (C99 variable-length arrays): reentrant, no state.
 * Every function returns 0, or the non-zero status of the generated function.
 */
#include <math.h>
#include <string.h>

#include "mm_generated.h"

typedef int (*mm_work_fn)(casadi_int*, casadi_int*, casadi_int*, casadi_int*);
typedef int (*mm_eval_fn)(const casadi_real**, casadi_real**, casadi_int*, casadi_real*, int);

static int mm_call(mm_work_fn work, mm_eval_fn eval, const casadi_real** arg, casadi_real** res) {
  casadi_int n_arg, n_res, n_iw, n_w;
  work(&n_arg, &n_res, &n_iw, &n_w);
  const casadi_real* args[n_arg + 1];
  casadi_real* results[n_res + 1];
  casadi_int iw[n_iw + 1];
  casadi_real w[n_w + 1];
  memset(args, 0, sizeof(args));
  memset(results, 0, sizeof(results));
  for (casadi_int i = 0; arg[i] != NULL && i < n_arg; ++i) args[i] = arg[i];
  for (casadi_int i = 0; res[i] != NULL && i < n_res; ++i) results[i] = res[i];
  return eval(args, results, iw, w, 0);
}

/* The rate ẋ = f(x, u) (nx). */
int mm_derivative(const double* x, const double* u, const double* p, double* xdot) {
  const casadi_real* arg[] = {x, u, p, NULL};
  casadi_real* res[] = {xdot, NULL};
  return mm_call(mm_f_work, mm_f, arg, res);
}

/* `steps` RK4 steps of length h under u held; states/rates (steps, nx): the state at the
 * start of every step and its rate there; x_end (nx) the final state. */
int mm_advance(int nx, int steps, double h, const double* x0, const double* u, const double* p,
               double* x_end, double* states, double* rates) {
  double x[nx];
  memcpy(x, x0, sizeof(x));
  for (int i = 0; i < steps; ++i) {
    memcpy(states + (size_t)i * nx, x, sizeof(x));
    double next[nx];
    const casadi_real* arg[] = {x, u, p, &h, NULL};
    casadi_real* res[] = {next, rates + (size_t)i * nx, NULL};
    int status = mm_call(mm_step_work, mm_step, arg, res);
    if (status) return status;
    memcpy(x, next, sizeof(x));
  }
  memcpy(x_end, x, sizeof(x));
  return 0;
}

/* One RK4 step and its Jacobians A (nx, nx), B (nx, nu). */
int mm_jacobians(double h, const double* x, const double* u, const double* p,
                 double* x_next, double* A, double* B) {
  const casadi_real* arg[] = {x, u, p, &h, NULL};
  casadi_real* res[] = {x_next, A, B, NULL};
  return mm_call(mm_step_jac_work, mm_step_jac, arg, res);
}

static double mm_wrap(double angle) { return atan2(sin(angle), cos(angle)); }

/* The deviation model δx⁺ = A δx + B δu + r about the rollout from X[0] + dx0 under
 * U + dU: X (N + 1, nx), U and dU (N, nu); A (N, nx, nx), B (N, nx, nu), r (N, nx).
 * The heading (index 2) differences are wrapped to (−π, π]. */
int mm_linearize_along(int nx, int nu, int N, double h, const double* X, const double* U,
                       const double* dx0, const double* dU, const double* p,
                       double* A, double* B, double* r) {
  double dx[nx], x[nx], u[nu], next[nx];
  memcpy(dx, dx0, sizeof(dx));
  for (int i = 0; i < N; ++i) {
    const double* Xi = X + (size_t)i * nx;
    const double* dUi = dU + (size_t)i * nu;
    for (int j = 0; j < nx; ++j) x[j] = Xi[j] + dx[j];
    for (int j = 0; j < nu; ++j) u[j] = U[(size_t)i * nu + j] + dUi[j];
    double* Ai = A + (size_t)i * nx * nx;
    double* Bi = B + (size_t)i * nx * nu;
    int status = mm_jacobians(h, x, u, p, next, Ai, Bi);
    if (status) return status;
    double* ri = r + (size_t)i * nx;
    for (int j = 0; j < nx; ++j) {
      double d = next[j] - Xi[nx + j];
      if (j == 2) d = mm_wrap(d);
      double predicted = 0.0;
      for (int k = 0; k < nx; ++k) predicted += Ai[j * nx + k] * dx[k];
      for (int k = 0; k < nu; ++k) predicted += Bi[j * nu + k] * dUi[k];
      ri[j] = d - predicted;
      next[j] = d;
    }
    memcpy(dx, next, sizeof(dx));
  }
  return 0;
}
