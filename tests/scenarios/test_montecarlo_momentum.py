"""Monte-Carlo with a misestimated angular momentum (issue #18, item 1): ``--h-range`` / ``--model-h``.

Without --h-range the samples are bit for bit those of the sweep before the option existed; with
it, sample i's plant h_CM comes from its own generator (seed, i), its factors are unchanged, and it
runs alone (ensembles run h_CM = 0 only). Bad options and a resume with other h settings are refused.
"""

import json
import shutil
import sqlite3

import numpy as np
import pytest

from ffsms_drake.analysis.sampling import sample_factors, sample_h_cm
from ffsms_drake.cli import main
from ffsms_drake.scenarios import montecarlo as mc
from ffsms_drake.scenarios.montecarlo_report import export_csv
from ffsms_drake.scenarios.sweep_executor import runs_alone

T = 0.3  # short horizon: the machinery is checked here, the physics elsewhere
SEED = 0
H_RANGE = (0.0, 50.0)

# max|e| (x, y, theta) of samples 0-2 of `ffsms-drake montecarlo --samples 3 --seed 0 --t-final 0.3
# --workers 1`, run with the code before --h-range existed (the pin of "nothing changed without it")
BEFORE = {
    0: ([1.6626370681449565e-05, 3.0264935386714598e-06, 5.5181133280512995e-06],
        [1.1614228243306268e-05, 2.103488681237664e-06, 3.843897175670463e-06]),
    1: ([1.1692573079868929e-05, 1.953279779920436e-06, 7.5501357317264706e-06],
        [8.220703154704356e-06, 1.38807522187534e-06, 5.330463165087451e-06]),
    2: ([1.9439889362038443e-05, 2.3980406125279075e-06, 4.6507877544677e-06],
        [1.3576443377849579e-05, 1.6606484696257695e-06, 3.2407545180745956e-06]),
}


def _rows(out):
    return {r["id"]: r for r in mc.load_rows(out / mc.DB_NAME)}


@pytest.fixture(scope="module")
def plain(tmp_path_factory):
    """A 3-sample sweep without --h-range (ensembles, as before)."""
    out = tmp_path_factory.mktemp("mc_plain")
    s = mc.sweep(out, samples=3, seed=SEED, workers=1, t_final=T)
    assert s["ok"] == 3
    return out


@pytest.fixture(scope="module")
def with_h(tmp_path_factory):
    """The same sweep with the plant's h_CM uniform in H_RANGE, and its report."""
    out = tmp_path_factory.mktemp("mc_h")
    s = mc.sweep(out, samples=3, seed=SEED, workers=1, t_final=T, h_range=H_RANGE, report=True)
    assert s["ok"] == 3
    return out


def test_without_h_range_samples_are_unchanged(plain):
    rows = _rows(plain)
    for i, (pid, pd_mpc) in BEFORE.items():
        r = rows[i]
        assert r["factors"] == sample_factors(SEED, i).tolist()
        assert "h_cm" not in r["params"]  # the row is stored as before
        assert r["metrics"]["pid"]["max_abs_error"] == pytest.approx(pid, rel=1e-9, abs=0)
        assert r["metrics"]["pd_mpc"]["max_abs_error"] == pytest.approx(pd_mpc, rel=1e-9, abs=0)
        # the task of the code before --h-range (no h keys), run alone: the very same row
        old = mc.run_sample({"id": i, "seed": SEED, "perturb": "plant", "plant": "analytic", "t_final": T})
        assert (old["factors"], old["params"], old["metrics"]) == (r["factors"], r["params"], r["metrics"])
    meta = mc.load_meta(plain / mc.DB_NAME)
    assert meta["h_range"] is None and meta["model_h"] == 0.0


def test_h_is_seeded_by_seed_and_index_only():
    h = sample_h_cm(3, 5, H_RANGE)
    assert h == sample_h_cm(3, 5, H_RANGE) and H_RANGE[0] <= h <= H_RANGE[1]
    assert h != sample_h_cm(3, 6, H_RANGE) and h != sample_h_cm(4, 5, H_RANGE)
    assert sample_h_cm(3, 5, (0.0, 1.0)) * 50.0 == pytest.approx(h, rel=1e-15)
    assert sample_h_cm(3, 5, (7.0, 7.0)) == 7.0
    hs = np.array([sample_h_cm(0, i, (-2.0, 2.0)) for i in range(400)])
    assert hs.min() >= -2.0 and hs.max() <= 2.0 and abs(hs.mean()) < 0.2


