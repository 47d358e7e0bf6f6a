# yaml-language-server: $schema=../schemas/scenario.schema.json
# realistic with its post in the base's way: the same uncertainty drawn per seed (noise,
# delay, part offset, payload, slip, mismatch; see realistic.yaml), and on half the seeds a
# post (r = 0.15 m) within ±0.6 m of the base path, anywhere along its free stretches (clear
# of the robot at its start and goal and while the tool holds the part: see
# obstacles_random), seen 2.34 s before the robot following the plan would touch it.
# Expected: the replanner gets around it, the grasp is made. Meant for sweeps:
#   mmtrack sweep trajectories/*.yaml --scenario realistic_in_path --seeds 0:1000
name: realistic_in_path
obstacles:
  - {name: post, shape: cylinder, radius: 0.15, height: 1.5, anchor: {frame: path, free_fraction: 0.5, offset: [0.0, 0.0, 0.0], lead_time: 2.34, lead_to: contact}}
part: {offset: [0.0, 0.0, 0.0], yaw: 0.0, perceived_before: 1.0, perception_noise_std: 0.0005}
payload: {mass: 0.0, radius: 0.05, known_to_controller: false}
slip: {longitudinal: 0.0, lateral_gain: 0.0}
noise: {position: 0.005, heading: 0.0087, twist: 0.005, joint: 0.0002, joint_velocity: 0.002}
delay_periods: 1
delay_known_to_controller: true
vary:
  part.offset.0: {uniform: [-0.014, 0.014]}
  part.offset.1: {uniform: [-0.014, 0.014]}
  part.yaw: {uniform: [-0.0873, 0.0873]}
  payload.mass: {uniform: [0.0, 3.0]}
  slip.longitudinal: {uniform: [0.0, 0.05]}
  slip.lateral_gain: {uniform: [0.0, 0.075]}
  delay_periods: {choice: [1, 2]}
  link_mass_scale: {uniform: [0.95, 1.05]}
  link_inertia_scale: {uniform: [0.95, 1.05]}
  obstacles.0.present: {bernoulli: 0.5}
  obstacles.0.anchor.free_fraction: {uniform: [0.0, 1.0]}
  obstacles.0.anchor.offset.1: {uniform: [-0.6, 0.6]}
