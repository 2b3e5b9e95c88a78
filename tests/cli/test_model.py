import json
import subprocess
import sys

import pytest

from ffsms_drake.cli import main


def test_model_json(capsys):
    assert main(["model", "--q", "45", "110", "40", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["pose"]["x_E_m"] == pytest.approx(0.2675, abs=1e-4)
    assert r["pose"]["y_E_m"] == pytest.approx(1.9220, abs=1e-4)
    assert r["pose"]["theta_E_deg"] == pytest.approx(195.0, abs=1e-9)
    assert len(r["H"]) == 3 and len(r["J_star"]) == 3
    assert r["det_J_star"] == pytest.approx(1.78843, rel=1e-5)
    assert r["in_pdw"] is False


def test_model_text_mentions_every_quantity(capsys):
    assert main(["model", "--q", "45", "110", "40", "--theta0", "10"]) == 0
    out = capsys.readouterr().out
    for word in ("x_E", "H =", "J* =", "det J*", "0D =", "0Dq", "PIW"):
        assert word in out


def test_model_with_params_file(tmp_path, capsys):
    f = tmp_path / "p.yaml"
    f.write_text("m: [500, 40, 40, 20]\n")
    assert main(["model", "--q", "45", "110", "40", "--params", str(f), "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["abcd_m"][0] == pytest.approx(500 * 1.4 / 600)


@pytest.mark.parametrize("text, message", [
    ("m: [600, -1, 40, 20]\n", r"m\[1\] must be > 0, got -1.0"),
    ("mass: 3\n", r"unknown key 'mass'"),
    ("m: [600, x, 40, 20]\n", r"m\[1\] must be a number"),
])
def test_bad_params_exit_2_and_name_the_field(tmp_path, capsys, text, message):
    f = tmp_path / "p.yaml"
    f.write_text(text)
    before = sorted(tmp_path.iterdir())
    assert main(["model", "--q", "45", "110", "40", "--params", str(f)]) == 2
    err = capsys.readouterr().err
    assert pytest.importorskip("re").search(message, err)
    assert sorted(tmp_path.iterdir()) == before  # nothing written


def test_console_entry_point_exit_status():
    r = subprocess.run([sys.executable, "-m", "ffsms_drake.cli", "model", "--q", "1", "2"],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "--q" in r.stderr


def test_version_and_help(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0 and "ffsms-drake 0.1.0" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    for cmd in ("model", "mpc-design", "run", "report", "workspace", "montecarlo"):
        assert cmd in out
