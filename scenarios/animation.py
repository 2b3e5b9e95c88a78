"""Replays and snapshots of a scenario run, for every robot: ``animation.html`` and top-view PNGs
(Figure 5-3). The thesis's arm is drawn from its 14 signals with its PIW / PDW behind it; a robot
from a model file from its own links (each joint's parent and child body origins joined).
"""

from __future__ import annotations

import json

import numpy as np
from pydrake.multibody.tree import JointIndex

from ffsms_drake.diagrams.replay import plant_positions, replay_html, robot_replay_html
from ffsms_drake.model.signals import THETA0, THETA_E, X_E, Y_E, Q
from ffsms_drake.scenarios import figures
from ffsms_drake.systems.free_floating_plant import FreeFloatingPlant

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


_AXES = "xyz"


def _robot_snapshot(robot, x, ee_path, title, planar: bool):
    """A view of a file robot at plant positions ``x``: every joint's parent and child body origins
    joined, and the end-effector path so far (ee_path (k, 3), m). Planar: from above (x, y);
    spatial: along the world axis that hides the least (the plane where the links and the path
    spread most), on a square window."""
    import matplotlib.pyplot as plt

    plant = robot.plant
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, x)
    segments = []
    for i in range(plant.num_joints()):
        j = plant.get_joint(JointIndex(i))
        if j.parent_body().index() == plant.world_body().index():
            continue
        segments.append((plant.EvalBodyPoseInWorld(ctx, j.parent_body()).translation(),
                         plant.EvalBodyPoseInWorld(ctx, j.child_body()).translation()))
    base = plant.EvalBodyPoseInWorld(ctx, plant.GetBodyByName(robot.model.base_body)).translation()
    points = np.vstack([base, ee_path, *[p for seg in segments for p in seg]])
    span = points.max(axis=0) - points.min(axis=0)
    u, v = (0, 1) if planar else max(((0, 1), (0, 2), (1, 2)), key=lambda ij: span[ij[0]] * span[ij[1]])
    fig, ax = plt.subplots(figsize=(5, 5))
    for a, b in segments:
        ax.plot([a[u], b[u]], [a[v], b[v]], "o-", color=(0.15, 0.15, 0.35), lw=2.5, ms=4)
    ax.plot(base[u], base[v], "s", color=(0.85, 0.65, 0.0), ms=12, label="base")
    ax.plot(ee_path[:, u], ee_path[:, v], "-", color="tab:blue", lw=1, label="end-effector path")
    ax.plot(ee_path[-1, u], ee_path[-1, v], "o", color="tab:red", ms=6, label="end-effector")
    centre = (points.min(axis=0) + points.max(axis=0)) / 2
    half = max(span[u], span[v]) / 2 + 0.5  # m: the links' bulk beside their origins
    ax.set_xlim(centre[u] - half, centre[u] + half)
    ax.set_ylim(centre[v] - half, centre[v] + half)
    ax.set_aspect("equal")
    ax.set_xlabel(f"{_AXES[u]} (m)")
    ax.set_ylabel(f"{_AXES[v]} (m)")
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    return fig


def _write_robot_animation(out, scenario, result, run_name: str, mode_2d: bool) -> list:
    base = scenario.base
    r = base.robot
    robot = FreeFloatingPlant(base.robot_path(), base=r.base, mode=r.resolved_mode,
                              end_effector=(r.end_effector.link, r.end_effector.offset))
    robot.model.set_inertia_factors(r.inertia_factors or None)
    planar = r.resolved_mode == "planar"
    momentum = base.plant_momentum()
    # the planar layout has no base position: the CM moves at P / M (zero without linear momentum)
    cm_velocity = None
    if planar and isinstance(momentum, list):
        dctx = robot.CreateDefaultContext()
        robot.set_inertia_factors(dctx, r.inertia_factors or None)
        cm_velocity = np.asarray(momentum[:2], float) / robot.plant.CalcTotalMass(robot.plant_context(dctx))
    desired_path = np.asarray(result.desired)[:, :2 if planar else 3] if result.space == "cartesian" else None
    html = robot_replay_html(robot, result.t, result.measured, desired_path=desired_path, cm_velocity=cm_velocity,
                             top_view=mode_2d)
    (out / "animation.html").write_text(html)
    lay = result.layout
    if planar:  # the arm's plane: the end-effector's height is its default pose's
        ee = np.column_stack([result.measured[:, lay.ee_pose][:, :2], np.zeros(len(result.t))])
    else:
        ee = result.measured[:, lay.ee_position]
    names, snaps = ["animation.html"], []
    for ts in SNAPSHOT_TIMES:
        if ts > result.t[-1] + 1e-9:
            continue
        i = int(np.argmin(np.abs(result.t - ts)))
        x = plant_positions(robot, result.measured[i:i + 1], result.t[i:i + 1], cm_velocity)[0]
        fig = _robot_snapshot(robot, x, ee[:i + 1], f"{scenario.name}, {run_name}, t = {result.t[i]:.2f} s", planar)
        name = f"snapshot_t{ts:g}.png"
        figures.save(fig, out / name)
        snaps.append({"t": float(result.t[i]), "file": name,
                      "end_effector": [float(v) for v in (ee[i, :2] if planar else ee[i])],
                      "q": [float(v) for v in result.measured[i, lay.q]]})
        names.append(name)
    (out / "snapshots.json").write_text(json.dumps({"run": run_name, "snapshots": snaps}, indent=2) + "\n")
    return names + ["snapshots.json"]


def write_animation(out, scenario, result, run_name: str, *, mode_2d: bool = False) -> list:
    """Write ``animation.html``, ``snapshot_t*.png`` and ``snapshots.json`` for one run of any robot;
    ``mode_2d``: the replay seen from above (``--top-view``).

    Returns the file names written. The snapshots are drawn from the same logged
    samples whose end-effector pose ``snapshots.json`` records.
    """
    if not scenario.base.is_thesis_arm:
        return _write_robot_animation(out, scenario, result, run_name, mode_2d)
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
