"""The thesis arm's one implementation (``thesis_arm``) against the copies it replaced, in one run.

The closed forms exist because they are fast: the plants and the torque laws call them at every
integrator stage. This loads the old ``reduced_model`` and ``discrete_model`` from a git revision
(default ``96cf904``, the last with their own copies) next to today's, and times, on floats, each
operation on fresh states (the memo never hits), old and new interleaved so that the machine's
drift falls on both:

* ``ReducedModel.bias`` and ``.rates`` (the plant's derivatives), ``.measured``,
  ``.jacobian_star_and_dot`` and ``.cartesian_torque`` (the Cartesian law);
* ``DiscreteFFSMSModel.f`` (one RK4 sample) and ``.F`` (its AutoDiffXd Jacobian).

Each state differs from the one before, so the memo (two slots) never hits, except inside
``cartesian_torque``, which reuses the core of ``jacobian_star_and_dot`` in both versions. Prints
the median time per call in microseconds over ``--repeats`` pairs of short batches of
``--calls`` calls (old and new alternating; the discrete model a quarter as many pairs), the
ratio old / new (above 1: the one implementation is faster) and whether the outputs are equal
bit for bit.

    python benchmarks/bench_thesis_arm.py [--base REV] [--repeats 101] [--calls 400]
"""

from __future__ import annotations

import argparse
import importlib.util
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from ffsms_drake.model.discrete_model import DiscreteFFSMSModel
from ffsms_drake.model.parameters import FFSMSParameters
from ffsms_drake.model.reduced_model import ReducedModel

ROOT = Path(__file__).resolve().parents[1]


def _old_module(rev: str, path: str, name: str):
    """The module at ``path`` as of git revision ``rev``, imported under ``name``."""
    text = subprocess.run(["git", "-C", str(ROOT), "show", f"{rev}:{path}"], check=True,
                          capture_output=True, text=True).stdout
    spec = importlib.util.spec_from_loader(name, loader=None)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    exec(compile(text, f"{rev}:{path}", "exec"), mod.__dict__)
    return mod


def _paired_us(fo, fn, args, repeats):
    """Median time per call (old, new), microseconds: ``repeats`` pairs of batches over ``args``,
    old and new alternating (which goes first alternates too), so load from elsewhere on the
    machine falls on both alike."""
    to, tn = [], []
    for r in range(repeats):
        for f, ts in ((fo, to), (fn, tn)) if r % 2 == 0 else ((fn, tn), (fo, to)):
            t = time.perf_counter()
            for a in args:
                f(*a)
            ts.append((time.perf_counter() - t) / len(args) * 1e6)
    return statistics.median(to), statistics.median(tn)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", default="96cf904")
    ap.add_argument("--repeats", type=int, default=101)
    ap.add_argument("--calls", type=int, default=400)
    args = ap.parse_args(argv)
    old_rm = _old_module(args.base, "ffsms_drake/model/reduced_model.py", "_old_reduced_model")
    old_dm = _old_module(args.base, "ffsms_drake/model/discrete_model.py", "_old_discrete_model")
    p = FFSMSParameters.nominal()
    rng = np.random.default_rng(0)
    n = args.calls
    states = [(rng.uniform(-3, 3, 3).tolist(), rng.normal(size=3).tolist(), rng.normal(size=3).tolist(),
               float(rng.uniform(-3, 3)), float(rng.uniform(-2, 2))) for _ in range(n)]
    old, new = old_rm.ReducedModel(p), ReducedModel(p)

    def cases(m):
        return {
            "ReducedModel.bias": (lambda q, u, t, th, h: m.bias(q, u, h), states),
            "ReducedModel.rates": (lambda q, u, t, th, h: m.rates(q, u, t, h), states),
            "ReducedModel.measured": (lambda q, u, t, th, h: m.measured(th, q, u, h), states),
            "ReducedModel.jacobian_star_and_dot": (lambda q, u, t, th, h: m.jacobian_star_and_dot(q, u), states),
            "ReducedModel.cartesian_torque": (
                lambda q, u, t, th, h: m.cartesian_torque(m.jacobian_star_and_dot(q, u), q, u, th, h, t, u), states),
        }

    xs = [(np.concatenate([rng.uniform(-3, 3, 4), rng.normal(size=3)]), rng.normal(scale=10, size=3))
          for _ in range(max(n // 20, 20))]
    d_old, d_new = old_dm.DiscreteFFSMSModel(p, 0.05, substeps=2), DiscreteFFSMSModel(p, 0.05, substeps=2)
    print(f"{'operation':38s} {'old us':>9s} {'new us':>9s} {'old/new':>8s}  equal")
    rows = []
    co, cn = cases(old), cases(new)
    for name in co:
        (fo, a), (fn, _) = co[name], cn[name]
        equal = all(fo(*s) == fn(*s) for s in a[:50])  # nested tuples / lists of floats: exact
        rows.append((name, *_paired_us(fo, fn, a, args.repeats), equal))
    for name, fo, fn in (("DiscreteFFSMSModel.f", d_old.f, d_new.f), ("DiscreteFFSMSModel.F", d_old.F, d_new.F)):
        equal = all(np.array_equal(fo(*x), fn(*x)) for x in xs[:20])
        rows.append((name, *_paired_us(fo, fn, xs, max(args.repeats // 4, 3)), equal))
    for name, to, tn, equal in rows:
        print(f"{name:38s} {to:9.2f} {tn:9.2f} {to / tn:8.3f}  {'yes' if equal else 'no'}")


if __name__ == "__main__":
    main()
