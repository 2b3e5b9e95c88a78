"""The race: our Drake diagrams against a plain SciPy ``solve_ivp`` script of the same closed loop.

The SciPy side uses the same model functions as our systems (``ReducedModel.rates`` and
``measured``, or the MultibodyPlant's own derivatives and kinematics), the same control law
(``control_laws.model_based_torque``, which our torque-law systems call), the desired trajectory by Horner's rule, and the same sampled MPC (the very
``LaguerreMPCController``, updated by hand at every sample, with ``solve_ivp`` restarted on each
sample interval). Runs alternate, ours then SciPy, and the script prints medians, the ratio
ours / SciPy, the number of derivative evaluations, and the accuracy of each against a
reference run (ours, RK5 at accuracy 1e-13): the largest deviation of the tracked coordinates
on a common 1/64 s grid. Continuous loops are read on that grid from each integrator's dense
output (solve_ivp's ``t_eval``, Drake's ``StartDenseIntegration``), so neither is forced to
stop at the grid points; sampled loops step on the 1/1024 s samples anyway.

    python benchmarks/race.py [--repeats 5] [--cases example:pid,s1:pd_mpc,...] [--plants analytic,multibody]
    python benchmarks/race.py --work-precision [--cases example:pid]
"""

from __future__ import annotations

import argparse
import copy
import statistics
import time

import numpy as np
from pydrake.systems.analysis import SimulatorConfig
from scipy.integrate import solve_ivp

from ffsms_drake.control.control_laws import model_based_torque
from ffsms_drake.diagrams import closed_loop as cl
from ffsms_drake.model.reduced_model import ReducedModel
from ffsms_drake.model.signals import tracked_slices
from ffsms_drake.scenarios.scenario import load_scenario
from ffsms_drake.systems.multibody_plant import MultibodyFFSMSPlant

GRID = 1.0 / 64.0
CASES = ("example:pid", "example:pd_mpc", "s1:pid", "s1:pd_mpc", "s1:pd_mpc_constrained")


def _config(case, plant):
    name, run = case.split(":")
    cfg = load_scenario(name).run_config(run, plant=plant)
    return cfg


class _Plant:
    """The plant as plain functions of a state vector, for the SciPy script."""

    def __init__(self, kind, params):
        self.kind = kind
        if kind == "multibody":
            self.sys = MultibodyFFSMSPlant(params)
            self.mbp = self.sys.plant
            self.ctx = self.mbp.CreateDefaultContext()
            self.port = self.mbp.get_actuation_input_port()
            self.n = self.mbp.num_multibody_states()
            # the diagram's own measured output, evaluated on a context of its own
            self.dctx = self.sys.CreateDefaultContext()
            self.dpc = self.sys.plant_context(self.dctx)
            self.measured_port = self.sys.GetOutputPort("measured")
        else:
            self.n = 7  # theta0, q, q'
            self.model = ReducedModel(params)

    def initial(self, q0, qd0, th0):
        if self.kind == "multibody":
            dctx = self.sys.CreateDefaultContext()
            self.sys.set_initial_state(dctx, q0, qd0, th0)
            return self.sys.plant_context(dctx).get_continuous_state_vector().CopyToVector()
        return np.concatenate([[th0], q0, qd0])

    def measured(self, x):
        """The 14 measured signals (a list) from the state ``x`` (an array)."""
        if self.kind == "analytic":
            xl = x.tolist()
            return self.model.measured(xl[0], xl[1:4], xl[4:7])
        self.mbp.SetPositionsAndVelocities(self.dpc, x)
        return self.measured_port.Eval(self.dctx).tolist()

    def rates(self, x, tau):
        """dx/dt (an array) under the joint torques ``tau`` (a list)."""
        if self.kind == "analytic":
            xl = x.tolist()
            th0d, a1, a2, a3 = self.model.rates(xl[1:4], xl[4:7], tau)
            return np.array([th0d, *xl[4:7], a1, a2, a3])
        self.mbp.SetPositionsAndVelocities(self.ctx, x)
        self.port.FixValue(self.ctx, tau)
        return self.mbp.EvalTimeDerivatives(self.ctx).CopyToVector()


def _desired(traj):
    """t -> [p, v, a] (9 floats) of the quintic planner by Horner's rule, moving on after t_f."""
    c = traj.coefficients.T.tolist()  # per axis, lowest order first
    t_f = traj.t_f

    def at(t):
        out = [0.0] * 9
        tt = min(max(t, 0.0), t_f)
        for i, (c0, c1, c2, c3, c4, c5) in enumerate(c):
            p = c0 + tt * (c1 + tt * (c2 + tt * (c3 + tt * (c4 + tt * c5))))
            v = c1 + tt * (2 * c2 + tt * (3 * c3 + tt * (4 * c4 + tt * 5 * c5)))
            a = 2 * c2 + tt * (6 * c3 + tt * (12 * c4 + tt * 20 * c5))
            if t > t_f:
                p, a = p + v * (t - t_f), 0.0
            out[i], out[3 + i], out[6 + i] = p, v, a
        return out

    return at


