# Scenario 1's analogue on the spatial 7-joint arm (robots/spatial7.urdf): constant joint-torque
# disturbances (Eq. (5-5)) on a Cartesian pose quintic (position and attitude, 6 axes; 7 joints,
# the redundancy rule of ffsms_drake.control.task_space), the controllers' model perfect, zero
# momentum. PD (no integral action: the disturbance leaves a steady error), PID (Eqs. (5-6)-(5-8))
# and PD + Laguerre MPC (Eqs. (5-9)-(5-12)), as the thesis compares them on its arm.
name: spatial7_s1
description: "Spatial 7-joint arm, S1 analogue: constant joint-torque disturbances, Cartesian pose quintic"
base:
  robot:
    file: robots/spatial7.urdf
    end_effector: {link: end_effector, offset: [0.0, 0.0, 0.0]}
    mode: spatial
  trajectory:
    space: cartesian
    t_f: 6.0
    q0: [0.0, 30.0, 0.0, 60.0, 0.0, 45.0, 0.0]  # deg; the end-effector starts at (1.887, 0, 1.399) m
    end: [1.6, 0.4, 1.2, 180.0, 30.0, 160.0]    # x, y, z (m), roll, pitch, yaw (deg)
  # d_i = 0.1 H*_ii(q0) (N m, rounded): the thesis's own proportion, whose S1 disturbance
  # (12, 6, 4) N m is d_i / H_ii = 0.06, 0.04, 0.25 rad/s^2 at the start of Table 5-2
  disturbance: [4.1, 6.3, 1.6, 2.2, 0.06, 0.12, 0.0006]  # N m
  t_final: 6.0
controllers:
  pd: {kind: pd, omega_n: 7.532, zeta: 0.7}
  pid: {kind: pid, omega_n: 7.532, zeta: 0.7}
  pd_mpc: {kind: pd_mpc, omega_n: 7.532, zeta: 0.7, mpc: {N: 10, Tp: 6.0, R: 1.0e-6}}
