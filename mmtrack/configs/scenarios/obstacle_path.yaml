# yaml-language-server: $schema=../schemas/scenario.schema.json
# A post appears 0.5 m left of the base path, 4.2 m along it, 2.34 s before the reference base
# reaches it (placed on whatever plan runs: on straight_pass at (4.2, 0.5) at 7.0 s).
# Expected: no collision, clearance >= the 0.10 m safety margin. Measured: the LTV-MPC stops
# beside the post and does not reach the goal (docs/scenarios.md, known limits).
name: obstacle_path
obstacles:
  - {name: post, shape: cylinder, radius: 0.15, height: 1.5, anchor: {frame: path, arc_length: 4.2, offset: [0.0, 0.5, 0.0], lead_time: 2.34}}
