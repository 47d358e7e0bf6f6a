# yaml-language-server: $schema=../schemas/scenario.schema.json
# Everything at once on one run: the post on the path, the lamp near the station, a part 2 cm /
# 5° off, a 3 kg payload the controller is not told about (it estimates it), 10 % slip, noise
# and a one-period delay.
name: everything
plans: [straight_pass, pick_and_place]   # obstacle positions are laid out for these plans
obstacles:
  - {name: post, shape: cylinder, position: [4.2, 0.5, 0.0], radius: 0.15, height: 1.5, appears_at: 7.0}
  - {name: lamp, shape: sphere, position: [2.05, 0.42, 1.12], radius: 0.06, appears_at: 1.5}
part: {offset: [0.015, -0.013, 0.0], yaw: 0.0873, perceived_before: 1.0, perception_noise_std: 0.0005}
payload: {mass: 3.0, radius: 0.05, known_to_controller: false}
slip: {longitudinal: 0.10, lateral_gain: 0.15}
noise: {position: 0.002, heading: 0.002, twist: 0.005, joint: 0.0002, joint_velocity: 0.002}
delay_periods: 1
