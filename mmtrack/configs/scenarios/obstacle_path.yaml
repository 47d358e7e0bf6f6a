# yaml-language-server: $schema=../schemas/scenario.schema.json
# A post appears next to the base path 1.5 s before the base reaches it (for the straight_pass
# and pick_and_place plans: the base drives along y = 0). The base swerves and comes back.
# Expected: no collision, clearance >= the 0.10 m safety margin.
name: obstacle_path
plans: [straight_pass, pick_and_place]   # obstacle positions are laid out for these plans
obstacles:
  - {name: post, shape: cylinder, position: [4.2, 0.5, 0.0], radius: 0.15, height: 1.5, appears_at: 7.0}
