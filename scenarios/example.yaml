# Section 4.5: joint-space motion of Table 4-1, nominal parameters (Table 4-2), no
# disturbance, no noise, h_CM = 0. PID (Eq. 4-6, gains 4-34) and PD + MPC (Eq. 4-8,
# gains 4-30, N = 10, Tp = 6 s, R = 1e-6, p from the LQR).
name: example
description: "Section 4.5: model-based PID and PD + MPC in joint space (Table 4-1)"
base:
  plant: multibody
  trajectory:
    space: joint
    t_f: 6.0
    start: [45.0, 110.0, 40.0]   # deg
    end: [20.0, 70.0, -60.0]     # deg
  t_final: 6.0
controllers:
  pid:
    kind: pid
    omega_n: 7.532
    zeta: 0.7
  pd_mpc:
    kind: pd_mpc
    omega_n: 7.532
    zeta: 0.7
    mpc: {N: 10, Tp: 6.0, R: 1.0e-6}
