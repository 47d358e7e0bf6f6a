# Not tuned on: a post (r = 0.2 m) 2 m after the pick, 0.1 m left of the path, seen 3 s before contact.
name: post_after_pick
obstacles:
  - {name: post, shape: cylinder, radius: 0.2, height: 1.5, anchor: {frame: path, from_grasp: true, arc_length: 2.0, offset: [0.0, 0.1, 0.0], lead_time: 3.0, lead_to: contact}}
