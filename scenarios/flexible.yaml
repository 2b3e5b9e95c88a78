# Issue #33: Scenario 1's path and disturbance on a compliant arm (docs/flexibility.md).
# The thesis's rigid controllers run unchanged on flexible plants; the composite law adds the fast
# term -k_v (theta' - q') of the singular-perturbation design. The motion ends at t_f = 6 s; the
# runs go on to t_final to show what vibrates after it.
name: flexible
description: "Issue #33: S1 on flexible joints (three stiffnesses) and flexible links, and a stiffness sweep"
scenario: s1
t_final: 9.0
controllers: [pid, pd_mpc]          # S1's runs (the rigid designs)
composite_gain: 30.0                # k_v, N m s/rad: each rigid law + the fast term on flexible joints
joints:
  stiffness_levels: [1.0e4, 1.0e5, 1.0e6]   # N m/rad, link side (joint modes sqrt(k / B) = 100, 316, 1000 rad/s)
  damping_ratio: 0.02               # of each joint's spring on its rotor: d = 2 zeta sqrt(k N^2 J_m)
  rotor_inertia: 1.0e-4             # kg m^2, motor side
  gear_ratio: 100.0                 # reflected inertia N^2 J_m = 1 kg m^2
links:
  # aluminium tubes of the thesis's lengths and masses: E = 70 GPa, 100 mm outer diameter, 3 mm wall,
  # I = pi (D^4 - d^4) / 64 = 1.077e-6 m^4, EI = 7.5e4 N m^2
  links: [link1, link2]   # link3 (0.5 m): its first mode, 609 rad/s clamped, is far above the loop
  EI: 7.5e4
  segments: 5                       # the first three clamped modes within 0.85, 2.7, 3.5 % (tests/model/test_beam_modes.py)
  radius: 0.05
  damping_ratio: 0.005              # of each link's first mode (the rest of the arm held): aluminium structures 0.5-2 %
# the linear MPC on the flexible model (controller.kind: flexible_mpc; docs/flexibility.md): a run
# "flexible_mpc" on every flexible case, re-linearised at every sample, the springs' and the links'
# pieces' rates in its cost
flexible_mpc: {dt: 0.0078125, horizon: 32}
# each composite run also with Spong's fast term about the slow manifold, -k_v (theta' - q' - tau_rigid' / k)
# (controller.deflection_manifold): "<run>_manifold"
manifold_runs: true
sweep:
  stiffness: [1.0e3, 3.0e3, 1.0e4, 3.0e4, 1.0e5, 3.0e5, 1.0e6, 3.0e6, 1.0e7]
  controllers: [pid, pid_composite, pid_manifold, flexible_mpc]
  # the rigid design is "good enough" while its largest position error stays within this factor of the
  # rigid limit's (the rotors welded) and its residual vibration (less the rigid limit's motion) below
  # vibration_max, m: a tenth of S1's PID error
  error_factor: 1.5
  vibration_max: 1.0e-5
