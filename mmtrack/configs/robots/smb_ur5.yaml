# yaml-language-server: $schema=../schemas/robot.schema.json
# Super Mega Bot (SMB) skid-steer base carrying a UR5 (CB3) arm.
# Units: SI (m, kg, s, rad). Paths are relative to this file.
name: smb_ur5
urdf: ur5.urdf              # arm only; mmtrack adds the planar base joint and the base body
ee_frame: tool0             # end-effector frame in the URDF (the UR flange, DH frame 6)

base:
  mass: 109.0               # kg, SMB datasheet
  size: [0.84, 0.84, 0.41]  # m, length x width x height (SMB datasheet); inertia of a solid box
  com: [0.0, 0.0, 0.205]    # m, in the base frame (origin on the ground, centre of the footprint)
  wheel_radius: 0.2032      # m, 16 in wheel diameter 0.4064 m (SMB datasheet)
  track_width: 0.72         # m, left-right wheel distance (skid-steer: kinematically a unicycle)
  mount:                    # arm base_link pose in the base frame
    xyz: [0.20, 0.0, 0.41]  # m, on the top plate, 20 cm ahead of the centre
    rpy: [0.0, 0.0, 0.0]    # rad

limits:
  # UR5 CB3 technical specifications: all joints 180 deg/s.
  joint_velocity: [3.14, 3.14, 3.14, 3.14, 3.14, 3.14]          # rad/s
  # Not a published UR figure: a conservative default for planning (UR's own
  # move-joint default is 1.4 rad/s^2); raise it for aggressive motions.
  joint_acceleration: [4.0, 4.0, 4.0, 6.0, 6.0, 6.0]            # rad/s^2
  # Not a published UR figure either: a planning default (full acceleration in 0.1 s).
  joint_jerk: [40.0, 40.0, 40.0, 60.0, 60.0, 60.0]              # rad/s^3
  # UR5 CB3 user manual: joint torque 150 N m (sizes 3: base, shoulder, elbow), 28 N m (size 1: wrists).
  joint_torque: [150.0, 150.0, 150.0, 28.0, 28.0, 28.0]         # N m
  # Joint positions: URDF limits (UR5 spec +-360 deg) unless given here.
  joint_position_lower: null
  joint_position_upper: null
  tool_speed: 1.0           # m/s, flange speed relative to the arm base (UR5 spec)
  base_v: 1.0               # m/s, operating limit (hardware top speed 16 km/h)
  base_omega: 1.5           # rad/s
  base_v_dot: 1.0           # m/s^2
  base_omega_dot: 3.0       # rad/s^2
  wheel_speed: 21.87        # rad/s, 16 km/h = 4.444 m/s at r = 0.2032 m
  # Planning defaults, not from a datasheet: full base acceleration in 0.1 s.
  base_v_ddot: 10.0         # m/s^3
  base_omega_ddot: 30.0     # rad/s^3

poses:
  # Arm joint configurations used by `mmtrack generate`, in chain order.
  transport: [0.0, -2.0, 1.9, -1.47, -1.5708, 0.0]   # rad, arm folded over the base, flange down

collision:
  # Spheres covering the robot for obstacle clearance (m, in the named frame).
  # Base: four spheres cover the 0.84 m square footprint up to 0.5 m height.
  - {name: base_front_left, frame: base_footprint, offset: [0.21, 0.21, 0.2], radius: 0.3}
  - {name: base_front_right, frame: base_footprint, offset: [0.21, -0.21, 0.2], radius: 0.3}
  - {name: base_rear_left, frame: base_footprint, offset: [-0.21, 0.21, 0.2], radius: 0.3}
  - {name: base_rear_right, frame: base_footprint, offset: [-0.21, -0.21, 0.2], radius: 0.3}
  # Arm (DH link frames: the upper arm and forearm extend along -x of their frames).
  - {name: shoulder, frame: shoulder_link, offset: [0.0, 0.0, 0.0], radius: 0.08}
  - {name: upper_arm_0, frame: upper_arm_link, offset: [0.0, 0.0, 0.0], radius: 0.07}
  - {name: upper_arm_1, frame: upper_arm_link, offset: [-0.14, 0.0, 0.0], radius: 0.07}
  - {name: upper_arm_2, frame: upper_arm_link, offset: [-0.28, 0.0, 0.0], radius: 0.07}
  - {name: elbow, frame: upper_arm_link, offset: [-0.425, 0.0, 0.0], radius: 0.07}
  - {name: forearm_1, frame: forearm_link, offset: [-0.13, 0.0, 0.0], radius: 0.06}
  - {name: forearm_2, frame: forearm_link, offset: [-0.26, 0.0, 0.0], radius: 0.06}
  - {name: wrist_1, frame: wrist_1_link, offset: [0.0, 0.0, 0.0], radius: 0.06}
  - {name: wrist_2, frame: wrist_2_link, offset: [0.0, 0.0, 0.0], radius: 0.05}
  - {name: flange, frame: tool0, offset: [0.0, 0.0, 0.0], radius: 0.05}
