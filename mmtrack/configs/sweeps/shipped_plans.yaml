# yaml-language-server: $schema=../schemas/sweep.schema.json
# The shipped plans under the default controller, nominal and under each seeded scenario:
#   mmtrack sweep configs/sweeps/shipped_plans.yaml -o shipped.parquet && mmtrack sweep-report shipped.parquet
# Plans are relative to this file (configs/ links to mmtrack/configs/ in the repository).
plans:
  - ../../../trajectories/straight_pass.yaml
  - ../../../trajectories/curved_pass.yaml
  - ../../../trajectories/pick_and_place.yaml
scenarios: [nominal, part_offset, noise_delay, everything]
controllers: [ltv_mpc]
seeds: [0, 20]
