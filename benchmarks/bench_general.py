"""General-model benchmark (issue #17): the 7-joint spatial joint-space PD run against plain SciPy.

The run is ``scenarios/spatial7_joint.yaml``, controller ``pd`` (6 s): a 7-joint arm on a
satellite (quaternion base), the model-based joint-space PD law (``FreeFloatingLaw.torque``,
H* a_cmd + b* from the controller's FreeFloatingModel) evaluated at every integrator stage.

* ours: ``simulate`` (Drake Simulator over planner -> FreeFloatingController ->
  FreeFloatingPlant, loggers at every step) with its automatic integrator,
  ``LoopConfig.simulator_config()``: RK5 (Dormand-Prince), fixed step 1/128 s, no error
  control. Timed: ``LoopResult.wall_time_s`` (the Simulator, the run and the results; the
  diagram's build is excluded, as in ``bench_closed_loop.py``).
* SciPy: a plain loop over the same functions. The plant, the law and the start come from
  ``build_loop`` of the same configuration (the very FreeFloatingPlant's MultibodyPlant
  and the very FreeFloatingLaw object); the state x is the MultibodyPlant's positions and
  velocities (27: base quaternion and position, 7 joints; base [w; v], 7 rates). rhs(t, x) sets
  a context of that MultibodyPlant of its own (a copy of the plant's parameters), builds the
  vector the joint-space law reads, [q, q'] straight from x (ours reads the plant's C++ pick
  ``joint_measured``, the same numbers), evaluates the quintic
  (``QuinticTrajectory.evaluate``), tau = ``law.torque(desired, y)``, fixes the plant's applied
  generalized force to tau on the arm's velocities and returns ``EvalTimeDerivatives`` (the
  forward dynamics and the quaternion rate ``MapVelocityToQDot`` in one). Four variants:

  - ``scipy fixed``: ``solve_ivp(method="RK45")`` with ``first_step = max_step = 1/128 s`` and
    tolerances so loose that every step is accepted: the same Dormand-Prince tableau on the
    same steps as ours, so the two trajectories agree to round-off (same method, same steps: a
    comparison of loops, not integrators), but nothing logged.
  - ``scipy fixed + logs``: the same, and after the integration the signals ours logs at every
    step (desired, the FreeFloatingPlant's full measured vector, tau, the error), computed with the
    same functions from the steps: the same run with the same results. **The ratio ours / SciPy
    is against this one**; the bare integration's ratio is printed too.
  - ``scipy adaptive``: ``solve_ivp(method="RK45")`` with error control (``--rtol``,
    ``--atol``), what a plain script would write; its error against the reference is printed
    to show it is comparable.
  - ``dp5 loop``: a hand-written fixed-step loop with the same tableau (``RK45.A/B/C``), 6
    evaluations per step and nothing else (no error estimate): the leanest plain loop.

Every repeat runs the four side by side, in one process, alternating (ours, then each SciPy
variant); medians are printed with the number of rhs / law evaluations (Drake's derivative
evaluations; the rhs calls) and the cost per evaluation. The trajectories are checked against
each other (max |q_ours - q| at the end, and over all steps for the fixed-step ones, which
share ours' time grid) and against a reference run (ours, RK5 with error control at accuracy
1e-13). ``--profile N`` prints the N top entries of a cProfile of one of our runs.

    python benchmarks/bench_general.py [--repeats 5] [--t-final 6] [--rtol 1e-10 --atol 1e-12] [--profile 25]
"""

from __future__ import annotations

import argparse
import copy
import statistics
import time

import numpy as np
from pydrake.systems.analysis import SimulatorConfig
from scipy.integrate import RK45, solve_ivp

from ffsms_drake.diagrams.closed_loop import build_loop, simulate
from ffsms_drake.model.free_floating import BASE_JOINT
from ffsms_drake.scenarios.robot import load_robot_scenario

SCENARIO, RUN = "spatial7_joint", "pd"


def config(t_final=None):
    return load_robot_scenario(SCENARIO).run_config(RUN, t_final=t_final)


# ---- ours --------------------------------------------------------------------------------------
def ours_run(cfg):
    """(wall s, derivative evaluations, logged t, logged q (rows per step))."""
    sims = []
    r = simulate(cfg, on_simulator=sims.append)
    n = len(r.joint_names)
    return r.wall_time_s, sims[0].get_integrator().get_num_derivative_evaluations(), r.t, r.measured[:, :n]


def reference_q_end(cfg):
    """q(T) of ours with error-controlled RK5 at accuracy 1e-13 (the accuracy yardstick)."""
    cfg = copy.deepcopy(cfg)
    cfg.simulator = SimulatorConfig(integration_scheme="runge_kutta5", accuracy=1e-13, use_error_control=True,
                                    max_step_size=1.0 / 64.0)
    return ours_run(cfg)[3][-1]


