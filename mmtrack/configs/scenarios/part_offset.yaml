# yaml-language-server: $schema=../schemas/scenario.schema.json
# The part is 2 cm and 5° off its planned pose; the robot sees it 1 s before the grasp.
# Expected: end-effector within 5 mm of the true part for the whole grasp window.
name: part_offset
part:
  offset: [0.015, -0.013, 0.0]   # m (|offset| = 2 cm)
  yaw: 0.0873                    # rad (5°)
  perceived_before: 1.0          # s before the grasp window
  perception_noise_std: 0.0005   # m
