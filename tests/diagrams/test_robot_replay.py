"""Replays of robots from a model file: the page's Meshcat commands, decoded, against the log."""

import base64
import re
from pathlib import Path

import matplotlib.image as mpimg
import msgpack  # comes with dask[distributed], in the test extra
import numpy as np
import pytest
from pydrake.geometry import Sphere
from pydrake.math import RollPitchYaw, RotationMatrix
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.framework import DiagramBuilder

import ffsms_drake.diagrams.replay as robot_replay
from ffsms_drake.diagrams.replay import (
    frame_times,
    plant_positions,
    robot_replay_html,
    shared_meshcat,
)
from ffsms_drake.systems.free_floating_plant import FreeFloatingPlant
from tests.diagrams import test_replay

ROBOTS = Path(__file__).resolve().parents[2] / "scenarios" / "robots"
EE = ("end_effector", [0.0, 0.0, 0.0])
LINKS = {"planar4": ["base", "link1", "link2", "link3", "link4", "end_effector"],
         "spatial7": ["base", *(f"link{i}" for i in range(1, 8)), "end_effector"]}
MODES = {"planar4": "planar", "spatial7": "spatial"}
chromium = test_replay.chromium  # the fixture: a browser on PATH, else the test skips
T = np.array([0.0, 0.1, 0.2, 0.3])  # a 4-row log; at 32 fps 11 frames, the last at 0.3125 s
FPS = 32.0


def _state(robot, k):
    """The k-th logged configuration: arm q and base attitude."""
    q = 0.1 + 0.3 * k * np.cos(np.arange(robot.n))
    base = 0.2 * k if robot.mode == "planar" else RotationMatrix(RollPitchYaw(0.3 * k, -0.2 * k, 0.5 * k))
    return q, base


def _log(robot, rows=4):
    """``measured`` rows of the robot itself at a few configurations and base attitudes."""
    ctx = robot.CreateDefaultContext()
    out = []
    for k in range(rows):
        q, base = _state(robot, k)
        robot.set_initial_state(ctx, q, 0.1 * np.ones(robot.n), base)
        out.append(robot.GetOutputPort("measured").Eval(ctx).copy())
    return np.array(out)


def _ee_position(robot, measured):
    n = robot.n
    if robot.mode == "planar":
        return np.column_stack([measured[:, 2 * n + 2:2 * n + 4], np.zeros(len(measured))])
    return measured[:, 2 * n + 13:2 * n + 16]


def _commands(html):
    """The Meshcat commands that StaticHtml inlines (msgpack, base64 data URIs)."""
    blobs = re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", html)
    return [msgpack.unpackb(base64.b64decode(b)) for b in blobs]


@pytest.fixture(scope="module", params=["planar4", "spatial7"])
def replay(request):
    name = request.param
    robot = FreeFloatingPlant(ROBOTS / f"{name}.urdf", end_effector=EE, mode=MODES[name])
    measured = _log(robot)
    html = robot_replay_html(robot, T, measured, desired_path=_ee_position(robot, measured)[::-1], fps=FPS)
    return name, robot, measured, html


def test_positions_put_every_body_where_the_log_had_it(replay):
    _, robot, measured, _ = replay
    plant, log_ctx = robot.plant, robot.CreateDefaultContext()
    mine = plant.CreateDefaultContext()
    for k, x in enumerate(plant_positions(robot, measured)):
        q, base = _state(robot, k)
        robot.set_initial_state(log_ctx, q, None, base)
        plant.SetPositions(mine, x)
        for i in range(plant.num_bodies()):
            body = plant.get_body(BodyIndex(i))
            X_log = plant.EvalBodyPoseInWorld(robot.plant_context(log_ctx), body)
            assert plant.EvalBodyPoseInWorld(mine, body).IsNearlyEqualTo(X_log, 1e-12), (k, body.name())


