# The numbers the thesis publishes for its examples and scenarios, as data: the report and each
# scenario's metrics.json set ours beside these. Schema: ffsms_drake.scenarios.thesis.
# Sources and errata: docs/thesis-notes.md Section 6. Percentages are reductions of the largest
# absolute error, PD + MPC against PID, per axis (x, y, theta; joints 1-3 for S3).
# Numbers are written as printed: integers stay integers, floats carry a decimal point.
example:
  max_abs_joint_error_rad: {pd_mpc: 1.0e-8, pid: 1.0e-9}
  note: "Section 4.5.3-4.5.4: errors 'about 1e-8' (PD + MPC) and 'about 1e-9' (PID) rad, attributed to the Adams model's accuracy; K_mpc = [-153.99, -9.97, -1000.1], p = 5.5110."
  K_mpc: [-153.99, -9.97, -1000.1]   # Eq. (4-32)
  p: 5.5110
msd:                                  # Section 3.4
  p: 2.3075
  K_mpc: [410.07, 86.00, 960.12]
  closed_loop_poles: [[-2.24, 3.97], [-4.61, 0.0]]   # (re, im); a complex pair is given once
  unconstrained_peak_m: 1.082
  constrained_limit_m: 1.081
  force_drop_time_s: 1.033            # l. 1553: "at t = 1.033 s ... the control force plummets"
  note: "Section 3.4, Figures 3-4 to 3-7; printed R = 1e-5 (see docs/thesis-notes.md Section 3)"
s1:
  reduction_vs_pid: {pd_mpc: [43, 43, 43], pd_mpc_constrained: [90, 80, 96]}
  max_torque_change_pd_mpc_vs_pid_percent: [0, 0, 2]
  wall_time_s: {pid: 79, pd_mpc: 82, pd_mpc_constrained: 82}
  final_error_below: {pid: 1.0e-5, pd_mpc: 1.0e-6}
  note: "Section 5.2.2; timings in Simulink + Adams with plotting, other hardware"
s2:
  reduction_vs_pid: {pd_mpc: [50, 57, 57], pd_mpc_constrained: [50, 57, 57]}
  max_torque_change_constrained_vs_pid_percent: [4, 4, null]
  converges_constrained: {x: false, theta: true}   # l. 2426: theta converges smoothly, x does not
  note: "Section 5.3.2, model = Table 5-3 x column, plant nominal"
s3:
  reduction_vs_pid: {pd_mpc: [52, 52, 56]}
  note: "Section 5.4.2; torques 'almost identical'"
s4:
  errors_similar: true                # l. 2592, l. 2602: similar errors at both variances
  torque_variation: {"1e-10": similar, "1e-08": pid_more}   # l. 2592; l. 2602: PID needs more sudden changes
  note: "Section 5.5.2: similar errors for both controllers; at variance 1e-8 the PID needs more sudden torque changes than PD + MPC for the same error"
montecarlo:                           # Table 5-3
  max_error: {pid: [7.919e-5, 7.176e-5, 18.0e-4], pd_mpc: [3.925e-5, 3.645e-5, 8.818e-4]}
  params_at_max:                      # columns x, y, theta of Table 5-3
    x: {m: [540.9, 39.81, 41.80, 20.98], r: [1.384, 1.019, 1.046, 0.2576], l: [1.042, 0.993, 0.244]}
    y: {m: [595.1, 38.65, 41.51, 20.77], r: [1.376, 0.9631, 1.046, 0.2534], l: [0.9611, 1.037, 0.2552]}
    theta: {m: [510.7, 38.61, 40.82, 20.93], r: [1.364, 1.016, 1.042, 0.2511], l: [0.9631, 1.049, 0.2405]}
  note: "Section 5.3.1, 200 samples, Matlab Sensitivity Analysis; the unit of the theta error is not given"
