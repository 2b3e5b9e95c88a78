"""NMPC solve time per step on the robots from files against the thesis arm (issue #27, item 1).

Each row is one ``simulate`` of a closed loop with ``controller.kind: nmpc`` at the default
settings (IPOPT; horizon 1/16 s in 4 intervals, sampled at 1/64 s), a perfect model and no
disturbance, over ``--t-final`` s on the MultibodyPlant: the thesis arm on Scenario 1's Cartesian
path (its closed forms in the OCP), the shipped planar 4-joint and spatial 7-joint scenarios'
paths (their FreeFloatingModel's AutoDiffXd plant in the OCP). Printed: the median and p95 wall
time of a solve (ms), the dynamics-gradient evaluations per solve, failures and fallbacks, and the
final tracked position error (rad, or m and rad).

    python benchmarks/bench_nmpc_robots.py [--t-final 0.5]
"""

from __future__ import annotations

import argparse

import numpy as np

from ffsms_drake.diagrams.closed_loop import simulate
from ffsms_drake.scenarios.scenario import load_scenario

RUNS = (  # (label, scenario, run)
    ("thesis arm, Cartesian (3 joints)", "s1", "pid"),
    ("planar4, joint", "planar4_joint", "pid"),
    ("planar4, Cartesian", "planar4_cartesian", "pid"),
    ("spatial7, joint", "spatial7_joint", "pid"),
    ("spatial7, Cartesian (SO(3))", "spatial7_cartesian", "pid"),
)


def run(scenario: str, run_name: str, t_final: float) -> dict:
    """One NMPC run of ``scenario``'s ``run_name`` with the controller switched to nmpc, no disturbance."""
    cfg = load_scenario(scenario).run_config(run_name, t_final=t_final, plant="multibody")
    cfg.controller.kind = "nmpc"
    cfg.disturbance = []
    r = simulate(cfg)
    st = np.asarray(r.solve_times, float)
    m = r.error.shape[1] // 2
    return dict(median=float(np.median(st)), p95=float(np.percentile(st, 95)), stats=r.nmpc_stats,
                final=float(np.abs(r.error[-1, :m]).max()), wall=r.wall_time_s)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-final", type=float, default=0.5)
    args = ap.parse_args()
    print(f"NMPC per-step solve time, {args.t_final:g} s runs (MultibodyPlant, perfect model, no disturbance)")
    print(f"{'robot, space':34s} {'median ms':>9s} {'p95 ms':>7s} {'evals':>6s} {'solves':>6s} {'fail':>5s} "
          f"{'fallb':>5s} {'final |e|':>10s} {'run s':>6s}")
    for label, scenario, name in RUNS:
        r = run(scenario, name, args.t_final)
        s = r["stats"]
        print(f"{label:34s} {r['median'] * 1e3:9.2f} {r['p95'] * 1e3:7.2f} "
              f"{s['total_iterations'] / max(s['solves'], 1):6.1f} {s['solves']:6d} {s['failures']:5d} "
              f"{s['fallbacks']:5d} {r['final']:10.2e} {r['wall']:6.2f}")


if __name__ == "__main__":
    main()