# ---- the plain loop ------------------------------------------------------------------------------
class PlainLoop:
    """The closed loop of ``cfg`` as x0 and rhs(t, x) over the same MultibodyPlant and law."""

    def __init__(self, cfg):
        _, h = build_loop(cfg)  # the very plant, law and start ours runs on (diagram unused)
        ffp, self.law, start = h["plant"], h["law"], h["start"]
        self.traj = start.trajectory
        mbp = self.mbp = ffp.plant
        names = ffp.model.joint_names
        self.n, nq = len(names), mbp.num_positions()
        joints = [mbp.GetJointByName(j) for j in names]
        self.aq = np.array([j.position_start() for j in joints])
        self.av = np.array([j.velocity_start() for j in joints])
        base = mbp.GetJointByName(BASE_JOINT)
        self.bq = np.arange(base.position_start(), base.position_start() + 7)  # w x y z, x y z
        self.bv = nq + np.arange(base.velocity_start(), base.velocity_start() + 6)  # [w; v]
        self.avx = nq + self.av
        # the initial state exactly as simulate (run_loop) sets it, on the plant diagram's own context
        dctx = ffp.CreateDefaultContext()
        ffp.set_inertia_factors(dctx, cfg.robot.inertia_factors or None)
        ffp.set_initial_state(dctx, start.q0, np.zeros(self.n), start.base_attitude, cfg.plant_momentum())
        pc = ffp.plant_context(dctx)
        self.x0 = mbp.GetPositionsAndVelocities(pc).copy()
        self.ffp, self.dctx = ffp, dctx
        # a MultibodyPlant context of its own, with the plant's parameters (inertia factors)
        self.ctx = mbp.CreateDefaultContext()
        self.ctx.SetTimeStateAndParametersFrom(pc)
        self.port = mbp.get_applied_generalized_force_input_port()
        self.gf = np.zeros(mbp.num_velocities())
        self.L = self.law.layout
        self.nfev = 0

    def measured(self, x):
        """The law's measured vector from the state: [q, q'] (what ours reads, the plant's joint_measured)."""
        return np.concatenate([x[self.aq], x[self.avx]])

    def logs(self, ts, X):
        """What ours logs at every step, from the plain loop's steps: desired, the full measured
        vector (the FreeFloatingPlant's own measurement), tau and the error (equal work)."""
        ffp, dctx = self.ffp, self.dctx
        pc = ffp.plant_context(dctx)
        port = ffp.GetOutputPort("measured")
        out = []
        for t, x in zip(ts, X):
            p, v, a = self.traj.evaluate(t)
            d = np.concatenate([p, v, a])
            self.mbp.SetPositionsAndVelocities(pc, x)
            y = port.Eval(dctx).copy()
            j = self.measured(x)
            out.append((d, y, self.law.torque(d, j), self.law.error(d, j)))
        return out

    def rhs(self, t, x):
        self.nfev += 1
        mbp, ctx = self.mbp, self.ctx
        mbp.SetPositionsAndVelocities(ctx, x)
        p, v, a = self.traj.evaluate(t)
        tau = self.law.torque(np.concatenate([p, v, a]), self.measured(x))
        self.gf[self.av] = tau
        self.port.FixValue(ctx, self.gf)
        return mbp.EvalTimeDerivatives(ctx).CopyToVector()


def dp5_fixed(rhs, x0, h, steps):
    """Fixed-step Dormand-Prince 5 (SciPy's RK45 tableau), 6 evaluations per step; rows per step."""
    A, B, C = RK45.A, RK45.B, RK45.C
    K = np.empty((6, len(x0)))
    x, X = np.array(x0, float), [np.array(x0, float)]
    for k in range(steps):
        t = k * h
        K[0] = rhs(t, x)
        for s in range(1, 6):
            K[s] = rhs(t + C[s] * h, x + h * (A[s, :s] @ K[:s]))
        x = x + h * (B @ K)
        X.append(x)
    return np.array(X)


def scipy_run(cfg, variant, rtol, atol):
    """(wall s, rhs evaluations, t, q rows) of one plain-loop variant; the loop's setup excluded."""
    loop = PlainLoop(cfg)
    h = cfg.simulator_config().max_step_size
    T = cfg.t_final
    t0 = time.perf_counter()
    if variant == "dp5 loop":
        steps = int(round(T / h))
        X = dp5_fixed(loop.rhs, loop.x0, h, steps)
        ts = np.arange(steps + 1) * h
    else:
        if variant in ("scipy fixed", "scipy fixed + logs"):
            kw = dict(first_step=h, max_step=h, rtol=1e10, atol=1e10)  # every step accepted
        else:
            kw = dict(rtol=rtol, atol=atol)
        sol = solve_ivp(loop.rhs, (0.0, T), loop.x0, method="RK45", **kw)
        if not sol.success:
            raise RuntimeError(f"{variant}: {sol.message}")
        X, ts = sol.y.T, sol.t
    if variant == "scipy fixed + logs":
        loop.logs(ts, X)
    wall = time.perf_counter() - t0
    return wall, loop.nfev, ts, X[:, loop.aq]


