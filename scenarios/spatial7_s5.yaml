# Scenario 5's analogue on the spatial 7-joint arm (robots/spatial7.urdf): residual momentum about
# the system CM, angular and linear, [h (kg m^2/s); P (kg m/s)], on spatial7_s1's Cartesian path
# without its disturbance. The base (1200 kg, about 450 kg m^2) then turns at about h / I =
# 0.02 rad/s and drifts at P / M = 1 cm/s. The controllers' model underestimates the momentum by
# 20 % (model.momentum = 0.8 [h; P]), a misestimate like S5's factor 0.8; with the momentum known
# the same runs track to rounding (tests/scenarios/test_spatial7_scenarios.py).
name: spatial7_s5
description: "Spatial 7-joint arm, S5 analogue: residual momentum [h; P], the model's 20 % low"
base:
  robot:
    file: robots/spatial7.urdf
    end_effector: {link: end_effector, offset: [0.0, 0.0, 0.0]}
    mode: spatial
  trajectory:
    space: cartesian
    t_f: 6.0
    q0: [0.0, 30.0, 0.0, 60.0, 0.0, 45.0, 0.0]  # deg
    end: [1.6, 0.4, 1.2, 180.0, 30.0, 160.0]    # x, y, z (m), roll, pitch, yaw (deg)
  momentum: [4.0, -6.0, 8.0, 12.0, -6.0, 4.0]        # [h; P]: kg m^2/s, kg m/s
  model:
    momentum: [3.2, -4.8, 6.4, 9.6, -4.8, 3.2]       # 0.8 [h; P]
  t_final: 6.0
controllers:
  pd: {kind: pd, omega_n: 7.532, zeta: 0.7}
  pid: {kind: pid, omega_n: 7.532, zeta: 0.7}
  pd_mpc: {kind: pd_mpc, omega_n: 7.532, zeta: 0.7, mpc: {N: 10, Tp: 6.0, R: 1.0e-6}}
