"""Thesis-arm sweep on the MultibodyPlant: a fresh diagram per sample and run against one reused diagram.

    python benchmarks/bench_thesis_sweep_reuse.py [--samples 20] [--repeats 3] [--t-final T] [--plant multibody]

The samples are those of ``montecarlo --plant multibody`` (``--perturb plant``, seed 0, random
method: ``sweep_sampling.thesis_sample``), every run of a thesis sample (PID, PD + MPC). "old"
runs each sample's configs through ``sweep_loop.simulate_sample(cfg, reuse=False)`` (a new
diagram, its MultibodyPlant built and finalized with the sample's parameters, for every sample
and run: what the sweep did before the plant's parameters moved into its Context), "new" through
``simulate_sample(cfg)`` (one diagram per run for the process, ``sweep_loop.ReusedRobotLoop``,
each sample's Table 5-1 set and h_CM put in a fresh Context). Both in this one process, old and
new alternating per repeat (so load on a shared machine hits both alike), the reused diagrams'
cache emptied before each new pass (its builds are timed). The time is that of the samples'
simulations only: the sampling, the start's checks and the metrics are the same for both and
left out. Prints the medians, the ratio old / new and whether the two give the same logs (they
must, bit for bit: the parameters in the Context are the very values a plant built with them holds).

Measured (``--samples 20 --repeats 3``, the scenario's 6 s horizon, the 2-core machine shared with
other sessions' jobs): see docs/context-parameters.md.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np


def _configs(samples: int, plant: str, t_final):
    from ffsms_drake.scenarios.sweep_sampling import thesis_sample

    out = []
    for i in range(samples):
        task = {"id": i, "seed": 0, "perturb": "plant", "plant": plant, "t_final": t_final, "method": "random"}
        out.extend(thesis_sample(task)[1].values())
    return out


def _pass(cfgs, reuse: bool):
    from ffsms_drake.scenarios import sweep_loop

    sweep_loop._cache.clear()
    t0 = time.perf_counter()
    results = [sweep_loop.simulate_sample(c, reuse=reuse) for c in cfgs]
    return time.perf_counter() - t0, results


def _same(a, b) -> bool:
    return all(np.array_equal(getattr(x, f), getattr(y, f)) for x, y in zip(a, b)
               for f in ("t", "desired", "measured", "tau", "error"))


def main(argv=None):
    """Run the benchmark and print its medians (see the module's docstring)."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--samples", type=int, default=20)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--t-final", type=float, default=None, help="default: the scenario's (6 s)")
    ap.add_argument("--plant", default="multibody", choices=("multibody", "analytic"))
    args = ap.parse_args(argv)
    from ffsms_drake.scenarios import sweep_loop

    cfgs = _configs(args.samples, args.plant, args.t_final)
    assert all(sweep_loop.reusable(c) for c in cfgs)
    times, last = {"old": [], "new": []}, {}
    for k in range(args.repeats):
        for side in ("old", "new") if k % 2 == 0 else ("new", "old"):
            wall, last[side] = _pass(cfgs, reuse=side == "new")
            times[side].append(wall)
            print(f"repeat {k + 1}: {side} {wall:.2f} s", flush=True)
    med = {s: statistics.median(t) for s, t in times.items()}
    horizon = "the scenario's t_final" if args.t_final is None else f"t_final {args.t_final:g} s"
    print(f"thesis arm on the {args.plant} plant, {args.samples} samples x {len(cfgs) // args.samples} runs, "
          f"{horizon}, {args.repeats} repeats each:")
    for s in ("old", "new"):
        print(f"  {s}: median {med[s]:.2f} s (min {min(times[s]):.2f}, max {max(times[s]):.2f})")
    print(f"  ratio old / new: {med['old'] / med['new']:.2f}x")
    same = _same(last["old"], last["new"])
    print(f"  logs of old and new: {'identical, bit for bit' if same else 'DIFFERENT'}")
    if not same:
        raise SystemExit(1)


if __name__ == "__main__":
    main()
