"""Open-loop plant benchmark (issue: a 6 s run of each plant at accuracy 1e-9).

Prints the median wall time of N runs per plant and integrator, and the maximum
deviation of the measured signals from a reference run (RK5 at 1e-13).

    python benchmarks/bench_plants.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from _timing import median_time  # noqa: E402

from ffsms_drake.diagrams.open_loop import simulate_open_loop  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    ref = simulate_open_loop(plant_kind="multibody", accuracy=1e-13, integration_scheme="runge_kutta5")
    print(f"{'plant':10s} {'integrator':14s} {'accuracy':>8s} {'median s':>9s} {'min':>7s} {'max':>7s} {'max err':>9s}")
    for scheme in ("runge_kutta5", "runge_kutta3"):
        for kind in ("analytic", "multibody"):
            res = {}

            def run(kind=kind, scheme=scheme, res=res):
                res["r"] = simulate_open_loop(plant_kind=kind, accuracy=1e-9, integration_scheme=scheme)

            med, lo, hi = median_time(run, args.repeats)
            err = np.abs(res["r"].measured - ref.measured).max()
            print(f"{kind:10s} {scheme:14s} {1e-9:8.0e} {med:9.3f} {lo:7.3f} {hi:7.3f} {err:9.2e}")


if __name__ == "__main__":
    main()
