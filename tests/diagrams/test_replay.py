"""Meshcat replays in a real browser, snapshots and the workspace figure (Figures 2-3, 5-3)."""

import json
import shutil
import subprocess

import numpy as np
import pytest

from ffsms_drake.cli import main
from ffsms_drake.model.parameters import FFSMSParameters
from ffsms_drake.model.workspace import barycenter_radius, singular_q2
from ffsms_drake.scenarios import chapter5

CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader",
                  "--enable-unsafe-swiftshader", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync",
                  "--enable-logging=stderr", "--v=0", "--window-size=1000,800", "--virtual-time-budget=8000"]
BROWSERS = ("chromium", "chromium-browser", "google-chrome")  # looked up on PATH, in this order


@pytest.fixture(scope="module")
def chromium():
    """A Chromium-family browser on PATH; no test installs one (``.ci/run`` installs Debian's
    chromium before the tests when it runs as root with apt-get). Without one the test skips."""
    for name in BROWSERS:
        path = shutil.which(name)
        if path is not None:
            return path
    pytest.skip(f"no browser on PATH (looked for {', '.join(BROWSERS)}): the replay page is not opened; "
                "install one (Debian: apt-get install chromium) to run this test")


def _browse(chromium, page, tmp_path, *extra):
    """One headless Chromium run (about 5 s here). Chromium itself now and then hangs on exit
    (seen once in ~10 CI runs, the page already rendered); such a run says nothing about the
    page, so it is retried once with a fresh profile before the test fails."""
    for attempt in range(2):
        profile = tmp_path / f"profile{len(list(tmp_path.iterdir()))}"
        try:
            return subprocess.run([chromium, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", *extra, page.as_uri()],
                                  capture_output=True, text=True, timeout=90)
        except subprocess.TimeoutExpired:
            if attempt:
                raise


@pytest.fixture(scope="module")
def s4_animated(tmp_path_factory):
    out = tmp_path_factory.mktemp("s4") / "s4"
    chapter5.run("s4", out, plant="analytic", t_final=0.5, animate=True)
    return out


def test_replay_page_loads_in_headless_chromium(chromium, s4_animated, tmp_path):
    page = s4_animated / "animation.html"
    assert page.stat().st_size > 1_000_000  # the viewer is inlined: it plays offline
    shot = tmp_path / "shot.png"
    r = _browse(chromium, page, tmp_path, f"--screenshot={shot}")
    console = [ln for ln in r.stderr.splitlines() if "CONSOLE" in ln]
    errors = [ln for ln in console if ("rror" in ln or "Uncaught" in ln) and "GL Driver Message" not in ln]
    assert not errors, errors
    dom = _browse(chromium, page, tmp_path, "--dump-dom").stdout
    assert "<canvas" in dom  # three.js drew into a WebGL canvas
    import matplotlib.image as mpimg

    img = mpimg.imread(shot)[..., :3]
    assert img.std() > 0.02 and len(np.unique((img * 32).astype(int).reshape(-1, 3), axis=0)) > 20


def test_snapshots_place_the_end_effector_on_the_plan(tmp_path):
    f = tmp_path / "s1short.yaml"
    f.write_text("name: s1one\nbase: {plant: analytic, trajectory: {space: cartesian, start: [0.2675, 1.9220, 195.0], "
                 "end: [-2.0, 1.8, 170.0]}, disturbance: [12.0, 6.0, 4.0]}\n"
                 "controllers: {pd_mpc: {kind: pd_mpc}}\n")
    assert main(["run", str(f), "--out", str(tmp_path / "r"), "--animate"]) == 0
    snaps = json.loads((tmp_path / "r" / "snapshots.json").read_text())["snapshots"]
    assert [s["t"] for s in snaps] == [0.0, 3.0, 6.0]
    assert all((tmp_path / "r" / s["file"]).stat().st_size > 10_000 for s in snaps)
    assert (snaps[0]["x_E"], snaps[0]["y_E"]) == pytest.approx((0.2675, 1.9220), abs=1e-9)
    assert (snaps[-1]["x_E"], snaps[-1]["y_E"]) == pytest.approx((-2.0, 1.8), abs=1e-6)
    assert np.degrees(snaps[-1]["theta_E"]) == pytest.approx(170.0, abs=1e-4)
    m = json.loads((tmp_path / "r" / "metrics.json").read_text())
    assert "animation.html" in m["animation"]


def test_workspace_command_radii_match_eq_2_45(tmp_path):
    assert main(["workspace", "--out", str(tmp_path / "ws")]) == 0
    info = json.loads((tmp_path / "ws" / "workspace.json").read_text())
    p = FFSMSParameters.nominal()
    q1 = np.linspace(0.0, 2 * np.pi, 2001)
    for (lo, hi), branch in zip(info["pdw_annuli_m"], singular_q2(p, q1)):
        R = barycenter_radius(p, q1, branch)  # Eq. (2-45) at points of the singular curve
        R = R[np.isfinite(R)]
        assert lo <= R.min() + 1e-9 and R.max() <= hi + 1e-9
        assert R.min() == pytest.approx(lo, abs=1e-4) and R.max() == pytest.approx(hi, abs=1e-4)
    for name in ("fig_2_3a_singular_curves.png", "fig_2_3b_workspace.png"):
        assert (tmp_path / "ws" / name).stat().st_size > 10_000
    assert main(["workspace", "--out", str(tmp_path / "ws")]) == 2  # exists, no --force


def test_workspace_overlay_of_a_run(tmp_path, s4_animated):
    assert main(["workspace", "--out", str(tmp_path / "ws"), "--run", str(s4_animated)]) == 0
    info = json.loads((tmp_path / "ws" / "workspace.json").read_text())
    assert info["run"]["name"].startswith("pd_mpc") and info["run"]["in_pdw_fraction"] == 0.0
    assert main(["workspace", "--out", str(tmp_path / "ws2"), "--run", str(tmp_path)]) == 2


def test_report_links_replay_and_index_html(tmp_path, s4_animated):
    shutil.copytree(s4_animated, tmp_path / "s4")
    assert main(["report", "--out", str(tmp_path)]) == 0
    md = (tmp_path / "REPORT.md").read_text()
    assert "[s4/animation.html](s4/animation.html)" in md and "![snapshot_t0.png](s4/snapshot_t0.png)" in md
    html = (tmp_path / "index.html").read_text()
    assert '<a href="s4/animation.html">' in html and '<img alt="snapshot_t0.png" src="s4/snapshot_t0.png">' in html
    assert "<table>" in html
