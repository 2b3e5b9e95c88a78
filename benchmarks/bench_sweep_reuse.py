"""A sweep's samples through a fresh diagram per sample and run against one reused diagram.

    python benchmarks/bench_sweep_reuse.py [--samples 20] [--repeats 3] [--t-final T] [--plant multibody]
        [--scenario planar4_joint --perturb model]

The samples are those of ``montecarlo --plant multibody`` (``--perturb plant``, seed 0, random
method: ``sweep_sampling.thesis_sample``), every run of a thesis sample (PID, PD + MPC). "old"
runs each sample's configs through ``sweep_loop.simulate_sample(cfg, reuse=False)`` (a new
diagram, its MultibodyPlant built and finalized with the sample's parameters, for every sample
and run: what the sweep did before the plant's parameters moved into its Context), "new" through
``simulate_sample(cfg)`` (one diagram per run for the process, ``sweep_loop.ReusedRobotLoop``,
each sample's Table 5-1 set and h_CM put in a fresh Context). Both in this one process, old and
new alternating per repeat (so load on a shared machine hits both alike), the reused diagrams'
cache emptied before each new pass (its builds are timed); wall time and the process's CPU time
(less sensitive to other jobs on a shared machine) are both reported. The time is that of the samples'
simulations only: the sampling, the start's checks and the metrics are the same for both and
left out. Prints the medians, the ratio old / new and whether the two give the same logs (they
must, bit for bit: the parameters in the Context are the very values a plant built with them holds).

With ``--scenario`` (a robot scenario, ``scenarios/<name>.yaml``) the samples are that robot's
(``sweep_sampling.robot_sample``, every run of the scenario, ``--perturb plant`` or ``model``): "old"
is then the sample alone (``simulate``: the law on the MultibodyPlant), "new" the reused diagram (its
law's torque compiled, with the model's factors as inputs for ``--perturb model``), equal to
rounding, not bit for bit: the largest difference of the logged signals relative to their scale is
printed.

Measured: see docs/sweeps.md.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np


def _configs(samples: int, plant: str, t_final, scenario=None, perturb="plant"):
    from ffsms_drake.scenarios.sweep_sampling import robot_sample, thesis_sample

    out = []
    for i in range(samples):
        task = {"id": i, "seed": 0, "perturb": perturb, "plant": plant, "t_final": t_final, "method": "random"}
        if scenario is None:
            out.extend(thesis_sample(task)[1].values())
            continue
        from ffsms_drake.scenarios.robot import scenario_path
        from ffsms_drake.scenarios.sweep_sampling import robot_scenario

        path = str(scenario_path(scenario).resolve())
        sc, _ = robot_scenario(path)
        out.extend(robot_sample({**task, "scenario": path, "runs": list(sc.controllers)})[1].values())
    return out


def _pass(cfgs, reuse: bool):
    from ffsms_drake.scenarios import sweep_loop

    sweep_loop._cache.clear()
    t0, c0 = time.perf_counter(), time.process_time()
    results = [sweep_loop.simulate_sample(c, reuse=reuse) for c in cfgs]
    return (time.perf_counter() - t0, time.process_time() - c0), results


def _difference(a, b) -> float:
    """The largest |new - old| of the logged signals, relative to each run's scale, its largest |measured
    signal| or |torque| as ``tests/scenarios/test_sweep_loop.py`` takes it (0: bit for bit); inf if
    the time grids differ."""
    worst = 0.0
    for x, y in zip(a, b):
        if not np.array_equal(x.t, y.t):
            return float("inf")
        scale = max(np.abs(x.measured).max(), np.abs(x.tau).max())
        for f in ("desired", "measured", "tau", "error"):
            u, v = getattr(x, f), getattr(y, f)
            if not np.array_equal(u, v):
                worst = max(worst, np.abs(u - v).max() / scale)
    return worst


def main(argv=None):
    """Run the benchmark and print its medians (see the module's docstring)."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--samples", type=int, default=20)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--t-final", type=float, default=None, help="default: the scenario's (6 s)")
    ap.add_argument("--plant", default="multibody", choices=("multibody", "analytic"))
    ap.add_argument("--scenario", default=None, help="a robot scenario (default: the thesis arm)")
    ap.add_argument("--perturb", default="plant", choices=("plant", "model"))
    args = ap.parse_args(argv)
    from ffsms_drake.scenarios import sweep_loop

    cfgs = _configs(args.samples, args.plant, args.t_final, args.scenario, args.perturb)
    assert all(sweep_loop.reusable(c) for c in cfgs)
    times, cpu, last = {"old": [], "new": []}, {"old": [], "new": []}, {}
    for k in range(args.repeats):
        for side in ("old", "new") if k % 2 == 0 else ("new", "old"):
            (wall, proc), last[side] = _pass(cfgs, reuse=side == "new")
            times[side].append(wall)
            cpu[side].append(proc)
            print(f"repeat {k + 1}: {side} {wall:.2f} s ({proc:.2f} s of CPU)", flush=True)
    med = {s: statistics.median(t) for s, t in times.items()}
    med_cpu = {s: statistics.median(t) for s, t in cpu.items()}
    horizon = "the scenario's t_final" if args.t_final is None else f"t_final {args.t_final:g} s"
    robot = "the thesis arm" if args.scenario is None else args.scenario
    print(f"{robot} on the {args.plant} plant, --perturb {args.perturb}, {args.samples} samples x "
          f"{len(cfgs) // args.samples} runs, {horizon}, {args.repeats} repeats each:")
    for s in ("old", "new"):
        print(f"  {s}: median {med[s]:.2f} s (min {min(times[s]):.2f}, max {max(times[s]):.2f}), "
              f"CPU median {med_cpu[s]:.2f} s")
    print(f"  ratio old / new: {med['old'] / med['new']:.2f}x (CPU {med_cpu['old'] / med_cpu['new']:.2f}x)")
    worst = _difference(last["old"], last["new"])
    print("  logs of old and new: " + ("identical, bit for bit" if worst == 0.0 else
                                        f"largest difference {worst:.1e} of the signals' scale"))
    # the thesis arm's must be bit for bit; a robot's compiled law agrees to rounding
    if worst != 0.0 and (args.scenario is None or not worst <= 1e-10):
        raise SystemExit(1)


if __name__ == "__main__":
    main()
