# yaml-language-server: $schema=../schemas/simulate.schema.json
# NMPC with CasADi's sqpmethod (Gauss-Newton Hessian, DAQP for the QPs), warm-started.
# Converges in 1-3 SQP iterations per step, but no QP solver CasADi offers exploits the
# problem's stage structure here (HPIPM needs an OCP layout the input-rate cost and the
# shared slacks break), so each ~1000-variable QP is slow: README, measured per-step times.
controller: nmpc
nmpc:
  solver: sqpmethod
  hessian: gauss_newton
  qp_solver: daqp
  max_iterations: 20
  tolerance: 1.0e-6
mpc:
  basis: identity            # one free input per stage (no input parametrization)
  clearance_rows_per_stage: 4  # the closest obstacle rows per stage (fixed NLP size)
