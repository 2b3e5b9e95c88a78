"""Whole Scenario 1 run per controller (issue 21): median wall time, side by side in one process.

Each run is ``simulate`` of S1's configuration (6 s, the MultibodyPlant unless ``--plant``):
build, integrate, logs. One warm-up run per controller (imports, the tube's disturbance set,
caches), then ``--repeats`` timed runs; the ratio is against PID measured in the same process.
For the NMPC also its per-step solve times (median, p95, max) of the last run.

    python benchmarks/bench_comparison.py [--repeats 3] [--plant analytic|multibody]
        [--runs pid pd_mpc nmpc tube_mpc] [--t-final T]
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from _timing import median_time  # noqa: E402

from ffsms_drake.diagrams.closed_loop import simulate  # noqa: E402
from ffsms_drake.scenarios.scenario import load_scenario  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--plant", default="multibody", choices=["analytic", "multibody"])
    ap.add_argument("--runs", nargs="+", default=["pid", "pd_mpc", "nmpc", "tube_mpc"])
    ap.add_argument("--t-final", type=float, default=None)
    args = ap.parse_args(argv)
    if args.repeats < 1:
        ap.error("--repeats must be >= 1")
    sc = load_scenario("s1")
    for run in args.runs:
        if run not in sc.controllers:
            ap.error(f"--runs: s1 has no run {run!r}; runs: {', '.join(sc.controllers)}")
    print(f"S1 on the {args.plant} plant, t_final {args.t_final or sc.base.t_final} s; "
          f"medians of {args.repeats} (1 warm-up)")
    ref = None
    for run in args.runs:
        cfg = sc.run_config(run, plant=args.plant, t_final=args.t_final)
        last = {}

        def once(cfg=cfg, last=last):
            last["r"] = simulate(cfg)

        med, lo, hi = median_time(once, repeats=args.repeats, warmup=1)
        ref = med if run == "pid" else ref
        ratio = "" if ref is None or run == "pid" else f"  ({med / ref:.1f}x PID)"
        print(f"  {run:18s} wall {med:7.2f} s  [min {lo:.2f}, max {hi:.2f}]{ratio}")
        st = last["r"].solve_times
        if st is not None and len(st):
            print(f"  {'':18s} NMPC solve per step: median {1e3 * np.median(st):.1f} ms, "
                  f"p95 {1e3 * np.percentile(st, 95):.1f} ms, max {1e3 * st.max():.1f} ms over {len(st)} steps; "
                  f"stats {last['r'].nmpc_stats}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
