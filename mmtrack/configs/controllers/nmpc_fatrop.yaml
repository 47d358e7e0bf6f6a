# yaml-language-server: $schema=../schemas/simulate.schema.json
# The NMPC of nmpc.yaml solved to convergence by FATROP, the interior point that exploits the
# stage structure (the NLP laid out stage by stage: mmtrack/control/solvers/stage_nlp.py):
# the precise reference of the controller comparison.
controller: nmpc
nmpc:
  solver: fatrop
  hessian: exact             # the only one FATROP takes
  max_iterations: 50
  tolerance: 1.0e-6
mpc:
  basis: identity            # one free input per stage (no input parametrization)
  clearance_rows_per_stage: 4  # the closest obstacle rows per stage (as nmpc.yaml)
