"""``ffsms-drake mpc-design`` and ``ffsms-drake msd``."""

import json
import re
import subprocess
import sys

import numpy as np
import pytest

from ffsms_drake.cli import main


def test_mpc_design_json_reproduces_eq_4_32(capsys):
    argv = ["mpc-design", "--omega-n", "7.532", "--zeta", "0.7", "--N", "10", "--Tp", "6",
            "--R", "1e-6", "--p", "auto", "--json"]
    assert main(argv) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["K_P"] == pytest.approx(56.7310, abs=5e-5)
    assert r["K_D"] == pytest.approx(10.5448, abs=5e-5)
    assert r["p"] == pytest.approx(5.5110, abs=5e-5)
    np.testing.assert_allclose(r["K_mpc"], [-153.99, -9.97, -1000.1], rtol=5e-4)
    # the printed poles are those of A - B K_mpc of Eq. (4-11)
    A = np.array([[0, 1, 0], [-r["K_P"], -r["K_D"], 0], [1, 0, 0]])
    B = np.array([[0], [-1], [0]])
    ref = np.sort_complex(np.linalg.eigvals(A - B @ np.array([r["K_mpc"]])))
    poles = np.sort_complex(np.array([complex(*z) for z in r["closed_loop_poles"]]))
    np.testing.assert_allclose(poles, ref, rtol=1e-9)
    np.testing.assert_allclose(poles, [-9.4157, -5.5497 - 8.6840j, -5.5497 + 8.6840j], atol=5e-4)


def test_mpc_design_with_gains_and_fixed_p(capsys):
    assert main(["mpc-design", "--kp", "56.73", "--kd", "10.54", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["p"] == pytest.approx(5.5102, abs=5e-5)  # the rounded gains (docs/thesis-notes.md Section 2)
    assert main(["mpc-design", "--p", "5", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["p"] == 5.0 and r["p_source"] == "given"


def test_mpc_design_text_output(capsys):
    assert main(["mpc-design"]) == 0
    out = capsys.readouterr().out
    assert "K_mpc = [-153.989, -9.97034, -1000.06]" in out
    assert re.search(r"p = 5\.511 1/s", out)
    assert "poles of A - B K_mpc" in out


@pytest.mark.parametrize("argv, name", [
    (["--zeta", "-1"], "--zeta"),
    (["--omega-n", "0"], "--omega-n"),
    (["--N", "0"], "--N"),
    (["--Tp", "-6"], "--Tp"),
    (["--R", "0"], "--R"),
    (["--R", "nan"], "--R"),
    (["--p", "fast"], "--p"),
    (["--p", "-2"], "--p"),
    (["--kp", "50"], "--kp and --kd"),
    (["--kp", "50", "--kd", "10", "--zeta", "0.7"], "--omega-n/--zeta or --kp/--kd"),
])
def test_bad_arguments_exit_2_naming_the_argument(capsys, argv, name):
    assert main(["mpc-design"] + argv) == 2
    err = capsys.readouterr().err
    assert name in err and "error" in err


def test_argparse_type_errors_exit_2():
    r = subprocess.run([sys.executable, "-m", "ffsms_drake.cli", "mpc-design", "--N", "ten"],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "--N" in r.stderr


def test_msd_command_writes_and_refuses_to_overwrite(tmp_path, capsys):
    out = tmp_path / "msd"
    assert main(["msd", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "K_mpc" in text and "constrained" in text
    assert (out / "metrics.json").exists() and (out / "fig_3_5_force.png").exists()
    before = (out / "metrics.json").stat().st_mtime_ns
    assert main(["msd", "--out", str(out)]) == 2
    assert "--force" in capsys.readouterr().err
    assert (out / "metrics.json").stat().st_mtime_ns == before


def test_msd_command_bad_config_exits_2(tmp_path, capsys):
    cfg = tmp_path / "c.yaml"
    cfg.write_text("Tp: -1.0\n")
    assert main(["msd", "--out", str(tmp_path / "o"), "--config", str(cfg)]) == 2
    assert "Tp" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
