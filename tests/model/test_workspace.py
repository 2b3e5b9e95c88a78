import numpy as np
import pytest

from ffsms_drake.model.kinematics import barycenter_link3, det_generalized_jacobian, j_star
from ffsms_drake.model.workspace import (
    barycenter_radius,
    in_pdw,
    j_star_coefficients,
    singular_q2,
    workspace,
)
from tests.helpers import random_parameters


def test_eq_2_41_coefficients_reproduce_j_star(rng):
    for _ in range(5):
        p = random_parameters(rng)
        for _ in range(40):
            q = rng.uniform(-np.pi, np.pi, 3)
            k0, k1, k2 = j_star_coefficients(p, q[0])
            assert j_star(p, q) == pytest.approx(k0 + k1 * np.sin(q[1]) + k2 * np.cos(q[1]), abs=1e-9)


def test_singular_curves_zero_det_and_sign_change(nominal):
    q1 = np.linspace(0.05, 2 * np.pi - 0.05, 40)
    crossings = 0
    for branch in singular_q2(nominal, q1):
        for a, b in zip(q1, branch):
            if not np.isfinite(b):
                continue
            q = np.array([a, b, 0.4])
            assert abs(det_generalized_jacobian(nominal, q)) < 1e-12
            lo = det_generalized_jacobian(nominal, q - [0, 1e-3, 0])
            hi = det_generalized_jacobian(nominal, q + [0, 1e-3, 0])
            if abs(lo) > 1e-9 and abs(hi) > 1e-9:
                assert np.sign(lo) != np.sign(hi)
                crossings += 1
    assert crossings > 20


def test_radius_is_distance_of_link3_barycenter(nominal, rng):
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, 3)
        th0 = rng.uniform(-np.pi, np.pi)
        assert barycenter_radius(nominal, q[0], q[1]) == pytest.approx(
            np.linalg.norm(barycenter_link3(nominal, q, th0)), rel=1e-12)


def test_pdw_annuli_bound_the_radii_on_the_singular_curves(nominal):
    ws = workspace(nominal)
    assert len(ws.pdw) == 2
    q1 = np.linspace(0, 2 * np.pi, 3001)
    for (lo, hi), branch in zip(ws.pdw, singular_q2(nominal, q1)):
        R = barycenter_radius(nominal, q1, branch)
        R = R[np.isfinite(R)]
        assert R.min() >= lo - 1e-9 and R.max() <= hi + 1e-9
        assert R.min() == pytest.approx(lo, abs=1e-5) and R.max() == pytest.approx(hi, abs=1e-5)
    # PIW and PDW partition the reachable radii
    pieces = sorted(list(ws.pdw) + ws.piw_intervals())
    assert pieces[0][0] == pytest.approx(ws.reach[0]) and max(h for _, h in pieces) == pytest.approx(ws.reach[1])


def test_in_pdw_of_known_configurations(nominal):
    ws = workspace(nominal)
    q_start = np.radians([45.0, 110.0, 40.0])
    R = barycenter_radius(nominal, q_start[0], q_start[1])
    assert in_pdw(nominal, q_start, ws) == bool(ws.in_pdw(R))
    # fully stretched (q2 = 0, q1 = 0) is a kinematic singularity, on the PDW boundary
    assert in_pdw(nominal, [0.0, 0.0, 0.0], ws)
    # a point on a singular curve is in the PDW by construction
    b = singular_q2(nominal, np.array([1.0]))[0][0]
    assert in_pdw(nominal, [1.0, b, 0.0], ws)
