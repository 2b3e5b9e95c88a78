"""Meshcat replays of logged runs of a robot from a URDF/SDFormat file (``FreeFloatingPlant``).

The replay draws the file's own visual geometry (illustration role) and saves it as a
self-contained page (``Meshcat.StaticHtml``) that plays offline. The scene is rebuilt on
clones of the robot's MultibodyPlant and SceneGraph: the robot itself may already be owned by
a simulation diagram, and the clones keep its geometry, its joints (the base joint too) and its
position layout, so no model file has to be parsed again.
"""

from __future__ import annotations

import numpy as np
from pydrake.geometry import (
    Meshcat,
    MeshcatParams,
    MeshcatVisualizer,
    MeshcatVisualizerParams,
    Rgba,
    Role,
)
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.framework import DiagramBuilder

from ffsms_drake.model.free_floating import BASE_JOINT, END_EFFECTOR_FRAME
from ffsms_drake.systems.free_floating_plant import FreeFloatingPlant, measured_size

TRAIL_RGBA = Rgba(0.2, 0.4, 0.9, 1.0)  # the logged end-effector path
DESIRED_RGBA = Rgba(0.1, 0.7, 0.2, 1.0)  # the desired path


def _check_measured(robot: FreeFloatingPlant, measured) -> np.ndarray:
    measured = np.asarray(measured, float)
    width = measured_size(robot.n, robot.mode)
    if measured.ndim != 2 or measured.shape[1] != width or len(measured) == 0:
        raise ValueError(f"measured must be (rows, {width}) for {robot.n} joints in {robot.mode} "
                         f"mode, got shape {measured.shape}")
    bad = np.flatnonzero(~np.isfinite(measured).all(axis=1))
    if bad.size:
        raise ValueError(f"measured has non-finite values in {bad.size} of {len(measured)} rows "
                         f"(the first: row {bad[0]})")
    return measured


def plant_positions(robot: FreeFloatingPlant, measured, t=None, cm_velocity=None) -> np.ndarray:
    """The MultibodyPlant positions (rows, nq) of logged ``measured`` rows of ``robot``.

    Arm joints take q, the base joint the logged base pose: spatial the quaternion (w, x, y, z)
    and position; planar the attitude theta0 and the position that puts the system CM where it
    is at time ``t``: at the origin plus ``cm_velocity`` (2, m/s: the linear momentum over the
    total mass; default zero) times t (the planar layout measures no base position, and with no
    external force the CM moves uniformly). Positions of no logged joint keep their defaults.

    Raises:
        ValueError: ``measured`` is not (rows, ``measured_size(n, mode)``) of finite values.
    """
    measured = _check_measured(robot, measured)
    plant, n = robot.plant, robot.n
    x = np.tile(plant.GetDefaultPositions(), (len(measured), 1))
    arm = [plant.GetJointByName(name).position_start() for name in robot.model.joint_names]
    x[:, arm] = measured[:, :n]
    i0 = plant.GetJointByName(BASE_JOINT).position_start()
    if robot.mode == "planar":
        drift = np.zeros(2) if cm_velocity is None else np.asarray(cm_velocity, float).reshape(2)
        times = np.zeros(len(measured)) if t is None else np.asarray(t, float).reshape(-1)
        for k, row in enumerate(measured):
            centered = robot.model.centered_positions(row[:n], float(row[2 * n]))
            x[k, i0:i0 + 3] = centered[i0:i0 + 3]
            x[k, i0:i0 + 2] += drift * times[k]
    else:
        quat = measured[:, 2 * n + 3:2 * n + 7]
        # a logged quaternion is unit only to rounding; the joint expects it exactly
        x[:, i0:i0 + 4] = quat / np.linalg.norm(quat, axis=1, keepdims=True)
        x[:, i0 + 4:i0 + 7] = measured[:, 2 * n:2 * n + 3]
    return x


def frame_times(t, fps: float) -> np.ndarray:
    """The replay's frame times: every 1/fps s from t[0], the last one at or after t[-1] (so
    the final logged pose is shown)."""
    count = int(np.ceil((t[-1] - t[0]) * fps - 1e-9)) + 1
    return t[0] + np.arange(count) / fps


def _end_effector_path(robot: FreeFloatingPlant, measured: np.ndarray, z_plane: float) -> np.ndarray:
    """(3, rows) logged end-effector positions; planar logs have no z: the arm's plane."""
    n = robot.n
    if robot.mode == "planar":
        xy = measured[:, 2 * n + 2:2 * n + 4]
        return np.vstack([xy.T, np.full(len(xy), z_plane)])
    return measured[:, 2 * n + 13:2 * n + 16].T


_MESHCAT = None


def robot_meshcat():
    """The robot replays' Meshcat server (on localhost), created on first use.

    It is not the planar arm's (``replay.shared_meshcat``): a page keeps whatever its Meshcat
    holds (camera, render mode, objects outside /drake), so the two replays keep apart.

    Raises:
        RuntimeError: the server could not start (one line).
    """
    global _MESHCAT
    if _MESHCAT is None:
        try:
            _MESHCAT = Meshcat(MeshcatParams(host="localhost"))
        except RuntimeError as e:  # e.g. no free port on localhost
            raise RuntimeError("robot replay: Meshcat could not start its server on localhost: "
                               + " ".join(str(e).split())) from None
    return _MESHCAT


