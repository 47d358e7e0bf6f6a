# Not tuned on: a yawed box (0.5 x 0.3 m) 1.2 m along the path, 0.35 m right of it, seen 2.5 s before contact.
name: box_right_early
obstacles:
  - {name: box, shape: box, size: [0.5, 0.3, 1.0], yaw: 0.4, anchor: {frame: path, arc_length: 1.2, offset: [0.0, -0.35, 0.0], lead_time: 2.5, lead_to: contact}}
