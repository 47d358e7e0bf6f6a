# yaml-language-server: $schema=../schemas/scenario.schema.json
# Skid-steer slip: 10 % longitudinal, and sideways slip growing with turning.
# Expected: EE RMS <= 10 mm, grasp success.
name: slip
slip:
  longitudinal: 0.10             # ground speed = 0.9 v
  lateral_gain: 0.15             # sideways velocity = 0.15 v omega [m/s]
