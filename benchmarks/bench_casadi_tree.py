"""Micro-benchmark: a robot file's (H*, b*) through its CasADi expression graph (``casadi_tree``)
against ``FreeFloatingModel.arm_dynamics`` (MultibodyPlant), and the rates' Jacobian through the
graph against the AutoDiffXd plant (``FreeFloatingAutoDiff``), per state, medians side by side.

    python benchmarks/bench_casadi_tree.py [--robot spatial7|planar4] [--states 200] [--repeats 7]

Rows: the Python call of each (numpy in and out), and the graph's own cost inside a larger graph
(an OCP), measured as one call of the Function mapped over every state, divided by the states.
Every call sees a new state (the model's one-state cache never hits).
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import casadi as ca
import numpy as np

from ffsms_drake.model.casadi_tree import tree_functions
from ffsms_drake.model.free_floating import FreeFloatingModel
from ffsms_drake.model.free_floating_autodiff import Dual, FreeFloatingAutoDiff

ROBOTS = Path(__file__).resolve().parents[1] / "scenarios" / "robots"


def per_state(fn, states, repeats):
    """Median over ``repeats`` passes of the time per state of ``fn(q, qd, tau)`` (s)."""
    ts = []
    for _ in range(repeats + 1):  # the first pass warms up
        t = time.perf_counter()
        for s in states:
            fn(*s)
        ts.append((time.perf_counter() - t) / len(states))
    return statistics.median(ts[1:])


def mapped(f, args, repeats):
    """Median time per state of one call of ``f`` mapped over the states' columns (s)."""
    fm = f.map(args[0].shape[1])
    ts = []
    for _ in range(repeats + 1):
        t = time.perf_counter()
        fm(*args)
        ts.append((time.perf_counter() - t) / args[0].shape[1])
    return statistics.median(ts[1:])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--robot", default="spatial7", choices=["spatial7", "planar4"])
    ap.add_argument("--states", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args(argv)
    mode = "planar" if args.robot == "planar4" else "spatial"
    model = FreeFloatingModel.from_file(ROBOTS / f"{args.robot}.urdf", mode=mode)
    t = time.perf_counter()
    fns = tree_functions(model)
    build = time.perf_counter() - t
    n = model.n
    rng = np.random.default_rng(28)
    states = [(rng.uniform(-np.pi, np.pi, n), rng.normal(size=n), rng.normal(size=n))
              for _ in range(args.states)]

    # the rates q'' = H*^-1 (tau - b*) and their Jacobian in (q, q'), the NMPC's model derivative
    x, tau = ca.SX.sym("x", 2 * n), ca.SX.sym("tau", n)
    H, b = fns.dynamics(x[:n], x[n:])
    qdd = ca.solve(H, tau - b)
    jac = ca.Function("rates_jacobian", [x, tau], [qdd, ca.jacobian(qdd, x)])
    ad = FreeFloatingAutoDiff(model, with_attitude=False)

    rows = [
        ("(H*, b*), Python call",
         per_state(lambda q, qd, _: model.arm_dynamics(q, qd), states, args.repeats),
         per_state(lambda q, qd, _: fns.dynamics(q, qd), states, args.repeats)),
        ("q'' and d q''/d(q, q'), Python call",
         per_state(lambda q, qd, u: ad.rates(Dual.seed(np.concatenate([q, qd])), Dual.constant(u, 2 * n)),
                   states, args.repeats),
         per_state(lambda q, qd, u: jac(np.concatenate([q, qd]), u), states, args.repeats)),
    ]
    Q, QD, U = (np.column_stack([s[i] for s in states]) for i in range(3))
    in_graph = [mapped(fns.dynamics, [Q, QD], args.repeats), mapped(jac, [np.vstack([Q, QD]), U], args.repeats)]

    print(f"{args.robot} ({mode}, n = {n}): {args.states} states, medians of {args.repeats} passes; "
          f"graph built in {build * 1e3:.0f} ms, (H*, b*) {fns.dynamics.n_instructions()} instructions")
    print(f"{'':40s} {'Drake':>10s} {'CasADi':>10s} {'ratio':>7s} {'in a graph':>11s}")
    for (name, drake, cas), inner in zip(rows, in_graph):
        print(f"{name:40s} {drake * 1e6:8.1f} us {cas * 1e6:8.1f} us {drake / cas:6.1f}x {inner * 1e6:8.1f} us")


if __name__ == "__main__":
    main()
