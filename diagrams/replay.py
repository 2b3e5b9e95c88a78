"""Meshcat replays of logged runs of every robot, saved as self-contained web pages.

A replay is rebuilt from the logged signals on a MultibodyPlant used for its geometry only, so runs
of any plant can be watched, and recorded by one routine (:func:`_record`): the frames, the logged
end-effector trail, an optional desired path and moving target, an optional top view (Meshcat's
2-D render mode), then ``StaticHtml``. What differs between robots is how a logged row becomes
plant positions: the thesis's arm (:func:`replay_html`) from its 14 signals on its own
MultibodyPlant (the base placed so that the system CM is at the origin, as in the simulation);
a robot from a model file (:func:`robot_replay_html`) on clones of its plant and scene graph,
which keep the file's visual geometry (illustration role) and its joints.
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
    Sphere,
    StartMeshcat,
)
from pydrake.math import RigidTransform
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.framework import DiagramBuilder

from ffsms_drake.model.free_floating import BASE_JOINT, END_EFFECTOR_FRAME
from ffsms_drake.model.parameters import FFSMSParameters
from ffsms_drake.model.signals import QDOT, THETA0, X_E, Y_E, Q
from ffsms_drake.systems.free_floating_plant import FreeFloatingPlant, measured_size
from ffsms_drake.systems.multibody_plant import ARM_PLANE_Z, MultibodyFFSMSPlant

TRAIL_RGBA = Rgba(0.2, 0.4, 0.9, 1.0)  # the logged end-effector path
DESIRED_RGBA = Rgba(0.1, 0.7, 0.2, 1.0)  # the desired path
TARGET_RGBA = Rgba(0.1, 0.7, 0.2, 1.0)  # a moving target (Scenario 4)
TOP_VIEW_HALF_WIDTH = 5.5  # m: the thesis arm's reach with margin (Figure 5-3)

_MESHCAT = None
_ROBOT_MESHCAT = None


def shared_meshcat():
    """The thesis arm's replays' Meshcat server (on localhost), created on first use."""
    global _MESHCAT
    if _MESHCAT is None:
        _MESHCAT = StartMeshcat()
    return _MESHCAT


def robot_meshcat():
    """The robot replays' Meshcat server (on localhost), created on first use.

    It is not the planar arm's (``shared_meshcat``): a page keeps whatever its Meshcat holds (camera,
    render mode, objects outside /drake), so the two kinds of replay keep apart.

    Raises:
        RuntimeError: the server could not start (one line).
    """
    global _ROBOT_MESHCAT
    if _ROBOT_MESHCAT is None:
        try:
            _ROBOT_MESHCAT = Meshcat(MeshcatParams(host="localhost"))
        except RuntimeError as e:  # e.g. no free port on localhost
            raise RuntimeError("robot replay: Meshcat could not start its server on localhost: "
                               + " ".join(str(e).split())) from None
    return _ROBOT_MESHCAT


def frame_times(t, fps: float) -> np.ndarray:
    """The replay's frame times: every 1/fps s from t[0], the last one at or after t[-1] (so
    the final logged pose is shown)."""
    count = int(np.ceil((t[-1] - t[0]) * fps - 1e-9)) + 1
    return t[0] + np.arange(count) / fps


def _top_view(meshcat, centre, half_width: float) -> None:
    """Meshcat's orthographic top view (2-D render mode) over a square around ``centre`` (x, y)."""
    cx, cy = float(centre[0]), float(centre[1])
    meshcat.Set2dRenderMode(RigidTransform([cx, cy, 10.0]), cx - half_width, cx + half_width,
                            cy - half_width, cy + half_width)


def _record(viz, vctx, ctx, frames, set_frame, target=None, target_z=0.0) -> None:
    """Record one frame per time of ``frames``: ``set_frame(k, t)`` poses the plant for frame k,
    then the visualizer publishes; a moving target (p0, v) is keyed into the recording after."""
    viz.StartRecording(set_transforms_while_recording=False)
    for k, tf in enumerate(frames):
        set_frame(k, float(tf))
        ctx.SetTime(float(tf))
        viz.ForcedPublish(vctx)
    viz.StopRecording()
    if target is not None:
        anim = viz.get_mutable_recording()
        p0, v = np.asarray(target[0], float), np.asarray(target[1], float)
        for tf in frames:
            p = p0 + v * tf
            anim.SetTransform(anim.frame(tf), "/target", RigidTransform([p[0], p[1], target_z]))
    viz.PublishRecording()


