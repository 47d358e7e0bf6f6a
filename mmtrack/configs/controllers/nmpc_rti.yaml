# yaml-language-server: $schema=../schemas/simulate.schema.json
# NMPC by real-time iteration (acados-style): the NLP of nmpc.yaml, one Gauss-Newton SQP
# step per control period from the shifted previous solution, its stage-wise QP solved by
# HPIPM's Riccati-based interior point (mmtrack/control/solvers/rti.py).
controller: nmpc
nmpc:
  solver: rti
  hessian: gauss_newton      # the only one: the cost is quadratic, the dynamics' curvature dropped
  max_iterations: 50         # HPIPM iterations per QP
  tolerance: 1.0e-6          # HPIPM residuals
mpc:
  horizon: 20                # 0.4 s: within 10 ms a step on 2 cores (benchmarks/RESULTS.md)
  basis: identity            # one free input per stage (no input parametrization)
  clearance_rows_per_stage: 4  # the closest obstacle rows per stage (as nmpc.yaml)
