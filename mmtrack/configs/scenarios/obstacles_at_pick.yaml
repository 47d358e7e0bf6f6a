# yaml-language-server: $schema=../schemas/scenario.schema.json
# One obstacle drawn per seed at the pick: a post (cylinder, r 0.1-0.3 m, 1.5 m high) or a
# box (0.2-0.6 m a side, any yaw, 1.5 m high, its centre on the floor), its centre within
# ±0.6 m of the path, from 1.5 m before to 1.5 m after where the base is when the grasp
# starts, seen 1.5-3 s before the robot following the plan would touch it (lead_to:
# contact: the same warning at any speed). Most draws stand where the base must be while
# the tool holds the part (obstacles_random leaves those out): the base cannot keep the
# plan's grasp. Expected: the replanner gets around it where the arm still reaches the
# part (goal reached, grasp made, no collision), else the run says why not (replan_failed:
# part unreachable, blocked) and the robot stops before contact. Meant for sweeps:
#   mmtrack sweep trajectories/*.yaml --scenario obstacles_at_pick --seeds 0:1000
name: obstacles_at_pick
obstacles:
  - {name: obstacle, shape: cylinder, radius: 0.2, height: 1.5, size: [0.4, 0.4, 1.5], anchor: {frame: path, from_grasp: true, arc_length: 0.0, offset: [0.0, 0.0, 0.0], lead_time: 2.0, lead_to: contact}}
vary:
  obstacles.0.shape: {choice: [cylinder, box]}
  obstacles.0.radius: {uniform: [0.1, 0.3]}
  obstacles.0.size.0: {uniform: [0.2, 0.6]}
  obstacles.0.size.1: {uniform: [0.2, 0.6]}
  obstacles.0.yaw: {uniform: [-1.5708, 1.5708]}
  obstacles.0.anchor.arc_length: {uniform: [-1.5, 1.5]}
  obstacles.0.anchor.offset.1: {uniform: [-0.6, 0.6]}
  obstacles.0.anchor.lead_time: {uniform: [1.5, 3.0]}