def replay_html(params: FFSMSParameters, t, measured, *, fps: float = 32.0, target=None,
                captured_object: bool = False, mode_2d: bool = False, meshcat=None) -> str:
    """Record the logged motion in Meshcat and return the replay page (``StaticHtml``).

    Args:
        params: body parameters to draw (the true plant's).
        t: (n,) log times, s; measured: (n, 14) logged measured signals.
        fps: frames per second of the recording.
        target: optional (p0, v): a moving target starting at p0 (m, 2) with
            velocity v (m/s, 2), drawn as a sphere (Scenario 4).
        captured_object: draw the captured object at the end of link 3.
        mode_2d: orthographic top view (Meshcat's 2-D render mode).
        meshcat: a Meshcat instance (default: a shared one on localhost).
    """
    meshcat = meshcat or shared_meshcat()
    meshcat.Delete()
    meshcat.DeleteRecording()
    builder = DiagramBuilder()
    ffsms = builder.AddSystem(MultibodyFFSMSPlant(params, captured_object=captured_object))
    viz = MeshcatVisualizer.AddToBuilder(builder, ffsms.GetOutputPort("query_object"), meshcat,
                                         MeshcatVisualizerParams(publish_period=1.0 / fps))
    diagram = builder.Build()
    ctx = diagram.CreateDefaultContext()
    fctx = ffsms.GetMyMutableContextFromRoot(ctx)
    vctx = viz.GetMyContextFromRoot(ctx)
    t = np.asarray(t, float)
    frames = np.arange(t[0], t[-1] + 1e-9, 1.0 / fps)
    idx = np.clip(np.searchsorted(t, frames), 0, len(t) - 1)
    meshcat.SetLine("/trail", np.vstack([measured[:, X_E], measured[:, Y_E],
                                         np.full(len(t), ARM_PLANE_Z)]), 2.0, TRAIL_RGBA)
    if target is not None:
        meshcat.SetObject("/target", Sphere(0.09), TARGET_RGBA)
    if mode_2d:
        _top_view(meshcat, (0.0, 0.0), TOP_VIEW_HALF_WIDTH)

    def set_frame(k, tf):
        y = measured[idx[k]]
        ffsms.set_initial_state(fctx, y[Q], y[QDOT], y[THETA0])

    _record(viz, vctx, ctx, frames, set_frame, target, ARM_PLANE_Z)
    return meshcat.StaticHtml()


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


def _end_effector_path(robot: FreeFloatingPlant, measured: np.ndarray, z_plane: float) -> np.ndarray:
    """(3, rows) logged end-effector positions; planar logs have no z: the arm's plane."""
    n = robot.n
    if robot.mode == "planar":
        xy = measured[:, 2 * n + 2:2 * n + 4]
        return np.vstack([xy.T, np.full(len(xy), z_plane)])
    return measured[:, 2 * n + 13:2 * n + 16].T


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
                      fps: float = 32.0, meshcat=None, cm_velocity=None, top_view: bool = False) -> str:
    """Record a logged run of ``robot`` in Meshcat and return the replay page (``StaticHtml``).

    Args:
        robot: the FreeFloatingPlant that was simulated (left untouched).
        t: (rows,) log times, s; measured: (rows, 2n + 8 planar / 2n + 26 spatial) its
            logged ``measured`` output.
        cm_velocity: planar: the system CM's velocity (2, m/s), as ``plant_positions``.
        top_view: an orthographic view from above (Meshcat's 2-D render mode) over the swept
            bodies, instead of the perspective camera.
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
    def set_frame(k, tf):
        plant.SetPositions(pctx, x[rows[k]])
        seen.append(np.array([plant.EvalBodyPoseInWorld(pctx, b).translation() for b in bodies]).T)

    _record(viz, vctx, ctx, frames, set_frame)
    points = np.hstack(seen)
    if top_view:
        lo, hi = points[:2].min(axis=1), points[:2].max(axis=1)
        _top_view(meshcat, (lo + hi) / 2, float((hi - lo).max()) / 2 + 1.0)  # + the links' bulk
    else:
        _look_at(meshcat, points, robot.mode == "planar")
    return meshcat.StaticHtml()


__all__ = ["frame_times", "plant_positions", "replay_html", "robot_meshcat", "robot_replay_html", "shared_meshcat"]
