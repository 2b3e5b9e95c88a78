"""Closed-loop benchmark: the Section 4.5 run (6 s) per controller on each plant.

Prints the median wall time of N runs (simulation only, diagram build excluded)
and the number of derivative evaluations.

    python benchmarks/bench_closed_loop.py [--repeats 5] [--scenario example|s1|s2|s3|s4|every]
    python benchmarks/bench_closed_loop.py --run-all [--repeats 3]   # 'ffsms-drake run all', end to end
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from ffsms_drake.diagrams import closed_loop as cl
from ffsms_drake.scenarios.scenario import load_scenario


def time_run(cfg):
    """(wall time, derivative evaluations) of ``simulate(cfg)``: the Simulator, the run and the
    results (logs, the torque recomputed from them); the diagram's build is excluded."""
    sims = []
    r = cl.simulate(cfg, on_simulator=sims.append)
    return r.wall_time_s, sims[0].get_integrator().get_num_derivative_evaluations()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--scenario", default="example")
    ap.add_argument("--run-all", action="store_true", help="time 'ffsms-drake run all' instead")
    args = ap.parse_args(argv)
    if args.run_all:
        return bench_run_all(args.repeats)
    names = ["example", "s1", "s2", "s3", "s4"] if args.scenario == "every" else [args.scenario]
    for name in names:
        bench_scenario(name, args.repeats)


def bench_run_all(repeats):
    """'ffsms-drake run all' end to end with --jobs 1 and --jobs 2, alternating, in fresh
    processes (a spawned pool's start-up is part of the cost); medians and their ratio."""
    import subprocess
    import sys
    import tempfile

    ts = {1: [], 2: []}
    for _ in range(repeats):
        for jobs in (1, 2):
            with tempfile.TemporaryDirectory() as d:
                t = time.perf_counter()
                subprocess.run([sys.executable, "-m", "ffsms_drake.cli", "run", "all", "--out", d + "/r",
                                "--jobs", str(jobs)], check=True, capture_output=True)
                ts[jobs].append(time.perf_counter() - t)
    for jobs, v in ts.items():
        v = np.array(v)
        print(f"ffsms-drake run all --jobs {jobs}: median {np.median(v):.1f} s (min {v.min():.1f}, "
              f"max {v.max():.1f}, {repeats} runs, figures and files included)")
    print(f"--jobs 2 / --jobs 1: {np.median(ts[2]) / np.median(ts[1]):.2f}")


def bench_scenario(name, repeats):
    sc = load_scenario(name)
    print(f"scenario {sc.name}: {sc.base.t_final} s simulated; integrator per run (see auto_simulator)")
    print(f"{'plant':10s} {'controller':22s} {'median s':>9s} {'min':>7s} {'max':>7s} {'derivs':>7s}  integrator")
    levels = sc.noise_levels or [None]
    for plant in ("analytic", "multibody"):
        for run in sc.controllers:
            for var in levels:
                cfg = sc.run_config(run, plant=plant, noise_variance=var)
                label = run if var is None else f"{run}@{var:g}"
                res = [time_run(cfg) for _ in range(repeats)]
                sc_ = cfg.simulator_config()
                integ = (f"{sc_.integration_scheme}, {'accuracy %g' % sc_.accuracy if sc_.use_error_control else 'fixed'}"
                         f" step <= {sc_.max_step_size:.4g} s")
                ts = np.array([r[0] for r in res])
                print(f"{plant:10s} {label:22s} {np.median(ts):9.3f} {ts.min():7.3f} {ts.max():7.3f} {res[0][1]:7d}"
                      f"  {integ}")


if __name__ == "__main__":
    main()
