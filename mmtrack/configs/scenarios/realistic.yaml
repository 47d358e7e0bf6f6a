# yaml-language-server: $schema=../schemas/scenario.schema.json
# The uncertainty a real robot has, drawn per seed (scenario.vary): localization noise 5 mm /
# 0.5°, 1-2 periods of actuator delay (known to the controller), the part up to 2 cm / 5° off
# (±1.4 cm per axis) and perceived 1 s before the grasp, an unknown payload of 0-3 kg, 0-5 %
# slip, ±5 % link mass and inertia mismatch, and on half the seeds a post beside the path
# (0.8 m left of it: 23 cm from the base's side if it follows the plan; the post that blocks
# the path, obstacle_path's, asks whether to replan, not how often tracking succeeds).
# Meant for sweeps: mmtrack sweep trajectories/*.yaml --scenario realistic --seeds 0:1000
name: realistic
obstacles:
  - {name: post, shape: cylinder, radius: 0.15, height: 1.5, anchor: {frame: path, arc_length: 4.2, offset: [0.0, 0.8, 0.0], lead_time: 2.34}}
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
