# yaml-language-server: $schema=../schemas/sweep.schema.json
# Issue 14's question: how often does the default controller succeed on the shipped plans
# under a real robot's uncertainty (the realistic scenario, drawn per seed)?
#   mmtrack sweep configs/sweeps/realistic.yaml -o realistic.parquet && mmtrack sweep-report realistic.parquet
# 3000 cases: about 40 min on 2 cores (measured: 180 such cases in 131 s). Plans are relative
# to this file (configs/ links to mmtrack/configs/ in the repository).
plans:
  - ../../../trajectories/straight_pass.yaml
  - ../../../trajectories/curved_pass.yaml
  - ../../../trajectories/pick_and_place.yaml
scenarios: [realistic]
controllers: [ltv_mpc]
seeds: [0, 1000]
