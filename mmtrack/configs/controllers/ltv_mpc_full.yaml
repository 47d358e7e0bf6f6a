# yaml-language-server: $schema=../schemas/simulate.schema.json
# The ordinary (unparametrized) LTV-MPC: one free input per stage (p = N), for comparison.
controller: ltv_mpc
mpc:
  horizon: 40
  basis: identity
  basis_size: 40
