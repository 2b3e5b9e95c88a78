import json

import numpy as np
import pytest

from ffsms_drake.cli import main
from ffsms_drake.scenarios.example import closed_loop_poles, run
from ffsms_drake.scenarios.scenario import load_scenario


def test_example_scenario_writes_metrics_figures_and_logs(tmp_path):
    out = tmp_path / "example"
    m = run(out, plant="analytic", t_final=1.0)
    assert set(m["controllers"]) == {"pid", "pd_mpc"}
    for c in m["controllers"].values():
        assert len(c["max_abs_error"]) == 3 and max(c["max_abs_error"]) < 1e-6
    assert m["controllers"]["pd_mpc"]["qp"]["solves"] == 0  # unconstrained
    on_disk = json.loads((out / "metrics.json").read_text())
    assert on_disk["controllers"].keys() == m["controllers"].keys()
    pngs = sorted(p.name for p in out.glob("*.png"))
    assert {"fig_4_10_motion.png", "fig_4_14_poles.png", "fig_4_12a_errors_pd_mpc.png",
            "fig_4_13b_torques_pid.png"} <= set(pngs)
    assert all((out / p).stat().st_size > 10_000 for p in pngs)
    ts = np.load(out / "timeseries.npz")
    assert ts["pid/t"][-1] == pytest.approx(1.0) and ts["pd_mpc/tau"].shape[1] == 3
    # an existing folder is not overwritten without force, and nothing is left half-written
    with pytest.raises(FileExistsError, match="--force"):
        run(out, plant="analytic", t_final=1.0)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_figure_4_14_poles():
    design, poles = closed_loop_poles()
    mpc = np.sort_complex(poles["PD + MPC (A - B K_mpc)"])
    assert np.allclose(design.K[0], [-153.99, -9.97, -1000.1], rtol=5e-4)
    assert np.all(mpc.real < 0)
    pid = np.sort_complex(poles["PID (s^3 + K_D s^2 + K_P s + K_I)"])
    assert pid.real.max() == pytest.approx(-0.7 * 7.532, rel=1e-9)


def test_run_cli_bad_input_writes_nothing(tmp_path, capsys):
    assert main(["run", "nope", "--out", str(tmp_path / "x")]) == 2
    assert "unknown scenario 'nope'" in capsys.readouterr().err
    assert main(["run", "example", "--out", str(tmp_path / "y"), "--t-final", "-1"]) == 2
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()


def test_scenario_file_bad_key(tmp_path):
    f = tmp_path / "bad.yaml"
    f.write_text("name: bad\nbase: {plant: multibody, trajectori: {}}\ncontrollers: {pid: {kind: pid}}\n")
    with pytest.raises(ValueError, match="unknown key 'base.trajectori'"):
        load_scenario(f)
