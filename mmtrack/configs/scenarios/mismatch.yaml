# yaml-language-server: $schema=../schemas/scenario.schema.json
# Model mismatch: the simulated arm's links are 10 % heavier than the controller believes.
name: mismatch
link_mass_scale: 1.10
link_inertia_scale: 1.10
