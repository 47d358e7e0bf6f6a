# yaml-language-server: $schema=../schemas/simulate.schema.json
# Parametrized LTV-MPC with knots dense near the start of the horizon: p = 10 knots whose
# spacing grows by 1.3 per knot (near stages 0, 1, 3, 5, 8, 11, 16, 21, 29, 39). Tracks as precisely as
# p = N (README: 0.038-0.049 mm EE RMS vs 0.039-0.050 mm) at about a tenth of its time per
# step, but twice the default's (ltv_mpc.yaml: p = 4 evenly spread, 0.4-0.5 mm).
controller: ltv_mpc
mpc:
  basis: linear
  basis_size: 10
  knot_growth: 1.3
