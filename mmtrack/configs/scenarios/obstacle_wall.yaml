# yaml-language-server: $schema=../schemas/scenario.schema.json
# A wall appears across the base path 1.2 m ahead of the base: no way around within the limits.
# Expected: a controlled stop within the limits, no collision, reported in the run.
name: obstacle_wall
plans: [straight_pass, pick_and_place]   # obstacle positions are laid out for these plans
obstacles:
  - {name: wall, shape: box, position: [3.4, 0.0, 0.75], size: [0.2, 4.0, 1.5], appears_at: 5.9}