VARIANTS = ("scipy fixed", "scipy fixed + logs", "scipy adaptive", "dp5 loop")


def profile(cfg, top):
    import cProfile
    import pstats

    pr = cProfile.Profile()
    pr.enable()
    ours_run(cfg)
    pr.disable()
    for key in ("tottime", "cumulative"):
        print(f"\ncProfile of one ours run, top {top} by {key}:")
        pstats.Stats(pr).sort_stats(key).print_stats(top)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--t-final", type=float, default=None, help="simulated time, s (default the scenario's 6 s)")
    ap.add_argument("--rtol", type=float, default=1e-10, help="scipy adaptive: rtol")
    ap.add_argument("--atol", type=float, default=1e-12, help="scipy adaptive: atol")
    ap.add_argument("--profile", type=int, default=0, metavar="N", help="also print a cProfile of ours (top N)")
    args = ap.parse_args(argv)
    cfg = config(args.t_final)
    sc = cfg.simulator_config()
    integ = (f"{sc.integration_scheme}, {'accuracy %g' % sc.accuracy if sc.use_error_control else 'fixed'} "
             f"step {sc.max_step_size:.6g} s")
    print(f"{SCENARIO} run {RUN}: {cfg.t_final:g} s simulated; ours: {integ}; {args.repeats} repeats, alternating")
    q_ref = reference_q_end(cfg)

    def one(name):
        if name == "ours":
            return ours_run(cfg)
        return scipy_run(cfg, name, args.rtol, args.atol)

    names = ("ours", *VARIANTS)
    for name in names:  # warm-up, untimed
        one(name)
    walls = {k: [] for k in names}
    last = {}
    for _ in range(args.repeats):
        for name in names:
            res = one(name)
            walls[name].append(res[0])
            last[name] = res
    _, _, t_o, q_o = last["ours"]
    med_o = statistics.median(walls["ours"])
    labels = {"ours": f"ours (Drake {sc.integration_scheme}, fixed)", "scipy fixed": "scipy RK45 fixed step",
              "scipy fixed + logs": "scipy RK45 fixed step + ours' logs",
              "scipy adaptive": f"scipy RK45 rtol {args.rtol:g} atol {args.atol:g}", "dp5 loop": "hand-written DP5 loop"}
    print(f"{'variant':38s} {'median s':>9s} {'min':>7s} {'max':>7s} {'evals':>6s} {'us/eval':>8s} "
          f"{'ours/this':>9s} {'|dq| end':>9s} {'|dq| all':>9s} {'err vs ref':>10s}")
    for name in names:
        w = np.array(walls[name])
        med = float(np.median(w))
        _, nfev, t, q = last[name]
        same_grid = name != "ours" and len(t) == len(t_o) and np.allclose(t, t_o, rtol=0, atol=1e-12)
        d_end = f"{np.abs(q[-1] - q_o[-1]).max():9.1e}" if name != "ours" else f"{'-':>9s}"
        d_all = f"{np.abs(q - q_o).max():9.1e}" if same_grid else f"{'-':>9s}"
        print(f"{labels[name]:38s} {med:9.3f} {w.min():7.3f} {w.max():7.3f} {nfev:6d} {1e6 * med / nfev:8.1f} "
              f"{med_o / med:9.2f} {d_end} {d_all} {np.abs(q[-1] - q_ref).max():10.1e}")
    ratio = med_o / statistics.median(walls["scipy fixed + logs"])
    bare = med_o / statistics.median(walls["scipy fixed"])
    print(f"ratio ours / SciPy for the same run and results (solve_ivp RK45, same tableau and fixed step, "
          f"the same signals logged at every step): {ratio:.2f} (target <= 1)")
    print(f"ratio ours / SciPy integrating only (no logs): {bare:.2f}; Drake's RK5 evaluates 7 stages "
          "per step where solve_ivp reuses the last (6)")
    print("|dq| end: max |q_ours(T) - q(T)| (rad); |dq| all: the same over every step of the shared grid; "
          "err vs ref: max |q(T) - q_ref(T)|, q_ref ours with RK5 at accuracy 1e-13")
    if args.profile:
        profile(cfg, args.profile)


if __name__ == "__main__":
    main()
