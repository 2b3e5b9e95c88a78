# Mass-damper-spring example of thesis Section 3.4 (SI units).
# R = 1e-6, not the 1e-5 printed in the thesis: see docs/thesis-notes.md Section 3.
mass: 10.0          # kg
damping: 5.0        # N s/m
stiffness: 5.0      # N/m
x_d: 1.0            # m, set-point
x_max: 1.081        # m, output limit of the constrained run
u_max: null         # N, optional input limit on the force (none in Section 3.4)
# s; the output limit is enforced as (1 + h d/dt)^3 e <= e_max with h = barrier_time.
# null = the thesis's chain over the sample period, which diverges here
# (see ffsms_drake/mpc_constraints.py).
barrier_time: 0.01
R: 1.0e-6
N: 10
Tp: 10.0            # s
p: null             # 1/s; null -> |Re| of the dominant LQR pole
dt: 0.0009765625    # s, 1/1024
t_final: 10.0       # s
log_period: 0.0009765625  # s
simulator:
  integration_scheme: runge_kutta3
  accuracy: 1.0e-10
  max_step_size: 0.0009765625