def test_samples_with_h_run_alone():
    base = {"id": 1, "seed": 0, "plant": "analytic"}
    assert not runs_alone(base)
    assert not runs_alone(base | {"h_range": None, "model_h": 0.0})
    assert not runs_alone(base | {"h_range": [0.0, 0.0], "model_h": 0.0})  # h_CM = 0: an ensemble runs it
    assert runs_alone(base | {"h_range": [0.0, 50.0], "model_h": 0.0})
    assert runs_alone(base | {"h_range": None, "model_h": 3.0})


def test_h_range_perturbs_the_plant_only(plain, with_h):
    rows, ref = _rows(with_h), _rows(plain)
    for i in range(3):
        r = rows[i]
        h = r["params"]["h_cm"]
        assert H_RANGE[0] <= h <= H_RANGE[1] and h == sample_h_cm(SEED, i, H_RANGE)
        assert r["factors"] == ref[i]["factors"]  # the factors do not depend on --h-range
        assert {k: v for k, v in r["params"].items() if k != "h_cm"} == ref[i]["params"]
        for run in mc.RUNS:
            assert r["metrics"][run]["max_abs_error"] != ref[i]["metrics"][run]["max_abs_error"]
    assert len({rows[i]["params"]["h_cm"] for i in rows}) == 3
    meta = mc.load_meta(with_h / mc.DB_NAME)
    assert meta["h_range"] == list(H_RANGE) and meta["model_h"] == 0.0
    again = mc.rerun_sample(with_h, 1)  # re-run alone from the store's id, seed and h settings
    assert again["params"] == rows[1]["params"] and again["metrics"] == rows[1]["metrics"]


def test_report_states_the_momentum(with_h, plain):
    report = (with_h / "REPORT.md").read_text()
    assert "uniform in [0, 50] kg m^2/s" in report and "assumes h = 0" in report
    assert "fig_h_cm_errors.png" in report and (with_h / "fig_h_cm_errors.png").stat().st_size > 0
    analysis = json.loads((with_h / "analysis.json").read_text())
    assert analysis["h_cm"]["range"] == list(H_RANGE) and set(analysis["h_cm"]["pearson_max_error"]) == set(mc.RUNS)
    header, *lines = (with_h / "samples.csv").read_text().splitlines()
    col = header.split(",").index("h_cm")
    rows = _rows(with_h)
    assert [float(line.split(",")[col]) for line in lines] == [rows[i]["params"]["h_cm"] for i in range(3)]
    csv = export_csv(plain, path=plain / "plain.csv").read_text()
    assert "h_cm" not in csv.splitlines()[0]


@pytest.mark.parametrize("argv, flag", [
    (["--h-range", "5", "1"], "--h-range"),
    (["--h-range", "nan", "1"], "--h-range"),
    (["--h-range", "0", "inf"], "--h-range"),
    (["--model-h", "nan"], "--model-h"),
    (["--model-h=-inf", "--h-range", "0", "1"], "--model-h"),
    (["--h-range", "0", "1", "--method", "sobol", "--samples", "2"], "--h-range"),
])
def test_bad_h_options_are_refused(tmp_path, capsys, argv, flag):
    out = tmp_path / "x"
    assert main(["montecarlo", "--samples", "3", "--t-final", str(T), "--out", str(out), *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and flag in err[0], err
    assert not out.exists()  # nothing written


def test_resume_with_other_h_settings_is_refused(tmp_path, capsys, plain, with_h):
    for src, kwargs, flag in ((with_h, {}, "--h-range"), (with_h, {"h_range": (0.0, 10.0)}, "--h-range"),
                              (with_h, {"h_range": H_RANGE, "model_h": 2.0}, "--model-h"),
                              (plain, {"h_range": H_RANGE}, "--h-range")):
        db = src / mc.DB_NAME
        before = db.read_bytes()
        with pytest.raises(mc.SweepConfigError, match=flag) as e:
            mc.sweep(src, samples=3, seed=SEED, t_final=T, resume=True, **kwargs)
        assert "\n" not in str(e.value) and db.read_bytes() == before
    argv = ["montecarlo", "--samples", "3", "--seed", str(SEED), "--t-final", str(T), "--out", str(with_h),
            "--resume", "--h-range", "0", "10"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--h-range 0 50 there, 0 10 requested" in err[0], err
    # the same settings resume (nothing left to run); a store from before the option reads as h = 0
    assert mc.sweep(with_h, samples=3, seed=SEED, t_final=T, resume=True, h_range=H_RANGE)["ran"] == 0
    old = tmp_path / "old"
    shutil.copytree(plain, old)
    con = sqlite3.connect(str(old / mc.DB_NAME))
    con.execute("DELETE FROM meta WHERE key IN ('h_range', 'model_h')")
    con.commit()
    con.close()
    assert mc.load_meta(old / mc.DB_NAME)["h_range"] is None
    assert mc.sweep(old, samples=3, seed=SEED, t_final=T, resume=True)["ran"] == 0