def test_page_has_the_files_geometry_and_plays_offline(replay):
    name, _, _, html = replay
    assert len(html) > 1_000_000 and not re.search(r"<script[^>]*\ssrc=", html)  # viewer inlined
    objects = {c["path"]: c["object"] for c in _commands(html) if c["type"] == "set_object"}
    for link in LINKS[name]:
        assert any(p.startswith(f"/drake/visualizer/{name}/{link}/") for p in objects), link
    prefix = f"/drake/visualizer/{name}/"
    geometry = {p.split("/")[4]: o["geometries"][0] for p, o in objects.items() if p.startswith(prefix)}
    box = geometry["base"]
    size = {"planar4": [1.5, 1.5, 1.5], "spatial7": [1.6, 1.4, 1.5]}[name]
    assert box["type"] == "BoxGeometry" and [box["width"], box["height"], box["depth"]] == pytest.approx(size)
    assert geometry["link1"]["type"] == "CylinderGeometry" and geometry["end_effector"]["type"] == "SphereGeometry"
    assert geometry["end_effector"]["radius"] == pytest.approx(0.05)
    assert "/drake/trail" in objects and "/drake/desired_path" in objects


def test_animation_follows_the_log_frame_by_frame(replay):
    name, robot, measured, html = replay
    (anim,) = [c for c in _commands(html) if c["type"] == "set_animation"]
    clips = {a["path"]: a["clip"] for a in anim["animations"]}
    assert {f"/drake/visualizer/{name}/{link}" for link in LINKS[name]} <= set(clips)
    clip = clips[f"/drake/visualizer/{name}/end_effector"]
    assert clip["fps"] == FPS
    (track,) = [tr for tr in clip["tracks"] if tr["name"] == ".position"]
    frames = np.arange(11) / FPS
    assert [key["time"] for key in track["keys"]] == list(range(len(frames)))
    rows = np.searchsorted(T, frames, side="right") - 1
    drawn = np.array([key["value"] for key in track["keys"]])
    np.testing.assert_allclose(drawn, _ee_position(robot, measured)[rows], atol=1e-9)
    assert len(np.unique(drawn.round(6), axis=0)) == len(T)  # it moves with each new log row


def test_camera_stands_back_far_enough_to_see_the_whole_motion(replay):
    _, robot, measured, html = replay
    commands = _commands(html)
    (target,) = [c["value"] for c in commands if c["type"] == "set_target"]
    (eye,) = [c["value"] for c in commands if c.get("path") == "/Cameras/default/rotated/<object>"
              and c.get("property") == "position"]
    target, eye = np.array(target), np.array(eye)
    to_world = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]])  # three.js is y-up, Drake z-up
    reach = np.linalg.norm(_ee_position(robot, measured) - to_world @ target, axis=1).max()
    assert np.linalg.norm(eye - target) > 2 * reach


def test_page_renders_the_robot_in_headless_chromium(chromium, tmp_path):
    robot = FreeFloatingPlant(ROBOTS / "spatial7.urdf", end_effector=EE, mode="spatial")
    ctx, rows = robot.CreateDefaultContext(), []
    for k in range(20):  # a smooth second of motion, as a run logs it
        robot.set_initial_state(ctx, 0.4 + 0.02 * k * np.cos(np.arange(robot.n)), None,
                                RotationMatrix(RollPitchYaw(0.0, 0.0, 0.01 * k)))
        rows.append(robot.GetOutputPort("measured").Eval(ctx).copy())
    page = tmp_path / "replay.html"
    page.write_text(robot_replay_html(robot, np.linspace(0.0, 1.0, 20), np.array(rows)))
    shot = tmp_path / "shot.png"
    r = test_replay._browse(chromium, page, tmp_path, f"--screenshot={shot}")
    errors = [ln for ln in r.stderr.splitlines() if "CONSOLE" in ln and ("rror" in ln or "Uncaught" in ln)]
    assert not errors, errors
    img = mpimg.imread(shot)[..., :3]
    red, green, blue = img[..., 0], img[..., 1], img[..., 2]
    gold = (red > 0.3) & (green > 0.2) & (red - blue > 0.25)  # the file's gold base, lit or in shade
    white = (img.min(axis=-1) > 0.85) & (img.std(axis=-1) < 0.02)  # its white links (the sky is bluish)
    assert gold.mean() > 0.01 and white.mean() > 0.001, (gold.mean(), white.mean())