def _look_at(meshcat, points: np.ndarray, planar: bool) -> None:
    """Aim the camera at the swept bodies' origins (3, m), far enough back to see them all
    (Meshcat's default camera stands about 3 m off, inside a robot of this size)."""
    lo, hi = points.min(axis=1), points.max(axis=1)
    centre = (lo + hi) / 2
    radius = np.linalg.norm(points - centre[:, None], axis=0).max() + 1.0  # + the links' bulk
    # a planar arm moves in the xy plane: look from high above; a spatial one from aside
    view = np.array([0.3, -0.6, 1.4]) if planar else np.array([1.0, -1.2, 0.8])
    meshcat.SetCameraPose(centre + 1.8 * radius * view / np.linalg.norm(view), centre)


def robot_replay_html(robot: FreeFloatingPlant, t, measured, *, desired_path=None,
                      fps: float = 32.0, meshcat=None, cm_velocity=None) -> str:
    """Record a logged run of ``robot`` in Meshcat and return the replay page (``StaticHtml``).

    Args:
        robot: the FreeFloatingPlant that was simulated (left untouched).
        t: (rows,) log times, s; measured: (rows, 2n + 8 planar / 2n + 26 spatial) its
            logged ``measured`` output.
        cm_velocity: planar: the system CM's velocity (2, m/s), as ``plant_positions``.
        desired_path: optional (k, 3) points, m (planar: (k, 2) also, in the arm's plane),
            drawn as a line beside the logged end-effector path.
        fps: frames per second of the recording; each frame shows the latest logged row.
        meshcat: a Meshcat instance (default: ``robot_meshcat()``); its scene, recording and
            camera are replaced.

    Raises:
        ValueError: ``measured``, ``t`` or ``desired_path`` of the wrong shape, non-finite
            ``measured``, fps <= 0.
        RuntimeError: Meshcat could not start (one line).
    """
    measured = _check_measured(robot, measured)
    t = np.asarray(t, float).reshape(-1)
    if t.shape != (len(measured),) or not np.all(np.diff(t) >= 0):
        raise ValueError(f"t must be ({len(measured)},) non-decreasing times, got shape {t.shape}")
    if fps <= 0:
        raise ValueError(f"fps must be positive, got {fps}")
    builder = DiagramBuilder()
    plant = builder.AddSystem(robot.plant.Clone())
    scene_graph = builder.AddSystem(robot.scene_graph.Clone())
    builder.Connect(plant.get_geometry_pose_output_port(),
                    scene_graph.get_source_pose_port(plant.get_source_id()))
    # a planar arm's end-effector stays at its height at the default pose (logs have no z)
    X_WE = plant.GetFrameByName(END_EFFECTOR_FRAME).CalcPoseInWorld(plant.CreateDefaultContext())
    z_plane = float(X_WE.translation()[2])
    desired = None
    if desired_path is not None:
        desired = np.asarray(desired_path, float)
        if desired.ndim == 2 and desired.shape[1] == 2 and robot.mode == "planar":
            desired = np.column_stack([desired, np.full(len(desired), z_plane)])
        if desired.ndim != 2 or desired.shape[1] != 3:
            raise ValueError(f"desired_path must be (k, 3) points, got shape {desired.shape}")
    meshcat = meshcat or robot_meshcat()
    meshcat.Delete()  # everything under /drake: the last replay's robot and lines
    meshcat.DeleteRecording()
    meshcat.ResetRenderMode()
    viz = MeshcatVisualizer.AddToBuilder(
        builder, scene_graph, meshcat,
        MeshcatVisualizerParams(role=Role.kIllustration, publish_period=1.0 / fps))
    diagram = builder.Build()
    ctx = diagram.CreateDefaultContext()
    pctx = plant.GetMyMutableContextFromRoot(ctx)
    vctx = viz.GetMyContextFromRoot(ctx)
    trail = _end_effector_path(robot, measured, z_plane)
    meshcat.SetLine("trail", trail, 2.0, TRAIL_RGBA)
    seen = [trail]
    if desired is not None:
        meshcat.SetLine("desired_path", desired.T, 2.0, DESIRED_RGBA)
        seen.append(desired.T)
    bodies = [plant.get_body(BodyIndex(i)) for i in range(1, plant.num_bodies())]  # 0: the world
    frames = frame_times(t, fps)
    rows = np.searchsorted(t, frames, side="right") - 1  # the latest row at or before each frame
    x = plant_positions(robot, measured[rows], t[rows], cm_velocity)  # the frames' rows only
    rows = np.arange(len(rows))
    # positions only: the visualizer reads poses, so velocities need not be set
    viz.StartRecording(set_transforms_while_recording=False)
    for tf, i in zip(frames, rows):
        plant.SetPositions(pctx, x[i])
        ctx.SetTime(float(tf))
        viz.ForcedPublish(vctx)
        seen.append(np.array([plant.EvalBodyPoseInWorld(pctx, b).translation() for b in bodies]).T)
    viz.StopRecording()
    viz.PublishRecording()
    _look_at(meshcat, np.hstack(seen), robot.mode == "planar")
    return meshcat.StaticHtml()


__all__ = ["frame_times", "plant_positions", "robot_meshcat", "robot_replay_html"]
