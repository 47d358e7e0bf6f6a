# yaml-language-server: $schema=schemas/plan.schema.json
# Default options of `mmtrack plan` (and of the retiming inside `mmtrack simulate`).
# Override any key from the command line: --set retime.gridpoints=2000
robot: smb_ur5                # shipped robot name or path to a robot YAML

validation:
  lateral_tolerance: 0.05     # sideways base displacement between rows / displacement (≈ 3°)
  lateral_slack: 0.001        # m, sideways displacement always accepted between rows
  max_heading_step: 1.5707963267948966  # rad (pi/2), largest heading change between rows (larger = a real jump)
  grasp_tolerance: 0.002      # m, EE distance to the part that counts as "on the part"

retime:
  dt: 0.02                    # s, period of the delivered reference (controller rate 50 Hz)
  gridpoints: 1000            # TOPP-RA gridpoints along the path, at least
  grid_step: 0.01             # largest gridpoint spacing (path parameter, m): more for long paths
  check_rate: 1000.0          # Hz, dense re-check of every limit on the result
  max_iterations: 12          # dense checks allowed (overshoot between gridpoints, jerk)
  limit_jerk: true            # respect the robot's jerk limits (smoothed TOPP-RA); false: time-optimal
  lateral_tolerance: 0.05     # sideways/total base speed of the interpolated path
  angle_weight: 0.05          # m per rad of joint/heading motion in the chord-length parameter
  headroom: 0.0               # fraction of every rate limit left to the feedback (0: time-optimal;
                              # 0.05 lets the base make up 10 % wheel slip at full speed)
  settle_time: 1.0            # s the reference holds its final state at rest (phase settle)
  feedback_margin: 0.02       # fraction of the base speed and turn rate, joint and tool speed
                              # limits left to the controller on top of headroom (a reference
                              # at 100 % of a limit the controller bounds cannot be caught up)
  window:                     # inside the grasp and place windows
    base_speed: 0.3           # m/s
    joint_speed_scale: 1.0    # fraction of the arm joint speed limits

bag:                          # plans read from a rosbag2 folder (see docs: Plan files)
  topic: null                 # DisplayTrajectory / RobotTrajectory / JointTrajectory topic; null: the first
  path_topic: null            # nav_msgs/Path of the base beside a JointTrajectory; null: the first
  gripper: null               # {joint: NAME, closed_above: 0.5} or {close_at: T, open_at: T} [s]
  options: null               # YAML of plan metadata (part, stations, grasp_window, ...) over the bag's