def scipy_run(cfg, rtol=1e-10, atol=1e-12):
    """The closed loop of ``cfg`` integrated by solve_ivp; returns (t_grid, tracked, nfev, wall)."""
    t0 = time.perf_counter()
    plant_p, model_p = cfg.plant_parameters(), cfg.model_parameters()
    traj, gains = cl.trajectory_of(cfg), cl.cfg.gains()
    desired = _desired(traj)
    plant = _Plant(cfg.plant, plant_p)
    model = ReducedModel(model_p)
    space = cfg.trajectory.space
    d1, d2, d3 = (float(v) for v in cfg.disturbance)
    integral = gains.has_integral
    mpc_on = cfg.controller.kind == "pd_mpc"
    q0, qd0, th0 = cl.initial_configuration(cfg, plant_p)
    x0 = plant.initial(q0, qd0, th0)
    if integral:
        x0 = np.concatenate([x0, np.zeros(3)])
    n = plant.n
    u_mpc = [0.0, 0.0, 0.0]
    nfev = 0

    pos, vel = tracked_slices(space)

    def tracked(y):
        return y[pos], y[vel]

    def rhs(t, x):
        nonlocal nfev
        nfev += 1
        y = plant.measured(x[:n])
        dd = desired(t)
        xx, xd = tracked(y)
        z = x[n:].tolist() if integral else None
        t1, t2, t3 = model_based_torque(model, gains, space, dd, y, z, u_mpc if mpc_on else None)
        dx = plant.rates(x[:n], [t1 + d1, t2 + d2, t3 + d3])
        return np.concatenate([dx, [dd[0] - xx[0], dd[1] - xx[1], dd[2] - xx[2]]]) if integral else dx

    T = cfg.t_final
    grid = np.arange(0.0, T + 1e-12, GRID)
    if cfg.controller.kind != "pd_mpc":
        sol = solve_ivp(rhs, (0.0, T), x0, method="RK45", rtol=rtol, atol=atol, t_eval=grid)
        Y = sol.y.T
    else:
        m = cfg.controller.mpc
        from ffsms_drake.systems.laguerre_mpc import LaguerreMPCController

        mpc = LaguerreMPCController(cl.mpc_designs(gains, m), dt=m.dt, schedule=cl.schedule_of(cfg), solver=m.solver)
        mctx = mpc.CreateDefaultContext()
        x = x0.copy()
        ks = int(round(T / m.dt))
        per_grid = int(round(GRID / m.dt))
        Y = [x.copy()]
        for k in range(ks):
            tk = k * m.dt
            y = plant.measured(x[:n])
            dd = desired(tk)
            xx, xd = tracked(y)
            mctx.SetTime(tk)
            mpc.GetInputPort("x_m").FixValue(mctx, np.array(
                [dd[0] - xx[0], dd[1] - xx[1], dd[2] - xx[2], dd[3] - xd[0], dd[4] - xd[1], dd[5] - xd[2]]))
            mctx.SetDiscreteState(mpc.EvalUniquePeriodicDiscreteUpdate(mctx))
            u_mpc = mpc.GetOutputPort("u").Eval(mctx).tolist()
            sol = solve_ivp(rhs, (tk, tk + m.dt), x, method="RK45", rtol=rtol, atol=atol)
            x = sol.y[:, -1]
            if (k + 1) % per_grid == 0:
                Y.append(x.copy())
        Y = np.array(Y)
    out = np.array([tracked(plant.measured(x[:n]))[0] for x in Y])
    return grid, out, nfev, time.perf_counter() - t0


