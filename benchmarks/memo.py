"""What ReducedModel's memo saves: hit rate and run time with and without it, side by side.

The plant and the controller of a closed loop share one ReducedModel per parameter set
(``ffsms_drake.model.reduced_model.reduced_model``), and every output at one (q, q', h_CM)
comes from one evaluation of its core. This script runs one closed loop (default: S1,
PD + MPC, analytic plant) twice per round, with the memo as it is and with the memo's
slots cleared before every call (so every call recomputes), alternating the two, and prints
the core's calls, the evaluations it actually made, and the median wall time of each.

    python benchmarks/memo.py [--scenario s1] [--controller pd_mpc] [--plant analytic] [--repeats 5]

Results agree bit for bit with and without the memo (checked on every run): it saves
arithmetic, never changes it.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from ffsms_drake.diagrams.closed_loop import simulate
from ffsms_drake.model.reduced_model import ReducedModel
from ffsms_drake.scenarios.scenario import load_scenario


def _run(cfg, memo: bool):
    original = ReducedModel._core
    counts = {"calls": 0, "evaluations": 0}

    def counted(self, *args):
        counts["calls"] += 1
        slots = (self._last, self._prev, self._last_array)
        if not memo:
            self._last = self._prev = self._last_array = None
        c = original(self, *args)
        if all(c is not s for s in slots) or not memo:
            counts["evaluations"] += 1
        return c

    ReducedModel._core = counted
    try:
        t = time.perf_counter()
        r = simulate(cfg)
        return time.perf_counter() - t, counts, r
    finally:
        ReducedModel._core = original


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="s1")
    ap.add_argument("--controller", default="pd_mpc")
    ap.add_argument("--plant", default="analytic", choices=("analytic", "multibody"))
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    cfg = load_scenario(args.scenario).run_config(args.controller, plant=args.plant)
    times = {True: [], False: []}
    counts, results = {}, {}
    _run(cfg, True)  # warm-up: imports, the MPC design cache
    for _ in range(args.repeats):
        for memo in (True, False):
            dt, counts[memo], results[memo] = _run(cfg, memo)
            times[memo].append(dt)
    a, b = results[True], results[False]
    same = all(np.array_equal(getattr(a, k), getattr(b, k)) for k in ("error", "tau", "measured"))
    print(f"{args.scenario} {args.controller} {args.plant}: results identical with and without memo: {same}")
    for memo in (True, False):
        c = counts[memo]
        print(f"  memo {'on ' if memo else 'off'}: {c['calls']} core calls, {c['evaluations']} evaluations, "
              f"median {statistics.median(times[memo]):.3f} s (of {args.repeats})")
    ratio = statistics.median(times[True]) / statistics.median(times[False])
    print(f"  run time with memo / without: {ratio:.2f}")


if __name__ == "__main__":
    main()
