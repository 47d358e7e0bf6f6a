# yaml-language-server: $schema=../schemas/scenario.schema.json
# Everything at once on one run: the post on the path and the lamp near the part (anchored to the
# plan as in obstacle_path and obstacle_arm), a part 2 cm /
# 5° off, a 3 kg payload the controller is not told about (it estimates it), 10 % slip, noise
# and a one-period delay.
name: everything
obstacles:
  - {name: post, shape: cylinder, radius: 0.15, height: 1.5, anchor: {frame: path, arc_length: 4.2, offset: [0.0, 0.5, 0.0], lead_time: 2.34}}
  - {name: lamp, shape: sphere, radius: 0.06, anchor: {frame: grasp, offset: [-0.65, -0.18, 0.32], lead_time: 3.66}}
part: {offset: [0.015, -0.013, 0.0], yaw: 0.0873, perceived_before: 1.0, perception_noise_std: 0.0005}
payload: {mass: 3.0, radius: 0.05, known_to_controller: false}
slip: {longitudinal: 0.10, lateral_gain: 0.15}
noise: {position: 0.002, heading: 0.002, twist: 0.005, joint: 0.0002, joint_velocity: 0.002}
delay_periods: 1
