import dataclasses
import math

import numpy as np
import pytest

from ffsms_drake.common.yaml_config import ConfigError
from ffsms_drake.model.barycentric import a_coefficients, abcd, inertia_coefficients
from ffsms_drake.model.parameters import FFSMSParameters, load_parameters
from tests.helpers import random_parameters


def test_nominal_is_table_5_1(nominal):
    assert nominal.m == (600.0, 40.0, 40.0, 20.0)
    assert nominal.I == (500.0, 20.0, 20.0, 15.0)
    assert nominal.l == (1.0, 1.0, 0.25)
    assert nominal.r == (1.4, 1.0, 1.0, 0.25)
    assert nominal.M == 700.0


def test_barycentric_constants_match_reading_notes(nominal):
    a, b, c, d = abcd(nominal)
    assert (a, b, c, d) == pytest.approx((1.2, 1.771429, 1.885714, 0.492857), abs=1e-6)


def test_barycentric_alpha_equals_closed_forms_of_eq_2_30(rng):
    for _ in range(10):
        p = random_parameters(rng)
        alpha = inertia_coefficients(p)
        A = a_coefficients(p)
        for i in range(4):
            for j in range(i, 4):
                assert alpha[i, j] == pytest.approx(A[f"a{i}{j}"], rel=1e-12)
        assert np.allclose(alpha, alpha.T)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(m=(600, -1.0, 40, 20)), r"m\[1\] must be > 0, got -1.0"),
        (dict(m=(600, 40, 0.0, 20)), r"m\[2\] must be > 0, got 0.0"),
        (dict(I=(500, 20, float("nan"), 15)), r"I\[2\] must be finite"),
        (dict(l=(1.0, 1.0)), r"l must have 3 entries, got 2"),
        (dict(r=(1.4, 1, 1, float("inf"))), r"r\[3\] must be finite"),
        (dict(m=(600, "a", 40, 20)), r"m\[1\] must be a number"),
        (dict(m=600.0), r"m must be a sequence of 4 numbers"),
    ],
)
def test_invalid_parameters_name_the_field(kwargs, message):
    base = FFSMSParameters.nominal().as_dict()
    base.update(kwargs)
    with pytest.raises(ValueError, match=message):
        FFSMSParameters(**base)


def test_captured_object_eqs_5_18_to_5_20(nominal):
    p = nominal.with_captured_object(200.0, 100.0, 0.8)
    l3p = (20 * 0.25 + 200 * (0.25 + 0.8)) / 220
    r3p = 0.8 + 0.25 - l3p
    assert p.m[3] == pytest.approx(220.0)
    assert p.l[2] == pytest.approx(l3p)
    assert p.r[3] == pytest.approx(r3p)
    assert p.I[3] == pytest.approx(15 + 100 + 20 * (l3p - 0.25) ** 2 + 200 * r3p**2)
    assert p.m[:3] == nominal.m[:3] and p.l[:2] == nominal.l[:2]
    # Steiner: the merged body's inertia about its CM equals the sum of both bodies' about it.
    assert p.I[3] == pytest.approx(15 + 20 * (l3p - 0.25) ** 2 + 100 + 200 * (0.25 + 0.8 - l3p) ** 2)
    with pytest.raises(ValueError, match="m_s must be"):
        nominal.with_captured_object(-1.0, 100.0, 0.8)


def test_perturbed_scales_inertia_with_mass(nominal):
    p = nominal.perturbed(m_scale=(0.8, 1.05, 0.95, 1.0), l_scale=(1.05, 1, 1), r_scale=(1, 1, 0.95, 1))
    assert p.m[0] == pytest.approx(480.0) and p.I[0] == pytest.approx(400.0)
    assert p.I[1] == pytest.approx(21.0) and p.I[2] == pytest.approx(19.0)
    assert p.l[0] == pytest.approx(1.05) and p.r[2] == pytest.approx(0.95)
    q = nominal.scaled_inertias_to((540.9, 39.81, 41.80, 20.98))
    assert q.I[3] / q.m[3] == pytest.approx(15.0 / 20.0)


def test_yaml_round_trip(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text("m: [500, 40, 40, 20]\nI: [400, 20, 20, 15]\n")
    p = load_parameters(f)
    assert p.m[0] == 500.0 and p.I[0] == 400.0
    assert p.l == FFSMSParameters.nominal().l  # absent keys keep nominal values


@pytest.mark.parametrize(
    "text, message",
    [
        ("mass: [1, 2, 3, 4]\n", r"unknown key 'mass'"),
        ("m: [600, -1, 40, 20]\n", r"m\[1\] must be > 0, got -1.0"),
        ("m: [600, .nan, 40, 20]\n", r"m\[1\] must be a number"),
        ("m: [600, .inf, 40, 20]\n", r"m\[1\] must be finite"),
        ("m: [600, abc, 40, 20]\n", r"m\[1\] must be a number"),
        ("m: 600\n", r"m must be a list"),
        ("l: [1, 1]\n", r"l must have 3 entries"),
    ],
)
def test_bad_yaml_names_the_key(tmp_path, text, message):
    f = tmp_path / "p.yaml"
    f.write_text(text)
    with pytest.raises(ConfigError, match=message):
        load_parameters(f)


def test_missing_file_is_reported(tmp_path):
    with pytest.raises(ConfigError, match="does not exist"):
        load_parameters(tmp_path / "nope.yaml")


def test_parameters_are_hashable_and_frozen(nominal):
    assert hash(nominal) == hash(FFSMSParameters.nominal())
    with pytest.raises(dataclasses.FrozenInstanceError):
        nominal.m = (1, 2, 3, 4)
    assert math.isclose(sum(nominal.m), nominal.M)
