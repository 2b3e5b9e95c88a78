# Scenario 2's analogue on the spatial 7-joint arm (robots/spatial7.urdf): parametric uncertainty.
# The plant is the file's robot; the controllers' model has every link's mass and rotational
# inertia misestimated (Eq. (5-15)'s rule: the spatial inertia scaled by one factor per link) at a
# corner of the sweep's ranges (base [0.80, 1.05], links [0.95, 1.05]), as S2's worst case is one
# (Table 5-3's x column: base 0.90, links 1.00 to 1.05): the base light, the three inner links
# heavy, the outer ones light. Joint-space quintic, no disturbance, zero momentum. Its Monte-Carlo
# draws the factors on the model instead (Eq. (5-15) uniform per link, every run per sample):
#   ffsms-drake montecarlo --robot-scenario spatial7_s2 --perturb model --samples 20 --out DIR
name: spatial7_s2
description: "Spatial 7-joint arm, S2 analogue: the controllers' model with misestimated link inertias"
base:
  robot:
    file: robots/spatial7.urdf
    end_effector: {link: end_effector, offset: [0.0, 0.0, 0.0]}
    mode: spatial
  model:
    inertia_factors: {base: 0.8, link1: 1.05, link2: 1.05, link3: 1.05, link4: 0.95, link5: 0.95, link6: 0.95,
                      link7: 0.95}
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
