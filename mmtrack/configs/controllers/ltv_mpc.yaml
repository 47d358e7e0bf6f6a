# yaml-language-server: $schema=../schemas/simulate.schema.json
# Parametrized LTV-MPC with increasing stage weights (the default controller).
# Tuned on the shipped plans (see README, benchmarks/bench_mpc.py). SI units.
controller: ltv_mpc
mpc:
  horizon: 40                 # stages of one control period each (0.8 s at 50 Hz)
  basis: linear               # identity | linear | bspline | laguerre
  basis_size: 4               # basis functions per input channel (p); identity needs p = horizon
  knot_growth: 1.0            # linear basis: knot spacing grows by this factor (1 = even)
  avoid_basis_size: null      # p while an obstacle is near the horizon (linear: knots evenly spread; null: basis_size)
  laguerre_pole: 0.9          # only for basis: laguerre (0.8 tracked worse on the shipped plans)
  weight_growth: 1.05         # w_i = growth^i (Alamir 2018); 1.0 = constant weights
  feedforward_effort: 0.01    # reference made consistent with the held inputs, input weight x this (null: inverse dynamics as planned)
  linearize_about: reference  # reference (one linearization per step) | prediction (N per step)
  solver: daqp                # daqp | qpoases | osqp | proxqp (see benchmarks/bench_qp.py)
  slack_weight: 1.0e+4         # quadratic cost of the soft-constraint slack
  slack_linear: 1.0e+7         # linear cost: large enough to be an exact penalty (obstacles too)
  constraint_screen: 0.5      # bound a state where the reference uses > 50 % of its range, an input where it or the last plan does (violated inputs are added)
  state_margin: 0.015         # soft state bounds tightened by 1.5 % of their range (room for noise, delay, slip)
  disturbance_gain: 0.2       # offset-free tracking: gain of the disturbance estimate
  obstacle_margin: 0.10       # m, clearance kept from every obstacle seen
  obstacle_activation: 0.5    # m, sphere-obstacle pairs closer than this enter the QP
  clearance_rows_per_stage: 6 # of those, the closest per stage (past the post: 366 rows -> at most 240)
  stop_horizon: 0.3           # s, a collision predicted this soon whatever we do -> controlled stop
  avoid_about_prediction: false  # relinearize about the prediction while avoiding (safer, ~8 ms/step)
  jerk_rows: base             # none | base | all: soft rate rows keep these commands within the jerk limits
  speed_governor: true        # check each command with the nonlinear model; land an overspeeding joint on its limit
  avoid_speed_fraction: 0.8   # while an obstacle is near the horizon, predicted joint speeds kept under 80 % of the limits
  estimate_payload: true      # estimate an untold payload (mass, inertia) while the gripper holds it
  payload_tolerance: 0.1      # kg, estimate change that updates the model (each costs a relinearization)
  payload_radius: 0.05        # m, an estimated payload is modelled as a solid sphere this size
  weights:
    ee_position: 1.0e+5        # per m^2
    ee_orientation: 1.0e+3     # per rad^2
    grasp_factor: 10.0        # EE weights multiplied inside the grasp/place windows
    base_position: 1.0e+2      # per m^2
    base_heading: 1.0e+2       # per rad^2
    base_twist: 1.0           # per (m/s)^2 and (rad/s)^2
    joint_position: 1.0       # per rad^2
    joint_velocity: 0.1       # per (rad/s)^2
    base_acceleration: 1.0    # per (m/s^2)^2, deviation from the feed-forward
    torque: 1.0e-2            # per (N m)^2, deviation from the feed-forward
    base_acceleration_rate: 0.1
    torque_rate: 1.0e-3
plant:
  dt: 0.001                   # s, RK4 step of the simulated robot (control period: retime.dt)
  saturate: true              # torques and base accelerations clipped at their limits
