# yaml-language-server: $schema=../schemas/sweep.schema.json
# Every shipped controller on the shipped plans, nominal and in every shipped scenario (the
# converged NMPCs, seconds a step, on the nominal case only; the RTI NMPC, ~10 ms a step,
# everywhere): the controller comparison.
#   python benchmarks/compare_controllers.py            # runs this sweep, prints the table
#   mmtrack sweep configs/sweeps/controllers.yaml -o controllers.parquet && mmtrack sweep-report controllers.parquet
# Plans are relative to this file (configs/ links to mmtrack/configs/ in the repository).
plans:
  - ../../../trajectories/straight_pass.yaml
  - ../../../trajectories/curved_pass.yaml
  - ../../../trajectories/pick_and_place.yaml
seeds: [1, 2]
grids:
  - controllers: [ltv_mpc, ltv_mpc_precise, ltv_mpc_full, nmpc_rti, classical]
    scenarios: [nominal, part_offset, payload, payload_known, slip, noise_delay, mismatch,
                obstacle_path, obstacle_arm, obstacle_wall, everything]
  - controllers: [nmpc, nmpc_gn, nmpc_sqp, nmpc_fatrop]
    scenarios: [nominal]
