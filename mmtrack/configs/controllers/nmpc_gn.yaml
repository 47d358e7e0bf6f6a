# yaml-language-server: $schema=../schemas/simulate.schema.json
# NMPC with IPOPT and a Gauss-Newton Hessian (the cost's Hessian, no dynamics curvature):
# the same optimum as nmpc.yaml (same NLP, same tolerance), ~3.5x cheaper per step.
controller: nmpc
nmpc:
  solver: ipopt
  hessian: gauss_newton
  max_iterations: 50
  tolerance: 1.0e-6
mpc:
  basis: identity            # one free input per stage (no input parametrization)
  clearance_rows_per_stage: 4  # the closest obstacle rows per stage (fixed NLP size)
