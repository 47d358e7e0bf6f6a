# yaml-language-server: $schema=../schemas/scenario.schema.json
# Something enters the arm's workspace near the pick station (a hanging lamp, a person's arm)
# while the arm swings out to the part (straight_pass and pick_and_place plans).
# Expected: no collision, clearance >= the safety margin, the grasp still succeeds.
name: obstacle_arm
plans: [straight_pass, pick_and_place]   # obstacle positions are laid out for these plans
obstacles:
  - {name: lamp, shape: sphere, position: [2.05, 0.42, 1.12], radius: 0.06, appears_at: 1.5}
