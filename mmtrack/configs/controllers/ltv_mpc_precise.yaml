# yaml-language-server: $schema=../schemas/simulate.schema.json
# Parametrized LTV-MPC with knots dense near the start of the horizon: p = 8 knots whose
# spacing grows by 1.3 per knot (at stages 0, 2.2, 5.1, 8.8, 13.7, 20, 28.2, 39), back to
# p = 4 evenly spread while an obstacle is near. Nominally within 1 % of the NMPC (EE RMS
# 0.00027-0.00037 mm on the shipped plans; the default within 4 %) at twice the default's
# time a step; under sensor noise its torque commands chatter (input-rate RMS 6-8x nominal,
# the default's 1.3-1.4x): use it with clean measurements (benchmarks/RESULTS.md).
controller: ltv_mpc
mpc:
  basis: linear
  basis_size: 8
  knot_growth: 1.3
  avoid_basis_size: 4         # while an obstacle is near: p = 4 evenly spread (obstacle_path, straight plan: 13 limits exceeded -> none)
