# A planar 4-joint arm on a 1000 kg base (robots/planar4.urdf): joint-space quintic motion with
# the model-based PD, PID and PD + MPC laws of Chapter 4 (Eq. (4-3), Eq. (4-6), Eq. (4-8)),
# generalized to n joints, on a MultibodyPlant built from the file. Perfect model, no
# disturbance: every law tracks to rounding.
name: planar4_joint
description: "Planar 4-joint arm: joint-space quintic, perfect model"
base:
  robot:
    file: robots/planar4.urdf
    end_effector: {link: end_effector, offset: [0.0, 0.0, 0.0]}
    mode: planar
  trajectory:
    space: joint
    t_f: 6.0
    start: [30.0, 60.0, -30.0, 20.0]   # deg
    end: [10.0, 90.0, -60.0, 40.0]  # deg
  t_final: 6.0
controllers:
  pd: {kind: pd, omega_n: 7.532, zeta: 0.7}
  pid: {kind: pid, omega_n: 7.532, zeta: 0.7}
  pd_mpc: {kind: pd_mpc, omega_n: 7.532, zeta: 0.7, mpc: {N: 10, Tp: 6.0, R: 1.0e-6}}