def ours_run(cfg, simulator=None, exact_grid=False):
    """Our diagram on the same grid; returns (t_grid, tracked, derivative evaluations, wall).

    Sampled loops log every (1/1024 s) step, which includes the grid. Continuous loops log
    every step as usual and are read on the grid from the integrator's dense output, unless
    ``exact_grid`` (the reference run), which stops the integrator at every grid point instead.
    """
    cfg = copy.deepcopy(cfg)
    if simulator is not None:
        cfg.simulator = simulator
    sampled = cfg.controller.kind == "pd_mpc"
    dense_output = not (sampled or exact_grid)
    if exact_grid and not sampled:
        cfg.publish_period = GRID
    box = {}

    def hook(sim):
        box["sim"] = sim
        if dense_output:
            integ = sim.get_mutable_integrator()
            integ.Initialize()
            integ.StartDenseIntegration()

    r = cl.simulate(cfg, on_simulator=hook)
    sim = box["sim"]
    nfev = sim.get_integrator().get_num_derivative_evaluations()
    grid = np.arange(0.0, cfg.t_final + 1e-12, GRID)
    if not dense_output:
        idx = np.searchsorted(r.t, grid - 1e-12)
        return grid, r.tracked[idx], nfev, r.wall_time_s
    dense = sim.get_mutable_integrator().StopDenseIntegration()
    diagram = sim.get_system()
    ctx = diagram.CreateDefaultContext()
    plant = diagram.GetSubsystemByName("plant")
    port = plant.GetOutputPort("measured")
    cols = tracked_slices(cfg.trajectory.space)[0]
    out = []
    for t in grid:
        ctx.SetTime(t)
        ctx.SetContinuousState(dense.value(min(t, dense.end_time())).ravel())
        out.append(port.Eval(plant.GetMyContextFromRoot(ctx))[cols])
    return grid, np.array(out), nfev, r.wall_time_s


def reference(cfg):
    sampled = cfg.controller.kind == "pd_mpc"
    sim = SimulatorConfig(integration_scheme="runge_kutta5", accuracy=1e-13, use_error_control=True,
                          max_step_size=cfg.controller.mpc.dt if sampled else GRID)
    return ours_run(cfg, sim, exact_grid=True)[1]


def race(cases, plants, repeats):
    print(f"{'case':26s} {'plant':10s} {'ours s':>8s} {'scipy s':>8s} {'ratio':>6s} {'ours nfev':>9s} "
          f"{'scipy nfev':>10s} {'ours err':>9s} {'scipy err':>9s}")
    for case in cases:
        for plant in plants:
            cfg = _config(case, plant)
            ref = reference(cfg)
            to, ts, eo, es = [], [], None, None
            for _ in range(repeats):
                _, yo, no, wo = ours_run(cfg)
                _, ys, ns, ws = scipy_run(cfg)
                to.append(wo)
                ts.append(ws)
                eo, es = np.abs(yo - ref).max(), np.abs(ys - ref).max()
            mo, ms = statistics.median(to), statistics.median(ts)
            print(f"{case:26s} {plant:10s} {mo:8.3f} {ms:8.3f} {mo / ms:6.2f} {no:9d} {ns:10d} {eo:9.1e} {es:9.1e}",
                  flush=True)


def work_precision(cases, plants):
    print(f"{'case':26s} {'plant':10s} {'method':34s} {'wall s':>7s} {'nfev':>7s} {'max err':>9s}")
    for case in cases:
        for plant in plants:
            cfg = _config(case, plant)
            ref = reference(cfg)
            sampled = cfg.controller.kind == "pd_mpc"
            ours = ([("RK2 fixed 1/1024", SimulatorConfig(integration_scheme="runge_kutta2", max_step_size=1 / 1024,
                                                          use_error_control=False)),
                     ("RK3 fixed 1/1024 (default)", None)]
                    + [(f"RK5 accuracy {a:g}", SimulatorConfig(integration_scheme="runge_kutta5", accuracy=a,
                                                               max_step_size=1 / 1024)) for a in (1e-8, 1e-10)]
                    if sampled else
                    [(f"RK5 fixed 1/{k}" + (" (default)" if k == 128 else ""),
                      SimulatorConfig(integration_scheme="runge_kutta5", max_step_size=1.0 / k,
                                      use_error_control=False)) for k in (64, 128, 256, 512)]
                    + [(f"RK5 accuracy {a:g}", SimulatorConfig(integration_scheme="runge_kutta5", accuracy=a,
                                                               max_step_size=GRID)) for a in (1e-8, 1e-10, 1e-12)])
            for label, sim in ours:
                _, y, n, w = ours_run(cfg, sim)
                print(f"{case:26s} {plant:10s} {'ours ' + label:34s} {w:7.3f} {n:7d} {np.abs(y - ref).max():9.1e}",
                      flush=True)
            for rtol in (1e-6, 1e-8, 1e-10, 1e-12):
                _, y, n, w = scipy_run(cfg, rtol=rtol, atol=rtol * 1e-2)
                print(f"{case:26s} {plant:10s} {f'scipy RK45 rtol {rtol:g}':34s} {w:7.3f} {n:7d} "
                      f"{np.abs(y - ref).max():9.1e}", flush=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--cases", default=",".join(CASES))
    ap.add_argument("--plants", default="analytic,multibody")
    ap.add_argument("--work-precision", action="store_true")
    args = ap.parse_args(argv)
    cases, plants = args.cases.split(","), args.plants.split(",")
    if args.work_precision:
        work_precision(cases, plants)
    else:
        race(cases, plants, args.repeats)


if __name__ == "__main__":
    main()
