# yaml-language-server: $schema=../schemas/scenario.schema.json
# Something enters the arm's workspace near the pick station (a hanging lamp, a person's arm)
# while the arm swings out to the part: 0.65 m before, 0.18 m right of and 0.32 m above the part
# (in the base's heading frame when the grasp starts), 3.66 s before the grasp (any plan).
# Expected: no collision, clearance >= the safety margin, the grasp still succeeds.
name: obstacle_arm
obstacles:
  - {name: lamp, shape: sphere, radius: 0.06, anchor: {frame: grasp, offset: [-0.65, -0.18, 0.32], lead_time: 3.66}}
