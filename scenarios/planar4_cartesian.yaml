# The planar 4-joint arm (robots/planar4.urdf) moving its end-effector (x_E, y_E, theta_E)
# along a quintic under constant joint-torque disturbances, as Scenario 1 does for the
# thesis's arm (Section 5.2, Eq. (5-5)). Four joints for three task axes: the redundancy rule
# (pseudo-inverse, null-space term towards the start posture) of ffsms_drake.control.task_space.
name: planar4_cartesian
description: "Planar 4-joint arm: Cartesian quintic under constant joint-torque disturbances"
base:
  robot:
    file: robots/planar4.urdf
    end_effector: {link: end_effector, offset: [0.0, 0.0, 0.0]}
    mode: planar
  trajectory:
    space: cartesian
    t_f: 6.0
    q0: [30.0, 60.0, -30.0, 20.0]   # deg; the end-effector starts at (1.740 m, 1.897 m, 80 deg)
    end: [1.3, 1.7, 100.0]          # x_E (m), y_E (m), theta_E (deg), from the system CM
  # d_i = 0.1 H*_ii(q0) (N m, rounded): the thesis's own proportion, whose S1 disturbance
  # (12, 6, 4) N m is d_i / H_ii = 0.06, 0.04, 0.25 rad/s^2 at the start of Table 5-2
  disturbance: [4.6, 1.9, 0.25, 0.015]  # N m
  t_final: 6.0
default_runs: [pid, pd_mpc]   # the others for the comparison (``run comparison``) or --controllers
controllers:
  pid: {kind: pid, omega_n: 7.532, zeta: 0.7}
  pd_mpc: {kind: pd_mpc, omega_n: 7.532, zeta: 0.7, mpc: {N: 10, Tp: 6.0, R: 1.0e-6}}
  pd: {kind: pd, omega_n: 7.532, zeta: 0.7}
  pd_mpc_constrained:                  # S1's limits (Eqs. (5-13)-(5-14)) on x_E, y_E, theta_E
    kind: pd_mpc
    omega_n: 7.532
    zeta: 0.7
    mpc:
      N: 10
      Tp: 6.0
      R: 1.0e-6
      constraints:
        output_max: [1.0e-6, 1.0e-6, 1.0e-4]   # m, m, deg
        output_window: [0.0, 0.01]
        input_max: [0.5, 0.5, 0.5]             # u_MPC, SI; priority over the output limits
        barrier_time: 0.01
        input_window: [0.0, 0.01]
  pd_dmpc: {kind: pd_dmpc, omega_n: 7.532, zeta: 0.7, mpc: {N: 10, Tp: 6.0, R: 1.0e-6}}
  nmpc: {kind: nmpc, nmpc: {backend: casadi, solver: sqp_rti}}   # real-time iteration on the robot's graph
  tube_mpc:                            # PD + tube MPC; the set from the declared torque bound (the disturbance)
    kind: tube_mpc
    omega_n: 7.532
    zeta: 0.7
    tube: {torque_bound: [4.6, 1.9, 0.25, 0.015], e_max_factor: 1.2}
