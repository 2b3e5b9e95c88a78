"""Context reuse in a sweep: a sample rebuilt (old) against the same sample in a reused diagram (new).

    python benchmarks/bench_context_reuse.py [--samples 20] [--t-final T] [--case NAME ...]

Each case is a 20-sample sweep of one scenario's runs, the samples drawn as the sweep draws them
(``sweep_sampling.thesis_sample`` / ``robot_sample``), run one after another in this process
through ``sweep_loop.simulate_sample``: ``reuse=False`` builds the diagram of every sample
(``closed_loop.simulate``, the old way for these cases), ``reuse=True`` runs it in the process's
reused diagram with the sample's parameters, start, path and threshold in the Context (the new
way; its first sample includes the one build). Old and new alternate sample by sample, so load on
a shared machine hits both alike. Prints, per case, the median and total seconds per sample of
each (wall time, and the process's CPU time, steadier under load) and their ratios, and checks that both give the same logs (bit for bit; a file robot's
joint-space law, compiled in the reused diagram, to rounding).

Cases (``--case``; default all but ``planar4_s6``, whose plans take ~10 s each):

- ``thesis_model``: the thesis arm, S1's PID and PD + MPC on the analytic plant, ``--perturb model``
  (the closed-form law's model in its controller's Context);
- ``planar4_cartesian`` / ``spatial7_cartesian``: a file robot's Cartesian PID and PD + MPC, its
  plant perturbed (the quintic's start and the threshold in the Context);
- ``s6``: the thesis arm's optimized plan (Scenario 6's PID) on the analytic plant, its plant
  perturbed: the plan per sample, the path in the planner's Context;
- ``planar4_s6``: the planar 4-joint arm's optimized plan (PID), its plant perturbed.

The plans are cleared before every sample of both ways (``loop_start._PLANS``), so each plans.

Measured at 443ea7f (the 2-core machine at a load of ~10 from other sessions: the CPU time is the
steadier figure), median seconds per sample old / new, ratio, and the total's ratio:

| case | t_final | wall | CPU | logs apart |
|---|---|---|---|---|
| thesis_model (S1 PID + PD + MPC) | 6 s | 2.497 / 2.504, 1.00x (total 1.01x) | 0.810 / 0.786, 1.03x (1.03x) | bit for bit |
| s6 (thesis arm, optimized, PID) | 6 s | 1.035 / 1.069, 0.97x (1.02x) | 0.304 / 0.305, 1.00x (1.00x) | bit for bit |
| planar4_cartesian (PID + PD + MPC) | 1 s | 1.329 / 1.261, 1.05x (1.05x) | 0.661 / 0.626, 1.06x (1.06x) | bit for bit |
| spatial7_cartesian (PID + PD + MPC) | 1 s | 1.547 / 1.477, 1.05x (1.06x) | 1.018 / 0.970, 1.05x (1.05x) | bit for bit |
| planar4_s6 (optimized, PID) | 1 s | 5.186 / 5.009, 1.04x (0.97x) | 2.565 / 2.508, 1.02x (0.97x) | 1.2e-13 |

What a reused diagram saves is its build: ~25 ms of CPU a thesis-arm sample (two runs), ~35 ms a
planar4 and ~50 ms a spatial7 Cartesian sample (two runs), against runs of 0.3 to 1 s; a planned
path's sample is its planning (~2.5 s of IPOPT on planar4_s6, ~0.1 s on the thesis arm), which
stays per sample, and the first reused sample plans the nominal robot's path as well (its total
below 1x).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

CASES = ("thesis_model", "planar4_cartesian", "spatial7_cartesian", "s6", "planar4_s6")


def _configs(case: str, index: int, t_final):
    """{run: LoopConfig} of sample ``index`` of ``case``."""
    from ffsms_drake.scenarios.robot import scenario_path
    from ffsms_drake.scenarios.sweep_sampling import robot_sample, thesis_sample

    if case == "thesis_model":
        task = {"id": index, "seed": 0, "perturb": "model", "plant": "analytic", "t_final": t_final,
                "method": "random"}
        return thesis_sample(task)[1]
    if case == "s6":
        from ffsms_drake.analysis.sampling import apply_factors, sample_factors
        from ffsms_drake.model.parameters import FFSMSParameters
        from ffsms_drake.scenarios.scenario import load_scenario
        from ffsms_drake.scenarios.sweep_sampling import put_parameters

        sc = load_scenario("s6")
        put_parameters(sc.base.robot, apply_factors(FFSMSParameters.nominal(), sample_factors(0, index)))
        return {"pid": sc.run_config("pid", plant="analytic", t_final=t_final)}
    scenario = "planar4_s6" if case == "planar4_s6" else case
    runs = ["pid"] if case == "planar4_s6" else ["pid", "pd_mpc"]
    task = {"id": index, "seed": 0, "perturb": "plant", "t_final": t_final, "method": "random",
            "scenario": str(scenario_path(scenario).resolve()), "runs": runs}
    return robot_sample(task)[1]


def _agree(a, b, exact: bool) -> float:
    """max |a - b| of the logs over their scale (0 when bit for bit); raises when ``exact`` and not."""
    worst = 0.0
    for field in ("desired", "measured", "tau", "error"):
        x, y = getattr(a, field), getattr(b, field)
        if exact and not np.array_equal(x, y):
            raise AssertionError(f"{a.config.name}: {field} differs between the rebuilt and the reused run")
        worst = max(worst, float(np.abs(x - y).max() / max(np.abs(y).max(), 1e-300)))
    return worst


def bench(case: str, samples: int, t_final):
    """(old seconds per sample, new seconds per sample, worst relative difference) of ``case``."""
    from ffsms_drake.diagrams import loop_start
    from ffsms_drake.scenarios import sweep_loop

    sweep_loop._cache.clear()
    old, new, worst = [], [], 0.0
    for i in range(samples):
        cfgs = _configs(case, i, t_final)
        results = {}
        for reuse, times in ((False, old), (True, new)):
            loop_start._PLANS.clear()
            t0, c0 = time.perf_counter(), time.process_time()
            results[reuse] = [sweep_loop.simulate_sample(c, reuse=reuse) for c in cfgs.values()]
            times.append((time.perf_counter() - t0, time.process_time() - c0))
        for c, a, b in zip(cfgs.values(), results[True], results[False]):
            assert sweep_loop.reusable(c), f"{case}: {c.name} is not reused"
            compiled = not c.is_thesis_arm and loop_start.control_space(c) == "joint"
            worst = max(worst, _agree(a, b, exact=not compiled))
    return old, new, worst


def main(argv=None) -> None:
    """Run the cases and print their medians."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--samples", type=int, default=20)
    ap.add_argument("--t-final", type=float, default=None, help="s (default each scenario's)")
    ap.add_argument("--case", nargs="+", choices=CASES, default=[c for c in CASES if c != "planar4_s6"])
    args = ap.parse_args(argv)
    for case in args.case:
        old, new, worst = bench(case, args.samples, args.t_final)
        parts = []
        for k, what in ((0, "wall"), (1, "CPU")):
            o, n = [x[k] for x in old], [x[k] for x in new]
            mo, mn = statistics.median(o), statistics.median(n)
            parts.append(f"{what}: old (rebuilt) median {mo:.3f} s/sample, total {sum(o):.2f} s; new (reused) "
                         f"median {mn:.3f} s/sample, total {sum(n):.2f} s; median ratio {mo / mn:.2f}x, "
                         f"total {sum(o) / sum(n):.2f}x")
        print(f"{case}, {args.samples} samples, t_final {args.t_final or 'the scenario'}'s: " + "; ".join(parts)
              + f"; logs apart by {worst:.1e} of their scale", flush=True)


if __name__ == "__main__":
    main()
