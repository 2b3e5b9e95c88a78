# Scenario 3 (Section 5.4): a captured object merged into link 3 (Eqs. 5-18 - 5-20);
# the plant has the nominal object, the controller's model the estimated one (Table 5-4).
name: s3
description: "Scenario 3: captured object of unknown mass, joint-space motion (Table 5-5)"
base:
  plant: multibody
  robot:
    thesis_arm:
      captured_object: {m_s: 200.0, I_s: 100.0, r_s: 0.8}
  model:
    thesis_arm:
      captured_object: {m_s: 220.0, I_s: 110.0, r_s: 0.76}
  trajectory:
    space: joint
    t_f: 6.0
    start: [45.0, 110.0, -60.0]   # deg
    end: [20.0, 60.0, -70.0]
  t_final: 6.0
default_runs: [pid, pd_mpc]   # the thesis's runs; the others on request
controllers:
  pid: {kind: pid}
  pd_mpc: {kind: pd_mpc, mpc: {N: 10, Tp: 6.0, R: 1.0e-6}}
  # issue #21: the comparison's controllers (run them with --controllers, or run comparison)
  nmpc: {kind: nmpc, nmpc: {backend: casadi, solver: sqp_rti}}   # the real-time iteration (docs/nmpc.md)
  tube_mpc:                                   # PD + tube MPC; the set from +-10 % on the model's parameters
    kind: tube_mpc                            # (the object's estimate is 10 % off in mass and inertia)
    tube: {parameter_spread: 0.1, e_max_factor: 1.2}
  # issue #32: PD + H-infinity state feedback on the error model of Eq. (4-9) (docs/robust-control.md)
  pd_hinf: {kind: pd_hinf}
  # issue #32: the PD law with online inertial-parameter estimation (docs/robust-control.md)
  pd_adaptive: {kind: pd_adaptive}
  # issue #32 item 5: the robust comparison's runs on S3 (docs/robust-control.md); their uncertainty is the
  # object's estimate, 10 % off in mass and inertia (link 3 with the object merged, Eq. (5-18)) and 5 % in r_s
  multistage_nmpc:                            # the NMPC over the corners of link 3's box: m3 (I3 with it) +-10 %, r3 +-5 %
    kind: multistage_nmpc
    multistage:
      factors:                                # m0..m3, l1..l3, r0..r3; the nominal (all 1) comes first by itself
        - [1.0, 1.0, 1.0, 0.9, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.95]
        - [1.0, 1.0, 1.0, 0.9, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.05]
        - [1.0, 1.0, 1.0, 1.1, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.95]
        - [1.0, 1.0, 1.0, 1.1, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.05]
  minmax_mpc:                                 # PD + min-max MPC on the error model, 1/256 s, gain range +-10 %
    kind: minmax_mpc
    mpc: {dt: 0.00390625}
    minmax: {gamma_range: [0.9, 1.1]}
  pd_dmpc_256: {kind: pd_dmpc, mpc: {dt: 0.00390625}}     # PD + discrete Laguerre MPC at the same period
