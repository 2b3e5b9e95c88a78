"""Meshcat replays of logged runs, saved as self-contained web pages.

A replay is rebuilt from the logged joint angles and base attitude on a
MultibodyPlant used for its geometry only, so runs of either plant can be
watched; the base is placed so that the system CM is at the origin (as in the
simulation, where it stays there to 1e-9 m).
"""

from __future__ import annotations

import numpy as np
from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams, Rgba, Sphere, StartMeshcat
from pydrake.math import RigidTransform
from pydrake.systems.framework import DiagramBuilder

from ffsms_drake.model.parameters import FFSMSParameters
from ffsms_drake.model.signals import QDOT, THETA0, X_E, Y_E, Q
from ffsms_drake.systems.multibody_plant import ARM_PLANE_Z, MultibodyFFSMSPlant

_MESHCAT = None


def shared_meshcat():
    """One Meshcat server per process (on localhost), created on first use."""
    global _MESHCAT
    if _MESHCAT is None:
        _MESHCAT = StartMeshcat()
    return _MESHCAT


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
                                         np.full(len(t), ARM_PLANE_Z)]), 2.0, Rgba(0.2, 0.4, 0.9, 1))
    if target is not None:
        meshcat.SetObject("/target", Sphere(0.09), Rgba(0.1, 0.7, 0.2, 1))
    if mode_2d:
        meshcat.Set2dRenderMode(RigidTransform([0.0, 0.0, 10.0]), -5.5, 5.5, -5.5, 5.5)
    viz.StartRecording(set_transforms_while_recording=False)
    for tf, i in zip(frames, idx):
        y = measured[i]
        ffsms.set_initial_state(fctx, y[Q], y[QDOT], y[THETA0])
        ctx.SetTime(float(tf))
        viz.ForcedPublish(vctx)
    viz.StopRecording()
    if target is not None:
        anim = viz.get_mutable_recording()
        p0, v = np.asarray(target[0], float), np.asarray(target[1], float)
        for tf in frames:
            p = p0 + v * tf
            anim.SetTransform(anim.frame(tf), "/target", RigidTransform([p[0], p[1], ARM_PLANE_Z]))
    viz.PublishRecording()
    return meshcat.StaticHtml()
