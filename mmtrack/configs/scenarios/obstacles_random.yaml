# yaml-language-server: $schema=../schemas/scenario.schema.json
# One obstacle drawn per seed in or near the base path, before, between or after the grasp
# and the place: a post (cylinder, r 0.1-0.3 m, 1.5 m high) or a box (0.2-0.6 m a side, any
# yaw, 1.5 m high, its centre on the floor), its centre within ±0.6 m of the path, anywhere
# along the path's free stretches (anchor free_fraction: where the obstacle stands clear of
# the robot at its start and goal and wherever the plan has it while the tool holds the
# part; a plan without such a stretch, e.g. a short one with the pick in its middle, is
# refused for that seed), seen 1.5-3 s before the robot following the plan would touch it
# (lead_to: contact: the same warning at any speed). Obstacles at the pick itself:
# obstacles_at_pick. Expected: the replanner gets around it (goal reached, grasp made, no
# collision, clearance >= 95 mm) or the run says why not (replan_failed: blocked, part
# unreachable) and the robot stops before contact. Meant for sweeps:
#   mmtrack sweep trajectories/*.yaml --scenario obstacles_random --seeds 0:1000
name: obstacles_random
obstacles:
  - {name: obstacle, shape: cylinder, radius: 0.2, height: 1.5, size: [0.4, 0.4, 1.5], anchor: {frame: path, free_fraction: 0.5, offset: [0.0, 0.0, 0.0], lead_time: 2.0, lead_to: contact}}
vary:
  obstacles.0.shape: {choice: [cylinder, box]}
  obstacles.0.radius: {uniform: [0.1, 0.3]}
  obstacles.0.size.0: {uniform: [0.2, 0.6]}
  obstacles.0.size.1: {uniform: [0.2, 0.6]}
  obstacles.0.yaw: {uniform: [-1.5708, 1.5708]}
  obstacles.0.anchor.free_fraction: {uniform: [0.0, 1.0]}
  obstacles.0.anchor.offset.1: {uniform: [-0.6, 0.6]}
  obstacles.0.anchor.lead_time: {uniform: [1.5, 3.0]}
