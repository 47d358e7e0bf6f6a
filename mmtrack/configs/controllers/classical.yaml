# yaml-language-server: $schema=../schemas/simulate.schema.json
# The classical pair of the thesis, for comparison: nonlinear unicycle tracking for the base
# (eq. 4.12) and computed-torque PD for the arm (eq. 3.5). Tuning rule in
# mmtrack/control/classical.py: k1 = k3 = 2 zeta sqrt(omega_ref^2 + b v_ref^2), k2 = b;
# Kp = omega_n^2, Kd = 2 zeta omega_n (critically damped, omega_n well below the 50 Hz rate).
controller: classical
classical:
  base_zeta: 0.7
  base_b: 10.0          # 1/m^2
  arm_omega_n: 10.0     # rad/s
  arm_zeta: 1.0
