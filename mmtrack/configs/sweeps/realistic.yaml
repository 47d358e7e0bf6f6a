# yaml-language-server: $schema=../schemas/sweep.schema.json
# Issue 14's question: how often does the default controller succeed on the shipped plans
# under a real robot's uncertainty (the realistic scenario, drawn per seed)?
#   mmtrack sweep configs/sweeps/realistic.yaml -o realistic.parquet && mmtrack sweep-report realistic.parquet
# 3000 cases: 51 min on 2 cores (measured 2026-12-15: 99.4 % success, curved_pass 98.2 %;
# benchmarks/RESULTS.md). Plans are relative
# to this file (configs/ links to mmtrack/configs/ in the repository).
plans:
  - ../../../trajectories/straight_pass.yaml
  - ../../../trajectories/curved_pass.yaml
  - ../../../trajectories/pick_and_place.yaml
scenarios: [realistic]
controllers: [ltv_mpc]
seeds: [0, 1000]
