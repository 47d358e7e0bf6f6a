# yaml-language-server: $schema=../schemas/scenario.schema.json
# Two staggered posts (r = 0.12 m, 1.5 m high) in the base's way: 1.6 m along the path,
# 0.35 m to its left, and 3.2 m along it, 0.35 m to its right, each seen 2.5 s before the
# robot following the plan would touch it. Expected: two detours, one to each side (one side per post,
# kept), goal reached, no collision, clearance >= 95 mm.
name: obstacle_posts
obstacles:
  - {name: post_left, shape: cylinder, radius: 0.12, height: 1.5, anchor: {frame: path, arc_length: 1.6, offset: [0.0, 0.35, 0.0], lead_time: 2.5, lead_to: contact}}
  - {name: post_right, shape: cylinder, radius: 0.12, height: 1.5, anchor: {frame: path, arc_length: 3.2, offset: [0.0, -0.35, 0.0], lead_time: 2.5, lead_to: contact}}
