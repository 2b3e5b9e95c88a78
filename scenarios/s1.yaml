# Scenario 1 (Section 5.2): constant joint-torque disturbances d = (12, 6, 4) N m (Eq. 5-5),
# Cartesian motion of Table 5-2, parameters known (Table 5-1), h_CM = 0.
name: s1
description: "Scenario 1: constant disturbances, Cartesian motion (Table 5-2)"
base:
  plant: multibody
  trajectory:
    space: cartesian
    t_f: 6.0
    start: [0.2675, 1.9220, 195.0]   # x_E (m), y_E (m), theta_E (deg), from the system CM
    end: [-2.0, 1.8, 170.0]
    theta0: 0.0
    elbow: 1
  disturbance: [12.0, 6.0, 4.0]
  t_final: 6.0
default_runs: [pid, pd_mpc, pd_mpc_constrained]   # the thesis's runs; the others on request
controllers:
  pid: {kind: pid, omega_n: 7.532, zeta: 0.7}                      # Eqs. (5-6)-(5-8)
  pd_mpc: {kind: pd_mpc, omega_n: 7.532, zeta: 0.7,                 # Eqs. (5-9)-(5-12)
           mpc: {N: 10, Tp: 6.0, R: 1.0e-6}}
  pd_mpc_constrained:                                              # Eqs. (5-13)-(5-14)
    kind: pd_mpc
    omega_n: 7.532
    zeta: 0.7
    mpc:
      N: 10
      Tp: 6.0
      R: 1.0e-6
      constraints:
        output_max: [1.0e-6, 1.0e-6, 1.0e-4]   # m, m, deg (1e-4 pi/180 rad)
        output_window: [0.0, 0.01]
        input_max: [0.5, 0.5, 0.5]             # u_MPC, SI; priority over the output limits
        barrier_time: 0.01   # s: (1 + h d/dt)^3 e <= e_max; the thesis's literal chain diverges (see REPORT)
        input_window: [0.0, 0.01]
  # issue #21: the comparison's controllers (run them with --controllers, or run comparison)
  # the real-time iteration on the CasADi graph (issue #28: no solve over the period on S1-S4; docs/nmpc.md)
  nmpc: {kind: nmpc, nmpc: {backend: casadi, solver: sqp_rti}}
  nmpc_constrained:                           # torque limits just below PID's peaks (86.5, 21.0, 5.45 N m)
    kind: nmpc
    nmpc: {backend: casadi, solver: sqp_rti, tau_max: [80.0, 20.0, 5.2]}
  tube_mpc:                                   # PD + tube MPC; the set from S1's torque bound (docs/tube-mpc.md)
    kind: tube_mpc
    tube: {torque_bound: [12.0, 6.0, 4.0], e_max_factor: 1.2}
  # issue #32: PD + H-infinity state feedback on the error model of Eq. (4-9) (docs/robust-control.md)
  pd_hinf: {kind: pd_hinf}
  # issue #32 item 5: the robust comparison sweeps S1's path (the thesis sweep's scenario) with the model
  # perturbed (Section 5.3.2); these are S2's entries, so the sweep's runs are S2's controllers (docs/robust-control.md)
  tube_mpc_eq_5_15:                           # PD + tube MPC; the set from the Eq. (5-15) ranges, as s2.yaml's tube_mpc
    kind: tube_mpc
    tube: {parameter_ranges: eq_5_15, e_max_factor: 1.2}
  multistage_nmpc: {kind: multistage_nmpc}    # the NMPC over a scenario tree of the Eq. (5-15) box
  minmax_mpc: {kind: minmax_mpc, mpc: {dt: 0.00390625}}   # PD + min-max MPC on the error model, 1/256 s
  pd_dmpc_256: {kind: pd_dmpc, mpc: {dt: 0.00390625}}     # PD + discrete Laguerre MPC at the same period
  pd_adaptive: {kind: pd_adaptive}            # the PD law with online inertial-parameter estimation
