# yaml-language-server: $schema=../schemas/scenario.schema.json
# A 3 kg part, attached at the grasp, unknown to the controller's model.
# Expected: EE RMS <= 10 mm, grasp success (<= 5 mm to the part over the window).
name: payload
payload:
  mass: 3.0                      # kg
  radius: 0.05                   # m, solid sphere at the flange
  known_to_controller: false
