# yaml-language-server: $schema=../schemas/scenario.schema.json
# Sensor noise on the measured state and a one-period actuator delay.
# Expected: EE RMS <= 10 mm, grasp success.
name: noise_delay
noise:
  position: 0.002                # m
  heading: 0.002                 # rad
  twist: 0.005                   # m/s, rad/s
  joint: 0.0002                  # rad
  joint_velocity: 0.002          # rad/s
delay_periods: 1
