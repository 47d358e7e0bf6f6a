# NMPC with CasADi's sqpmethod (Gauss-Newton Hessian, qrqp QP solver), warm-started.
# Converges in 1-2 SQP iterations per step, but the sparse QP solver is slow on this
# 1000-variable problem (README: measured per-step times of the QP solvers tried).
controller: nmpc
nmpc:
  solver: sqpmethod
  hessian: gauss_newton
  qp_solver: qrqp
  max_iterations: 20
  tolerance: 1.0e-6
  clearance_rows_per_stage: 4
mpc:
  basis: identity            # one free input per stage (no input parametrization)
