# The spatial 7-joint arm (robots/spatial7.urdf) under sensor noise with an EKF in the loop: the
# analogue of Scenario 4 (Section 5.5) for a robot from a file. The path is spatial7_cartesian's
# (its end-effector pose, 6 axes, rest to rest: a file robot's paths have no end velocity yet), with
# no disturbance. Every one of the 40 measured signals (q, q', the base's and the end-effector's
# position, quaternion and twist) gets noise of variance 1e-8 (S4's higher level), sampled every
# 1/256 s; the EKF (model.discrete_arm_model: a multiplicative quaternion error state for the base's
# attitude) runs at that period on the controller's model and both controllers, sampled at the
# same period, read its estimate. R = measurement_variance I: the noise the loop injects.
name: spatial7_s4
description: "Spatial 7-joint arm: Cartesian pose quintic, measurement noise and an EKF (the S4 analogue)"
base:
  robot:
    file: robots/spatial7.urdf
    end_effector: {link: end_effector, offset: [0.0, 0.0, 0.0]}
    mode: spatial
  trajectory:
    space: cartesian
    t_f: 6.0
    q0: [0.0, 30.0, 0.0, 60.0, 0.0, 45.0, 0.0]  # deg, as spatial7_cartesian
    end: [1.6, 0.4, 1.2, 180.0, 30.0, 160.0]    # x, y, z (m), roll, pitch, yaw (deg)
  noise_variance: 1.0e-8
  noise_sampling_interval: 0.00390625         # 1/256 s
  noise_seed: 2026
  estimator: {kind: ekf, measurement_variance: 1.0e-8}
  t_final: 6.0
controllers:
  pid: {kind: pid, omega_n: 7.532, zeta: 0.7, sampling: zoh, mpc: {dt: 0.00390625}}
  pd_mpc: {kind: pd_mpc, omega_n: 7.532, zeta: 0.7, sampling: zoh, mpc: {N: 10, Tp: 6.0, R: 1.0e-6, dt: 0.00390625}}
