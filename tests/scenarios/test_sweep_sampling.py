"""The sample models of a sweep: a robot's Eq. (5-15) factors, its Saltelli design, its momentum."""

import numpy as np
import pytest

from ffsms_drake.analysis.sampling import sample_h_cm
from ffsms_drake.scenarios import sweep_sampling as ss
from ffsms_drake.scenarios.robot import scenario_path


def _body_names(name):
    return ss.robot_scenario(str(scenario_path(name).resolve()))[1].body_names


@pytest.mark.parametrize("name", ["planar4_cartesian", "spatial7_joint"])
def test_factors_are_inside_the_eq_5_15_bands_base_first(name):
    bodies = _body_names(name)
    F = np.array([list(ss.robot_factors(bodies, 11, i).values()) for i in range(2000)])
    assert list(ss.robot_factors(bodies, 11, 0)) == list(bodies)  # {link: factor}, base first
    lo, hi = F.min(axis=0), F.max(axis=0)
    assert lo[0] >= 0.80 and hi[0] <= 1.05 and lo[0] < 0.81 and hi[0] > 1.04  # uniform over the base's band
    assert np.all(lo[1:] >= 0.95) and np.all(hi[1:] <= 1.05)
    assert np.all(lo[1:] < 0.955) and np.all(hi[1:] > 1.045)
    assert F[:, 0].mean() == pytest.approx(0.925, abs=0.01) and np.allclose(F[:, 1:].mean(axis=0), 1.0, atol=0.005)


def test_factors_depend_only_on_seed_and_index():
    bodies = _body_names("planar4_cartesian")
    a = ss.robot_factors(bodies, 5, 7)
    for i in range(20):  # drawing others first changes nothing
        ss.robot_factors(bodies, 5, i)
    assert ss.robot_factors(bodies, 5, 7) == a
    assert ss.robot_factors(tuple(bodies), np.int64(5), 7) == a
    assert ss.robot_factors(bodies, 5, 8) != a and ss.robot_factors(bodies, 6, 7) != a
    # the generator of analysis.sampling's rule: numpy.random.default_rng([seed, index])
    u = np.random.default_rng([5, 7]).random(len(bodies))
    assert a[bodies[0]] == pytest.approx(0.80 + 0.25 * u[0], rel=0, abs=1e-15)
    assert [a[b] for b in bodies[1:]] == pytest.approx(list(0.95 + 0.10 * u[1:]), rel=0, abs=1e-15)
    with pytest.raises(ValueError, match="index must be >= 0"):
        ss.robot_factors(bodies, 5, -1)


def test_the_robot_saltelli_design_spans_the_bands_and_is_seeded():
    pytest.importorskip("SALib")
    bodies = _body_names("planar4_joint")
    X = ss.robot_saltelli_factors(bodies, 1, 8)
    assert X.shape == (8 * (2 * len(bodies) + 2), len(bodies))
    assert X[:, 0].min() >= 0.80 and X[:, 0].max() <= 1.05 and X[:, 0].min() < 0.9
    assert X[:, 1:].min() >= 0.95 and X[:, 1:].max() <= 1.05
    assert np.array_equal(X, ss.robot_saltelli_factors(list(bodies), 1, 8))
    assert not np.array_equal(X, ss.robot_saltelli_factors(bodies, 2, 8))
    with pytest.raises(ValueError, match="power of 2"):
        ss.robot_saltelli_factors(bodies, 1, 6)


def test_momentum_planar_is_the_thesis_draw_spatial_the_angular_part():
    assert ss.sample_momentum(4, 9, (-2.0, 3.0), "planar") == [sample_h_cm(4, 9, (-2.0, 3.0))]
    m = ss.sample_momentum(4, 9, (-2.0, 3.0), "spatial")
    assert len(m) == 6 and m[3:] == [0.0, 0.0, 0.0] and all(-2.0 <= h <= 3.0 for h in m[:3])
    assert m[0] == sample_h_cm(4, 9, (-2.0, 3.0))  # the same generator [seed, index, 1]
    assert len(set(m[:3])) == 3 and m != ss.sample_momentum(4, 10, (-2.0, 3.0), "spatial")
    assert ss.model_momentum(1.5, "planar") == [1.5]
    assert ss.model_momentum(1.5, "spatial") == [1.5, 1.5, 1.5, 0.0, 0.0, 0.0]
    assert ss.model_momentum(None, "spatial") is None


def test_a_robot_sample_configures_the_side_it_perturbs():
    path = str(scenario_path("planar4_joint").resolve())
    task = {"id": 3, "seed": 2, "scenario": path, "runs": ["pid", "pd_mpc"], "t_final": 0.5, "perturb": "plant",
            "h_range": [1.0, 2.0], "model_h": 0.5}
    _, cfgs, factors, params = ss.robot_sample(task)
    expected = ss.robot_factors(_body_names("planar4_joint"), 2, 3)
    assert list(cfgs) == ["pid", "pd_mpc"] and factors == list(expected.values())
    for cfg in cfgs.values():
        assert cfg.robot.inertia_factors == expected and cfg.model.inertia_factors == {}
        assert cfg.momentum == params["momentum"] == [sample_h_cm(2, 3, (1.0, 2.0))]
        assert cfg.model.momentum == [0.5] and cfg.t_final == 0.5
    _, cfgs, _, _ = ss.robot_sample(task | {"perturb": "model", "h_range": None, "model_h": None})
    assert cfgs["pid"].model.inertia_factors == expected and cfgs["pid"].robot.inertia_factors == {}
    assert cfgs["pid"].momentum == [] and cfgs["pid"].model.momentum is None  # the scenario's own
