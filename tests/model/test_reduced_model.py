"""The scalar hot path (ReducedModel) against the array forms and the Christoffel references."""

import numpy as np
import pytest
from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff

from ffsms_drake.model.dynamics import coriolis_matrix, coriolis_times, reduced_terms
from ffsms_drake.model.kinematics import generalized_jacobian
from ffsms_drake.model.parameters import FFSMSParameters
from ffsms_drake.model.reduced_model import ReducedModel
from tests.helpers import random_parameters, thesis_multibody


def _cases(rng, n=20):
    for _ in range(n):
        p = random_parameters(rng)
        yield p, rng.uniform(-3, 3, 3), rng.normal(size=3), rng.normal(size=3)


def test_rejects_non_parameters():
    with pytest.raises(TypeError, match="params must be FFSMSParameters"):
        ReducedModel({"m": 1})


def test_H_and_bias_equal_the_multibody_plant(rng):
    """H (Eq. (2-57)) and C* q' + g_h (Eq. (2-56)), with and without momentum, against
    MultibodyPlant on the thesis arm's URDF; at h_CM = 0 the bias is also the Christoffel
    product of the analytic dH/dq (another formula than the Euler-Lagrange sines)."""
    for p, q, qd, _ in _cases(rng, 10):
        m, mbp = ReducedModel(p), thesis_multibody(p)
        for h in (0.0, 2.5):
            (H11, H12, H13, H22, H23, H33), b, th0d = m.bias(q.tolist(), qd.tolist(), h)
            H = np.array([[H11, H12, H13], [H12, H22, H23], [H13, H23, H33]])
            assert np.allclose(H, mbp.H_star(q), rtol=1e-12, atol=1e-12 * np.abs(H).max())
            assert np.allclose(b, mbp.reduced_bias(q, qd, h), rtol=1e-10, atol=1e-11)
            assert th0d == pytest.approx(mbp.base_velocity(q, qd, h)[2], rel=1e-12, abs=1e-14)
        assert np.allclose(m.bias(q.tolist(), qd.tolist())[1], coriolis_times(reduced_terms(p, q)[1], qd, qd),
                           rtol=1e-10, atol=1e-11)


def test_coriolis_times_any_vector_equals_christoffel_product(rng):
    """C*(q, q') v by polarization of the bias equals the Christoffel matrix times v."""
    for p, q, qd, v in _cases(rng):
        got = ReducedModel(p).coriolis_times(q.tolist(), qd.tolist(), v.tolist())
        ref = coriolis_times(reduced_terms(p, q)[1], qd, v)
        assert np.allclose(got, ref, rtol=1e-10, atol=1e-11)
        assert np.allclose(got, coriolis_matrix(p, q, qd) @ v, rtol=1e-10, atol=1e-11)


def test_jacobian_star_and_its_rate_match_autodiff(rng):
    for p, q, qd, _ in _cases(rng):
        Js, Jd, det = ReducedModel(p).jacobian_star_and_dot(q.tolist(), qd.tolist())
        Js, Jd = np.array(Js).reshape(3, 3), np.array(Jd).reshape(3, 3)
        assert np.allclose(Js, thesis_multibody(p).J_star(q, expressed_in="base"), atol=1e-13)
        assert det == pytest.approx(np.linalg.det(Js), abs=1e-12)
        # dJ*/dt along q' by AutoDiffXd of the array form, seeded with q'
        J_ad = generalized_jacobian(p, InitializeAutoDiff(q, qd[:, None]).ravel())
        Jd_ad = np.array([[ExtractGradient(np.array([x]))[0, 0] for x in row] for row in J_ad])
        assert np.allclose(Jd, Jd_ad, atol=1e-11)


def test_memo_never_returns_another_states_terms(rng):
    """Interleaved states (as two plants sharing a model would give) equal fresh evaluations."""
    p = FFSMSParameters.nominal()
    shared = ReducedModel(p)
    for _, q, qd, tau in _cases(rng, 10):
        for h in (0.0, 1.5):
            got = shared.rates(q.tolist(), qd.tolist(), tau.tolist(), h)
            assert got == ReducedModel(p).rates(q.tolist(), qd.tolist(), tau.tolist(), h)
            assert shared.measured(0.2, q.tolist(), qd.tolist(), h) == ReducedModel(p).measured(
                0.2, q.tolist(), qd.tolist(), h)


def test_array_memo_does_not_alias_its_callers_arrays(nominal):
    """An ensemble caller that changes its arrays in place must not get the old state's terms."""
    m = ReducedModel.stack([nominal, nominal])
    q, qd = np.full((3, 2), 0.3), np.zeros((3, 2))
    before = m.bias(list(q), list(qd))[0][0].copy()
    q += 0.5
    after = m.bias(list(q), list(qd))[0][0]
    assert np.array_equal(after, ReducedModel.stack([nominal, nominal]).bias(list(q), list(qd))[0][0])
    assert not np.array_equal(after, before)
    with pytest.raises(ValueError):  # what the memo hands out is read-only
        m.bias(list(q), list(qd))[1][0][0] = 1.0


def test_memo_serves_float_and_array_calls_in_any_order(nominal, rng):
    """An array call (a post-hoc torque series) between float calls neither breaks nor leaks into them."""
    shared = ReducedModel(nominal)
    q, qd = rng.uniform(-1, 1, (2, 3))
    qs, qds = rng.uniform(-1, 1, (2, 3, 5))
    first = shared.bias(q.tolist(), qd.tolist())
    arrays = shared.bias(list(qs), list(qds))
    assert shared.bias(q.tolist(), qd.tolist()) == first == ReducedModel(nominal).bias(q.tolist(), qd.tolist())
    for k in range(5):  # entry k of the array call is the float evaluation of sample k
        single = ReducedModel(nominal).bias(qs[:, k].tolist(), qds[:, k].tolist())
        assert [float(a[k]) for a in arrays[0]] == list(single[0])


def test_memo_keeps_two_states_a_noisy_controller_and_its_plant(nominal, rng):
    """Plant state, noisy state, plant state again: the third call is a memo hit, not a recomputation."""
    shared = ReducedModel(nominal)
    q, qd = rng.uniform(-1, 1, (2, 3))
    noisy = q + 1e-5
    plant = shared.bias(q.tolist(), qd.tolist())
    shared.bias(noisy.tolist(), qd.tolist())
    assert shared.bias(q.tolist(), qd.tolist())[0] is plant[0]  # the same tuple: served from the memo


def test_model_is_immutable_and_stack_builds_a_new_one(nominal, rng):
    single = ReducedModel(nominal)
    with pytest.raises(AttributeError):
        single.params = FFSMSParameters.nominal()
    q, qd = rng.uniform(-2, 2, 3).tolist(), rng.normal(size=3).tolist()
    before = single.bias(q, qd)
    other = random_parameters(rng)
    stacked = ReducedModel.stack([nominal, other])
    assert stacked is not single and single.params is nominal and stacked.params == (nominal, other)
    # the single model's coefficients are untouched by stacking: same numbers, fresh memo
    assert ReducedModel(nominal).bias(q, qd) == before == single.bias(q, qd)
    # stacked coefficients cannot be written through, so no member's numbers can drift
    with pytest.raises(ValueError, match="read-only"):
        stacked.coefficients.a[0][1][0] = 0.0
    H, _, _ = stacked.bias([np.array([v, v]) for v in q], [np.array([v, v]) for v in qd])
    assert H[0][0] == before[0][0]
