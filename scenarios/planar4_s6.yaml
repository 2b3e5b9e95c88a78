# Scenario 6 on the planar 4-joint arm (robots/planar4.urdf; issue #27): a target the straight
# quintic Cartesian path cannot reach without a dynamic singularity, reached by a joint path planned
# through the path-dependent workspace (ffsms_drake.planning.pdw_planner on the arm-model interface).
# From planar4_cartesian's start, q0 = (30, 60, -30, 20) deg, the end-effector at (1.740 m, 1.897 m,
# 80 deg), to (-0.252 m, 1.854 m, 47.6 deg) in 6 s: the straight path's perfect-tracking joints
# stretch the arm (q2, q3 -> 0) and the measure sqrt(det(J* J*^T)) falls below the controllers'
# threshold (5 % of its start value, 0.0349 m^2) at t = 4.79 s; the plan keeps it above twice that.
# Tracked in joint space under planar4_cartesian's constant joint torques (Eq. (5-5)).
name: planar4_s6
description: "Planar 4-joint arm: a target in the PDW reached by an optimized plan (Scenario 6's analogue)"
base:
  robot:
    file: robots/planar4.urdf
    end_effector: {link: end_effector, offset: [0.0, 0.0, 0.0]}
    mode: planar
  trajectory:
    space: cartesian
    t_f: 6.0
    q0: [30.0, 60.0, -30.0, 20.0]   # deg
    end: [-0.252, 1.854, 47.6]       # x_E (m), y_E (m), theta_E (deg), from the system CM
    planner: optimized
    plan: {cost: smooth, qdot_max: 1.0, qddot_max: 2.0, margin_factor: 2.0, segments: 16}
  disturbance: [4.6, 1.9, 0.25, 0.015]  # N m, planar4_cartesian's
  t_final: 6.0
controllers:
  pid: {kind: pid, omega_n: 7.532, zeta: 0.7}
  pd_mpc: {kind: pd_mpc, omega_n: 7.532, zeta: 0.7, mpc: {N: 10, Tp: 6.0, R: 1.0e-6}}
