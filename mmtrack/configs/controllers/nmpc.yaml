# yaml-language-server: $schema=../schemas/simulate.schema.json
# Full nonlinear MPC (multiple shooting, IPOPT, exact Hessian) on the same problem as the
# LTV-MPC (horizon, weights, constraints under mpc: in ltv_mpc.yaml), for comparison.
# Slow: ~5 s per step at N = 40 on a 2-core VM (see README, benchmarks/compare_controllers.py).
controller: nmpc
nmpc:
  solver: ipopt
  hessian: exact             # exact | gauss_newton
  max_iterations: 50
  tolerance: 1.0e-6
mpc:
  basis: identity            # one free input per stage (no input parametrization)
  clearance_rows_per_stage: 4  # the closest obstacle rows per stage (fixed NLP size)
