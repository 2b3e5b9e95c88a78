"""Micro-benchmark: a robot file's (H*, b*) through its CasADi expression graph (``casadi_tree``)
against ``FreeFloatingModel.arm_dynamics`` (MultibodyPlant), and the rates' Jacobian through the
graph against the AutoDiffXd plant (``FreeFloatingAutoDiff``), per state, medians side by side.

    python benchmarks/bench_casadi_tree.py [--robot spatial7|planar4] [--states 200] [--repeats 7] [--c]

Rows: the Python call of each (numpy in and out), and the graph's own cost inside a larger graph
(an OCP), measured as one call of the Function mapped over every state, divided by the states.
Every call sees a new state (the model's one-state cache never hits). ``--c`` adds the same two
Functions generated as C and compiled (gcc -O1, about 10 s), skipped with a note without a compiler.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import tempfile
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


def compiled(f, directory):
    """``f`` generated as C, compiled to a shared library in ``directory`` and loaded."""
    src = Path(directory) / f"{f.name()}.c"
    f.generate(str(src.name), {"with_header": False})
    shutil.move(src.name, src)
    lib = src.with_suffix(".so")
    subprocess.run(["gcc", "-O1", "-shared", "-fPIC", str(src), "-o", str(lib)], check=True)
    return ca.external(f.name(), str(lib))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--robot", default="spatial7", choices=["spatial7", "planar4"])
    ap.add_argument("--states", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--c", action="store_true", help="also time the Functions generated as C")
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

    names = ["(H*, b*)", "q'' and d q''/d(q, q')"]
    calls = [
        (per_state(lambda q, qd, _: model.arm_dynamics(q, qd), states, args.repeats),
         per_state(lambda q, qd, _: fns.dynamics(q, qd), states, args.repeats)),
        (per_state(lambda q, qd, u: ad.rates(Dual.seed(np.concatenate([q, qd])), Dual.constant(u, 2 * n)),
                   states, args.repeats),
         per_state(lambda q, qd, u: jac(np.concatenate([q, qd]), u), states, args.repeats)),
    ]
    Q, QD, U = (np.column_stack([s[i] for s in states]) for i in range(3))
    inputs = [[Q, QD], [np.vstack([Q, QD]), U]]
    in_graph = [mapped(f, a, args.repeats) for f, a in zip((fns.dynamics, jac), inputs)]
    in_c, note = [None, None], ""
    if args.c and shutil.which("gcc") is None:
        note = "generated C: skipped (no gcc on the PATH)"
    elif args.c:
        with tempfile.TemporaryDirectory() as d:
            lib = [compiled(f, d) for f in (fns.dynamics, jac)]
            in_c = [mapped(f, a, args.repeats) for f, a in zip(lib, inputs)]
            gap = np.abs(np.array(lib[1].map(Q.shape[1])(*inputs[1])[1])
                         - np.array(jac.map(Q.shape[1])(*inputs[1])[1])).max()
        note = f"generated C against the interpreted graph: largest Jacobian difference {gap:.1e}"

    print(f"{args.robot} ({mode}, n = {n}): {args.states} states, medians of {args.repeats} passes; "
          f"graph built in {build * 1e3:.0f} ms, (H*, b*) {fns.dynamics.n_instructions()} instructions")
    print("time per state, us (ratio: Drake's Python call / this)")
    print(f"{'':24s} {'Drake call':>12s} {'CasADi call':>18s} {'CasADi in a graph':>18s} {'C in a graph':>18s}")
    for name, (drake, cas), inner, c in zip(names, calls, in_graph, in_c):
        cells = [f"{t * 1e6:8.1f} ({drake / t:5.1f}x)" if t else f"{'-':>16s}" for t in (cas, inner, c)]
        print(f"{name:24s} {drake * 1e6:12.1f} " + " ".join(f"{x:>18s}" for x in cells))
    if note:
        print(note)

if __name__ == "__main__":
    main()
