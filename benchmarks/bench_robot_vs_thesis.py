"""PD + MPC on the spatial 7-joint robot against the thesis arm's, side by side (issue #27).

    python benchmarks/bench_robot_vs_thesis.py [--repeats 3] [--t-final 6]

Cases, each one ``simulate`` of a shipped scenario's ``pd_mpc`` run on its MultibodyPlant (the
diagram's build included, as a user's run has it): the thesis arm's Scenario 1 (3 joints,
Cartesian, closed-form law), ``spatial7_cartesian`` (7 joints, 6 axes, the general law on the
robot's FreeFloatingModel) and ``spatial7_joint``. The cases alternate within each repeat (one
warm-up run each first), so the machine's load falls on all alike; prints the medians, the ratio
of each robot case to the thesis arm's, and the wall time per simulated second.
"""

from __future__ import annotations

import argparse
import statistics
import time

CASES = (("thesis arm, s1", "s1"), ("spatial7_cartesian", "spatial7_cartesian"), ("spatial7_joint", "spatial7_joint"))


def _config(scenario: str, t_final):
    from ffsms_drake.scenarios.robot import load_robot_scenario
    from ffsms_drake.scenarios.scenario import load_scenario

    if scenario == "s1":
        return load_scenario("s1").run_config("pd_mpc", plant="multibody", t_final=t_final)
    return load_robot_scenario(scenario).run_config("pd_mpc", t_final=t_final)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--t-final", type=float, default=None, help="default: each scenario's (6 s)")
    args = ap.parse_args(argv)
    from ffsms_drake.diagrams.closed_loop import simulate

    configs = {label: _config(name, args.t_final) for label, name in CASES}
    times = {label: [] for label in configs}
    horizon = {}
    for label, cfg in configs.items():  # warm-up: imports, caches, the path checks' models
        horizon[label] = float(simulate(cfg).t[-1])
    for k in range(args.repeats):
        order = list(configs) if k % 2 == 0 else list(reversed(configs))
        for label in order:
            t0 = time.perf_counter()
            simulate(configs[label])
            times[label].append(time.perf_counter() - t0)
    base = statistics.median(times[CASES[0][0]])
    print(f"PD + MPC, MultibodyPlant, medians of {args.repeats} alternated runs:")
    for label, ts in times.items():
        med = statistics.median(ts)
        print(f"  {label:20s} {med:7.3f} s  ({med / horizon[label]:.3f} s per simulated s)  "
              f"ratio to the thesis arm {med / base:.2f}")


if __name__ == "__main__":
    main()
