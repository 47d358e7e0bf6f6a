# yaml-language-server: $schema=../schemas/scenario.schema.json
# A person (cylinder r = 0.25 m, 1.8 m high) walks across the base path at 1.4 m/s, from
# 2.5 m on its right to its left, crossing it 3.0 m along the path about 0.7 s before the
# reference base gets there (seen 2.5 s before). Moving obstacles are the controller's:
# the replanner does not deform the path around them. Expected: the robot yields (no
# collision, clearance >= the 0.10 m margin) and reaches the goal.
name: obstacle_crossing
obstacles:
  - {name: person, shape: cylinder, radius: 0.25, height: 1.8, velocity: [0.0, 1.4, 0.0], anchor: {frame: path, from_grasp: true, arc_length: 1.0, offset: [0.0, -3.5, 0.0], lead_time: 4.0}}
