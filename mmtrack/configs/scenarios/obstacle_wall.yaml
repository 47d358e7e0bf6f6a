# yaml-language-server: $schema=../schemas/scenario.schema.json
# A wall appears across the base path 3.4 m along it, 2.28 s before the reference base reaches it
# (on straight_pass: 1.2 m ahead of the base): no way around within the limits.
# Expected: a controlled stop within the limits, no collision, reported in the run.
name: obstacle_wall
obstacles:
  - {name: wall, shape: box, size: [0.2, 4.0, 1.5], anchor: {frame: path, arc_length: 3.4, offset: [0.0, 0.0, 0.75], lead_time: 2.28}}
