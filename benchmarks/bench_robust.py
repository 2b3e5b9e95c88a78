"""Robust control benchmark (issue #32): the NMPCs' and the min-max MPC's compute time per step.

The median (and p95) wall time per controller step on S1's first second (the thesis arm, exact
model): per NMPC solve (nominal on the casadi backend, multi-stage with 3 and 5 scenarios, IPOPT and
the real-time iteration) from the runs' recorded solve times, and per min-max LP (three axes per
sample) by timing ``MinMaxMPC.step`` along the run's own errors.

S2's sweep with every controller, which this benchmark once ran on its own, is the command line's
now: ``ffsms-drake robust-comparison --out DIR --workers 2`` (the thesis sweep with ``--runs``,
resumable; ``scenarios/robust_comparison.py``, docs/robust-control.md).

    python benchmarks/bench_robust.py
"""

from __future__ import annotations

import time

import numpy as np


def timing() -> None:
    """Per-step compute times of the NMPCs (their solves) and the min-max MPC (its LPs) on S1's first second."""
    from ffsms_drake.diagrams.closed_loop import simulate
    from ffsms_drake.mpc.minmax_mpc import MinMaxMPC
    from ffsms_drake.scenarios.scenario import load_scenario

    s1 = load_scenario("s1")
    cases = [("nmpc casadi ipopt", "nmpc", {"backend": "casadi"}, {}),
             ("nmpc casadi sqp_rti", "nmpc", {"backend": "casadi", "solver": "sqp_rti"}, {}),
             ("multistage 3 scen. ipopt", "multistage_nmpc", {}, {"vertices": "extremes"}),
             ("multistage 5 scen. ipopt", "multistage_nmpc", {}, {}),
             ("multistage 5 scen. sqp_rti", "multistage_nmpc", {"solver": "sqp_rti"}, {})]
    print("per NMPC solve on S1's first second (exact model, its disturbance), median / p95 ms:")
    for label, kind, nm, ms in cases:
        cfg = s1.run_config("nmpc", plant="analytic", t_final=1.0)
        cfg.controller.kind = kind
        for k, v in nm.items():
            setattr(cfg.controller.nmpc, k, v)
        for k, v in ms.items():
            setattr(cfg.controller.multistage, k, v)
        r = simulate(cfg)
        st = np.asarray(r.solve_times, float)
        print(f"  {label:28s} {1e3 * np.median(st):7.2f} / {1e3 * np.percentile(st, 95):7.2f} ms  "
              f"({st.size} solves, failures {r.nmpc_stats['failures']}, max |e| "
              f"{np.abs(r.error[:, :3]).max():.2e})", flush=True)
    cfg = load_scenario("s2").run_config("minmax_mpc", plant="analytic", t_final=1.0)
    r = simulate(cfg)
    from ffsms_drake.diagrams.controller_parts import axis_gains

    mm = cfg.controller.minmax
    mpcs = [MinMaxMPC(kp, kd, cfg.controller.mpc.dt, gammas=mm.gamma_range, horizon=mm.horizon,
                      control_horizon=mm.control_horizon, r=mm.r) for kp, kd in axis_gains(cfg.gains(), 3)]
    e, prev, ts = r.error, r.error[0], []
    for k in range(1, len(e), max(1, len(e) // 256)):
        t0 = time.perf_counter()
        for j, mpc in enumerate(mpcs):
            mpc.step([e[k, j] - prev[j], e[k, 3 + j] - prev[3 + j], e[k, j]])
        ts.append(time.perf_counter() - t0)
        prev = e[k]
    print(f"  min-max MPC, 3 axes' LPs per sample (Np {mm.horizon}, Nc {mm.control_horizon}, 2 vertices): "
          f"{1e3 * np.median(ts):.3f} / {1e3 * np.percentile(ts, 95):.3f} ms over {len(ts)} samples of S2's run")


def main() -> None:
    """Print the timing table."""
    timing()


if __name__ == "__main__":
    main()
