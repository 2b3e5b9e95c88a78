# A spatial 7-joint arm on a 1200 kg satellite (robots/spatial7.urdf, free-floating base on a
# quaternion joint): joint-space quintic motion with the n-joint model-based laws, perfect
# model, no disturbance.
name: spatial7_joint
description: "Spatial 7-joint arm on a satellite: joint-space quintic, perfect model"
base:
  robot:
    file: robots/spatial7.urdf
    end_effector: {link: end_effector, offset: [0.0, 0.0, 0.0]}
    mode: spatial
  trajectory:
    space: joint
    t_f: 6.0
    start: [0.0, 30.0, 0.0, 60.0, 0.0, 45.0, 0.0]     # deg
    end: [40.0, 50.0, -30.0, 80.0, 20.0, 30.0, 45.0]
  t_final: 6.0
controllers:
  pd: {kind: pd, omega_n: 7.532, zeta: 0.7}
  pid: {kind: pid, omega_n: 7.532, zeta: 0.7}
  pd_mpc: {kind: pd_mpc, omega_n: 7.532, zeta: 0.7, mpc: {N: 10, Tp: 6.0, R: 1.0e-6}}
