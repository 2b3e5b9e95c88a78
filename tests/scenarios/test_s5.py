"""Scenario 5 (#18): Scenario 1's path with residual angular momentum, the model exact or 20 % low."""

import json

import numpy as np
import pytest

from ffsms_drake.common.yaml_config import ConfigError
from ffsms_drake.scenarios import s5
from ffsms_drake.scenarios.report import write_report
from ffsms_drake.scenarios.scenario import load_scenario


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("s5") / "s5"
    return out, s5.run(out, plant="analytic", t_final=1.0)


def test_every_momentum_and_model_factor_is_run(short_run):
    out, m = short_run
    assert m == json.loads((out / "metrics.json").read_text())
    assert list(m["momentum_levels"]) == ["5", "20", "50"]
    for h, block in m["momentum_levels"].items():
        assert list(block) == ["1", "0.8"]
        assert block["0.8"]["model_h_cm"] == pytest.approx(0.8 * float(h))
    assert m["thesis"] == {}  # no published numbers exist for it
    z = np.load(out / "timeseries.npz")
    assert "pd_mpc@h50_model0.8/measured" in z.files and "pid@h5_model1/tau" in z.files


def test_exact_momentum_tracks_to_rounding_and_a_misestimate_does_not(short_run):
    _, m = short_run
    for h, block in m["momentum_levels"].items():
        exact, low = block["1"]["controllers"], block["0.8"]["controllers"]
        assert max(exact["pid"]["max_abs_error"]) < 1e-9, h
        assert min(low["pid"]["max_abs_error"]) > 1e-9, h  # 20 % low: no longer rounding
        # PD + MPC recovers part of it on every axis
        assert all(r > 0 for r in block["0.8"]["reduction_vs_pid"]["pd_mpc"]), h
    # a larger momentum misestimated by the same fraction costs more
    e = [max(m["momentum_levels"][h]["0.8"]["controllers"]["pid"]["max_abs_error"]) for h in ("5", "20", "50")]
    assert e[0] < e[1] < e[2]


def test_the_base_drifts_with_momentum(short_run):
    _, m = short_run
    turn = [m["momentum_levels"][h]["1"]["base_attitude_change_deg"] for h in ("5", "20", "50")]
    assert turn[0] < turn[1] < turn[2]  # a positive h turns the base the positive way


def test_report_section(short_run, tmp_path):
    out, _ = short_run
    (tmp_path / "s5").mkdir()
    for f in out.iterdir():
        (tmp_path / "s5" / f.name).write_bytes(f.read_bytes())
    text = write_report(tmp_path).read_text()
    assert "## Scenario 5: residual angular momentum (beyond the thesis)" in text
    assert "| 20 | 0.8 h |" in text and "not meaningful (both errors < 1e-09: rounding)" in text


def test_a_momentum_that_drives_the_path_into_a_singularity_is_refused():
    """The path-dependent workspace: towards (-2.2, 2.0) m the arm meets a dynamic singularity with
    h_CM = -50 kg m^2/s (and at 0), not with +50, where the base's drift takes it another way."""
    sc = load_scenario("s5")
    sc.base.trajectory.end = [-2.2, 2.0, 170.0]
    sc.momentum_levels = [50.0]
    assert s5.check(sc, plant="analytic")["50"] > 0.1
    sc.momentum_levels = [50.0, -50.0]
    with pytest.raises(ConfigError, match=r"momentum_levels: h_CM = -50 kg m\^2/s: the planned path meets a "
                                          r"dynamic singularity.* at t = .*predicted q = "):
        s5.check(sc, plant="analytic")
