# The constrained PD + MPC of Scenario 1 (Section 5.2.2, Eqs. (5-13)-(5-14)) on the spatial 7-joint
# arm (robots/spatial7.urdf): the Cartesian pose path of spatial7_cartesian under its constant
# joint-torque disturbance (d_i = 0.1 H*_ii(q0), the thesis's proportion, as there), with the
# thesis's output limits on the error of every axis in the first 10 ms and its input limits on
# u_MPC, which take priority (Hildreth's QP; the MathematicalProgram cross-check by mpc.solver).
# Six axes, the position then the attitude (rotation vector of R_d R^T); seven joints: the
# redundancy rule of ffsms_drake.control.task_space.
name: spatial7_constrained
description: "Spatial 7-joint arm: constrained PD + MPC (S1's output and input limits) under constant disturbances"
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
  disturbance: [4.1, 6.3, 1.6, 2.2, 0.06, 0.12, 0.0006]  # N m, as spatial7_cartesian
  t_final: 6.0
default_runs: [pid, pd_mpc, pd_mpc_constrained]   # the thesis's S1 runs; the comparison runs every kind
controllers:
  pid: {kind: pid, omega_n: 7.532, zeta: 0.7}
  pd_mpc: {kind: pd_mpc, omega_n: 7.532, zeta: 0.7, mpc: {N: 10, Tp: 6.0, R: 1.0e-6}}
  pd_mpc_constrained:                  # S1's limits (Eqs. (5-13)-(5-14)) on the six axes
    kind: pd_mpc
    omega_n: 7.532
    zeta: 0.7
    mpc:
      N: 10
      Tp: 6.0
      R: 1.0e-6
      constraints:
        output_max: [1.0e-6, 1.0e-6, 1.0e-6, 1.0e-4, 1.0e-4, 1.0e-4]  # m, m, m, deg
        output_window: [0.0, 0.01]
        input_max: [0.5, 0.5, 0.5, 0.5, 0.5, 0.5]  # u_MPC, SI; priority over the output limits
        barrier_time: 0.01   # s: (1 + h d/dt)^3 e <= e_max, as S1
        input_window: [0.0, 0.01]
  # every other controller kind a robot from a file takes, for the comparison (``run comparison``)
  pd: {kind: pd, omega_n: 7.532, zeta: 0.7}
  pd_dmpc: {kind: pd_dmpc, omega_n: 7.532, zeta: 0.7, mpc: {N: 10, Tp: 6.0, R: 1.0e-6}}
  tube_mpc:                            # PD + tube MPC; the set from the declared torque bound (the disturbance)
    kind: tube_mpc
    omega_n: 7.532
    zeta: 0.7
    tube: {torque_bound: [4.1, 6.3, 1.6, 2.2, 0.06, 0.12, 0.0006], e_max_factor: 1.2}
  nmpc: {kind: nmpc, nmpc: {backend: casadi, solver: sqp_rti}}   # real-time iteration on the robot's graph (SO(3))
