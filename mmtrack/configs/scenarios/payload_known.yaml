# yaml-language-server: $schema=../schemas/scenario.schema.json
# The 3 kg part of payload.yaml, but the controller's model carries it from the lift on.
# Expected: EE RMS <= 10 mm, grasp success.
name: payload_known
payload:
  mass: 3.0
  radius: 0.05
  known_to_controller: true
