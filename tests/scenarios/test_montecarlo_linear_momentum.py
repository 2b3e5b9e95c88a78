"""A robot sweep's full momentum (issue #27, item 4): ``--p-range`` draws the linear part of [h; P].

Sample i's P comes from a generator of its own ([seed, i, 2]): the Eq. (5-15) factors and the
--h-range draw stay those of the sweep without it; without --h-range the angular part is the
scenario's. The plant gets it, the controllers assume it (their scenario's model.momentum is
null), a resume with another --p-range is refused naming it, and the thesis arm's sweep refuses it.
"""

import numpy as np
import pytest

from ffsms_drake.cli import main
from ffsms_drake.scenarios import montecarlo as mc
from ffsms_drake.scenarios import sweep_sampling as ss

T = 0.2  # the machinery is checked here; the physics of momentum in tests/systems/test_reduced_plant.py
P_RANGE = (-20.0, 30.0)


def test_sample_momentum_with_a_linear_part():
    m = ss.sample_momentum(4, 9, (-2.0, 3.0), "spatial", P_RANGE)
    assert m[:3] == ss.sample_momentum(4, 9, (-2.0, 3.0), "spatial")[:3]  # the angular draw unchanged
    assert len(m) == 6 and all(P_RANGE[0] <= p <= P_RANGE[1] for p in m[3:]) and len(set(m[3:])) == 3
    own = ss.sample_momentum(4, 9, None, "spatial", P_RANGE, [1.0, 2.0, 3.0, 0.0, 0.0, 0.0])
    assert own[:3] == [1.0, 2.0, 3.0] and own[3:] == m[3:]  # the scenario's h, the same P draw
    planar = ss.sample_momentum(4, 9, (-2.0, 3.0), "planar", P_RANGE)
    assert len(planar) == 3 and planar[2] == ss.sample_momentum(4, 9, (-2.0, 3.0), "planar")[0]
    assert ss.sample_momentum(4, 9, None, "planar", P_RANGE, [7.0])[2] == 7.0
    assert ss.sample_momentum(4, 10, None, "planar", P_RANGE)[:2] != planar[:2]


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    out = tmp_path_factory.mktemp("p") / "sweep"
    mc.sweep(out, samples=2, seed=3, workers=1, t_final=T, robot_scenario="spatial7_joint", runs=["pd"],
             p_range=P_RANGE, report=True)
    return out


def test_the_plant_gets_the_full_momentum(swept, tmp_path):
    rows = {r["id"]: r for r in mc.load_rows(swept / mc.DB_NAME)}
    assert all(r["status"] == "ok" for r in rows.values())
    for i, r in rows.items():
        assert r["params"]["momentum"] == ss.sample_momentum(3, i, None, "spatial", P_RANGE, [])
    plain = tmp_path / "plain"
    mc.sweep(plain, samples=2, seed=3, workers=1, t_final=T, robot_scenario="spatial7_joint", runs=["pd"])
    base = {r["id"]: r for r in mc.load_rows(plain / mc.DB_NAME)}
    for i in rows:
        assert rows[i]["factors"] == base[i]["factors"]  # the same Eq. (5-15) factors
    # the base carries P, the controllers know it: the joint-space errors move only by rounding
    # (the reduced H* and b* do not depend on P), and the linear momentum is stated in the report
    a = np.array(rows[0]["metrics"]["pd"]["max_abs_error"])
    b = np.array(base[0]["metrics"]["pd"]["max_abs_error"])
    assert np.allclose(a, b, rtol=1e-6, atol=1e-12)
    assert "its linear momentum, each component uniform in [-20, 30] kg m/s" in (swept / "REPORT.md").read_text()


def test_resume_with_another_p_range_is_refused(swept, capsys):
    db = swept / mc.DB_NAME
    before = db.read_bytes()
    with pytest.raises(mc.SweepConfigError, match="--p-range -20 30 there, 0 1 requested"):
        mc.sweep(swept, samples=2, seed=3, workers=1, t_final=T, robot_scenario="spatial7_joint", runs=["pd"],
                 p_range=(0.0, 1.0), resume=True)
    assert db.read_bytes() == before
    assert mc.sweep(swept, samples=2, seed=3, workers=1, t_final=T, robot_scenario="spatial7_joint", runs=["pd"],
                    p_range=P_RANGE, resume=True)["ran"] == 0


@pytest.mark.parametrize("argv, fragment", [
    (["--p-range", "0", "1"], "--p-range needs --robot-scenario"),
    (["--robot-scenario", "spatial7_joint", "--p-range", "2", "1"], "--p-range LO HI needs LO <= HI"),
    (["--robot-scenario", "spatial7_joint", "--p-range", "0", "nan"], "--p-range LO HI must be finite"),
])
def test_bad_p_range_is_refused(tmp_path, capsys, argv, fragment):
    out = tmp_path / "x"
    assert main(["montecarlo", "--samples", "2", "--t-final", str(T), "--out", str(out), *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and fragment in err[0], err
    assert not out.exists()
