"""Replays and snapshots of a scenario run: ``animation.html`` and top-view PNGs (Figure 5-3)."""

from __future__ import annotations

import json

import numpy as np

from ffsms_drake.diagrams.replay import replay_html
from ffsms_drake.model.signals import THETA0, THETA_E, X_E, Y_E, Q
from ffsms_drake.scenarios import figures

SNAPSHOT_TIMES = (0.0, 3.0, 6.0)


def snapshot_figure(params, t, measured, time, title):
    """Top view of the FFSMS at ``time`` (nearest log sample) with the end-effector path so far."""
    import matplotlib.pyplot as plt

    i = int(np.argmin(np.abs(t - time)))
    y = measured[i]
    pts = figures.body_points(params, y[Q], y[THETA0])
    fig, ax = plt.subplots(figsize=(5, 5))
    figures.draw_workspace(ax, params)
    ax.plot(pts[:2, 0], pts[:2, 1], "-", color=(0.85, 0.65, 0.0), lw=8, solid_capstyle="butt", label="base")
    ax.plot(pts[1:, 0], pts[1:, 1], "o-", color=(0.15, 0.15, 0.35), lw=2.5, ms=5, label="arm")
    ax.plot(measured[: i + 1, X_E], measured[: i + 1, Y_E], "-", color="tab:blue", lw=1, label="end-effector path")
    ax.plot(y[X_E], y[Y_E], "o", color="tab:red", ms=6, label="end-effector")
    ax.set_aspect("equal")
    ax.set_xlim(-5.5, 5.5)
    ax.set_ylim(-5.5, 5.5)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"{title}, t = {t[i]:.2f} s")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower left")
    return fig, {"t": float(t[i]), "x_E": float(y[X_E]), "y_E": float(y[Y_E]), "theta_E": float(y[THETA_E]),
                 "q": [float(v) for v in y[Q]], "theta0": float(y[THETA0])}


def write_animation(out, scenario, result, run_name: str, *, mode_2d: bool = False) -> list:
    """Write ``animation.html``, ``snapshot_t*.png`` and ``snapshots.json`` for one run.

    Returns the file names written. The snapshots are drawn from the same logged
    samples whose end-effector pose ``snapshots.json`` records.
    """
    params = scenario.base.plant_parameters()
    target = None
    if getattr(scenario, "target", None) is not None:
        target = (scenario.target.position, scenario.target.velocity)
    html = replay_html(params, result.t, result.measured, target=target,
                       captured_object=scenario.base.robot.arm().captured_object is not None, mode_2d=mode_2d)
    (out / "animation.html").write_text(html)
    names, snaps = ["animation.html"], []
    for ts in SNAPSHOT_TIMES:
        if ts > result.t[-1] + 1e-9:
            continue
        fig, info = snapshot_figure(params, result.t, result.measured, ts, f"{scenario.name}, {run_name}")
        name = f"snapshot_t{ts:g}.png"
        figures.save(fig, out / name)
        info["file"] = name
        snaps.append(info)
        names.append(name)
    (out / "snapshots.json").write_text(json.dumps({"run": run_name, "snapshots": snaps}, indent=2) + "\n")
    return names + ["snapshots.json"]