def test_a_robot_inside_a_simulation_diagram_is_replayed_untouched():
    robot = FreeFloatingPlant(ROBOTS / "planar4.urdf", end_effector=EE, mode="planar")
    builder = DiagramBuilder()
    builder.AddSystem(robot)  # owned by a diagram, as in a closed loop: the replay clones its parts
    builder.ExportInput(robot.get_input_port(0), "tau")
    diagram = builder.Build()
    measured = _log(robot, 2)
    robot_replay_html(robot, T[:2], measured, desired_path=np.zeros((2, 3)))
    shared_meshcat().SetObject("/target", Sphere(0.1))  # as the planar arm's replay leaves it
    commands = _commands(robot_replay_html(robot, T[:2], measured))
    assert "set_animation" in {c["type"] for c in commands}
    paths = {c.get("path") for c in commands if c["type"] == "set_object"}
    assert "/drake/trail" in paths and not {"/drake/desired_path", "/target"} & paths  # no leftovers
    ctx = diagram.CreateDefaultContext()
    diagram.get_input_port(0).FixValue(ctx, np.zeros(robot.n))
    q, base = _state(robot, 1)
    robot.set_initial_state(robot.GetMyMutableContextFromRoot(ctx), q, np.full(robot.n, 0.1), base)
    np.testing.assert_allclose(robot.GetOutputPort("measured").Eval(robot.GetMyContextFromRoot(ctx)),
                               measured[1], atol=1e-12)


def test_frames_cover_the_whole_log():
    np.testing.assert_allclose(frame_times(np.array([0.0, 0.3]), 32.0), np.arange(11) / 32.0)
    np.testing.assert_allclose(frame_times(np.array([1.0, 1.5]), 4.0), [1.0, 1.25, 1.5])  # exact: no extra
    np.testing.assert_allclose(frame_times(np.array([2.0]), 32.0), [2.0])


def test_wrong_shapes_are_refused():
    robot = FreeFloatingPlant(ROBOTS / "planar4.urdf", end_effector=EE, mode="planar")
    measured = _log(robot, 2)
    for bad in (np.hstack([measured, measured[:, :1]]), measured[:, :-1], measured[0], np.zeros((0, 16))):
        with pytest.raises(ValueError, match=r"measured must be \(rows, 16\) for 4 joints in planar mode"):
            robot_replay_html(robot, T[:2], bad)
    nan = measured.copy()
    nan[1, 3] = np.nan
    with pytest.raises(ValueError, match=r"non-finite values in 1 of 2 rows \(the first: row 1\)"):
        robot_replay_html(robot, T[:2], nan)
    with pytest.raises(ValueError, match="t must be"):
        robot_replay_html(robot, T[:3], measured)
    with pytest.raises(ValueError, match="desired_path"):
        robot_replay_html(robot, T[:2], measured, desired_path=np.zeros((5, 4)))


def test_meshcat_that_cannot_start_is_one_clear_line(monkeypatch):
    def no_server(params):
        raise RuntimeError("Meshcat failed to open a websocket port.\nTried 7000-7099")

    monkeypatch.setattr(robot_replay, "Meshcat", no_server)
    monkeypatch.setattr(robot_replay, "_ROBOT_MESHCAT", None)
    robot = FreeFloatingPlant(ROBOTS / "planar4.urdf", end_effector=EE, mode="planar")
    with pytest.raises(RuntimeError, match="^robot replay: Meshcat could not start its server on "
                                           "localhost: Meshcat failed .* Tried 7000-7099$") as e:
        robot_replay_html(robot, T[:2], _log(robot, 2))
    assert "\n" not in str(e.value)
