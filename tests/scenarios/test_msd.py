"""Mass-damper-spring example of Section 3.4 (scenarios/msd.py)."""

import json

import numpy as np
import pytest
from pydrake.systems.primitives import LinearSystem

from ffsms_drake.common.io import OutputExistsError
from ffsms_drake.common.yaml_config import ConfigError
from ffsms_drake.scenarios import msd

DT = 1.0 / 1024.0


@pytest.fixture(scope="module")
def cfg():
    return msd.load_config()


@pytest.fixture(scope="module")
def unconstrained(cfg):
    return msd.simulate(constrained=False, config=cfg)


@pytest.fixture(scope="module")
def constrained(cfg):
    # logged 8 times per sample so that a crossing between samples would show
    return msd.simulate(constrained=True, config=cfg, log_period=DT / 8)


def test_config_is_the_section_3_4_data(cfg):
    assert (cfg.mass, cfg.damping, cfg.stiffness) == (10.0, 5.0, 5.0)
    assert (cfg.x_d, cfg.x_max, cfg.R, cfg.N, cfg.Tp) == (1.0, 1.081, 1e-6, 10, 10.0)
    assert cfg.dt == DT and cfg.p is None and cfg.barrier_time == 0.01


def test_unknown_yaml_key_is_rejected(tmp_path):
    f = tmp_path / "c.yaml"
    f.write_text("mass: 10.0\nspring: 3.0\n")
    with pytest.raises(ConfigError, match="unknown key 'spring'; allowed keys: N, R, Tp"):
        msd.load_config(f)


@pytest.mark.parametrize("text, message", [
    ("mass: -1.0\n", "mass must be a finite number > 0"),
    ("damping: -0.5\n", "damping must be a finite number >= 0"),
    ("u_max: 0.0\n", "u_max must be null or a finite number > 0"),
    ("N: 0\n", "N must be >= 1"),
    ("dt: one\n", "dt must be a number"),
])
def test_values_out_of_their_domain_are_named(tmp_path, text, message):
    f = tmp_path / "c.yaml"
    f.write_text(text)
    with pytest.raises(ConfigError, match=message):
        msd.load_config(f)


def test_diagram_is_a_linear_plant_and_the_sampled_mpc(cfg):
    diagram, h = msd.build_diagram(cfg, constrained=False)
    assert isinstance(h["plant"], LinearSystem)
    np.testing.assert_array_equal(h["plant"].A(), [[0.0, 1.0], [-0.5, -0.5]])  # Eq. (3-53)
    np.testing.assert_array_equal(h["plant"].B(), [[0.0], [0.1]])
    assert h["mpc"].dt == DT and h["mpc"].schedule is None
    d = h["mpc"].designs[0]
    np.testing.assert_allclose(d.K[0], [410.07, 86.00, 960.12], rtol=5e-4)
    assert d.p[0] == pytest.approx(2.3075, abs=5e-5)


def test_continuous_time_reference_peak_is_1_087_at_1_07_s(cfg):
    t, x = msd.continuous_peak(cfg)
    assert x == pytest.approx(1.087, abs=5e-4)
    assert t == pytest.approx(1.07, abs=5e-3)


def test_unconstrained_run_peaks_near_1_08(cfg, unconstrained):
    r = unconstrained
    i = int(np.argmax(r.x))
    t_c, x_c = msd.continuous_peak(cfg)
    # the sampled loop (e'' from a backward difference, u held) peaks a little lower
    assert 1.08 < r.x[i] < x_c
    assert r.x[i] == pytest.approx(x_c, abs=1e-3)
    assert r.t[i] == pytest.approx(t_c, abs=0.01)
    assert abs(r.x[-1] - cfg.x_d) < 1e-6
    assert r.qp_stats["solves"] == 0


def test_constrained_run_respects_the_limit_and_returns(cfg, unconstrained, constrained):
    r = constrained
    assert r.x.max() <= cfg.x_max + 1e-4
    assert r.x.max() <= cfg.x_max  # in fact without using the tolerance
    assert r.x.max() > cfg.x_max - 2e-3  # and it does go up to the limit
    late = r.t > 8.0
    assert np.abs(r.x[late] - cfg.x_d).max() < 1e-6
    # the force plummets when the position approaches the limit (Figure 3-5)
    j = int(np.argmin(r.u))
    assert r.u[j] < unconstrained.u.min() - 20.0
    assert 0.9 < r.t_u[j] < 1.1
    s = r.qp_stats
    assert s["solves"] > 0 and s["nonconverged"] == 0 and s["fallbacks"] == 0


def test_the_thesis_chain_taken_literally_diverges_here(cfg):
    # barrier_time=None: the chain of Eqs. (3-48)-(3-49) over dt = 1/1024 s; see
    # ffsms_drake/mpc_constraints.py. It meets the limit with a one-sample kick
    # that nothing undoes.
    lit = msd.MsdConfig(**{**cfg.__dict__, "barrier_time": None})
    r = msd.simulate(constrained=True, config=lit, t_final=1.5)
    assert r.u.min() < -1000.0
    assert r.x.min() < -1.0


def test_run_writes_figures_and_metrics(tmp_path, cfg):
    out = tmp_path / "msd"
    m = msd.run(out, config=cfg)
    assert sorted(p.name for p in out.iterdir()) == [
        "fig_3_4_position_error.png", "fig_3_5_force.png", "metrics.json"
    ]
    for name in ("fig_3_4_position_error.png", "fig_3_5_force.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    saved = json.loads((out / "metrics.json").read_text())
    assert saved == json.loads(json.dumps(m))
    assert saved["constrained"]["x_max_m"] <= 1.081
    assert saved["unconstrained"]["x_max_m"] == pytest.approx(1.0866, abs=5e-4)
    np.testing.assert_allclose(saved["K_mpc"], [410.07, 86.00, 960.12], rtol=5e-4)
    with pytest.raises(OutputExistsError):
        msd.run(out, config=cfg)
