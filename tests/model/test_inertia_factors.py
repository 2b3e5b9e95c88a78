"""Scaled link inertias: ffsms_drake.model.inertia_factors through FreeFloatingModel."""

import numpy as np
import pytest

from ffsms_drake.model import dynamics, kinematics
from ffsms_drake.model.free_floating import FreeFloatingModel, ModelError
from ffsms_drake.model.parameters import FFSMSParameters
from ffsms_drake.model.urdf import ffsms_urdf
from tests.helpers import random_parameters

EE = ("end_effector", [0.0, 0.0, 0.0])


def _rel(a, b):
    return np.abs(np.asarray(a) - b).max() / max(np.abs(b).max(), 1e-300)


def _thesis_model(p):
    return FreeFloatingModel.from_string(ffsms_urdf(p), end_effector=EE, mode="planar")


@pytest.mark.parametrize("autodiff_first", [False, True])
def test_inertia_factors_give_the_perturbed_thesis_arm(autodiff_first):
    """Factors (f0, f1, f2, f3) on (base, link1, link2, link3) are FFSMSParameters.perturbed's
    m_scale (Eq. (5-15)): H*, b* and J*' of the analytic model; None restores the file's."""
    rng = np.random.default_rng(31)
    p = random_parameters(rng)
    m = _thesis_model(p)
    assert m.body_names == ("base", "link1", "link2", "link3")
    q, qd, th = rng.uniform(-np.pi, np.pi, 3), rng.normal(0, 0.5, 3), rng.uniform(-np.pi, np.pi)
    if autodiff_first:  # the AutoDiffXd context exists before the factors: it must follow them
        m.J_star_dot(q, qd)
    worst_H = worst_b = worst_J = 0.0
    for _ in range(5):
        f = tuple(rng.uniform(0.5, 1.5, 4))
        m.set_inertia_factors(dict(zip(m.body_names, f)))
        pp = p.perturbed(m_scale=f)
        for _ in range(4):
            q, qd, th = rng.uniform(-np.pi, np.pi, 3), rng.normal(0, 0.5, 3), rng.uniform(-np.pi, np.pi)
            h = rng.uniform(-50, 50)
            worst_H = max(worst_H, _rel(m.H_star(q), dynamics.mass_matrix(pp, q)))
            ref_b = dynamics.coriolis_matrix(pp, q, qd, h) @ qd + dynamics.momentum_gradient_term(pp, q, h)
            worst_b = max(worst_b, _rel(m.reduced_bias(q, qd, h), ref_b))
            ref_J = kinematics.jacobian_dot(pp, q, qd, th, kinematics.base_rate(pp, q, qd, h))
            worst_J = max(worst_J, _rel(m.J_star_dot(q, qd, h, (0.0, 0.0, th)), ref_J))
        assert _rel(m.H_star(q), dynamics.mass_matrix(p, q)) > 1e-3  # the factors did act
    print(f"perturbed thesis arm: H* {worst_H:.1e}, b* {worst_b:.1e}, J*' {worst_J:.1e}")
    assert worst_H < 1e-12 and worst_b < 1e-12 and worst_J < 1e-12
    m.set_inertia_factors({"link2": 1.3})  # links not named keep their file's values
    assert _rel(m.H_star(q), dynamics.mass_matrix(p.perturbed(m_scale=(1, 1, 1.3, 1)), q)) < 1e-12
    m.set_inertia_factors(None)
    assert _rel(m.H_star(q), dynamics.mass_matrix(p, q)) < 1e-12
    ref_J = kinematics.jacobian_dot(p, q, qd, th, kinematics.base_rate(p, q, qd, 0.0))
    assert _rel(m.J_star_dot(q, qd, None, (0.0, 0.0, th)), ref_J) < 1e-12


@pytest.mark.parametrize("factors, match", [
    ({"nope": 1.1}, r"link 'nope': no such link"),
    ({"link1": 0.0}, r"link 'link1' must be a finite number > 0, got 0.0"),
    ({"link2": -1.0}, r"link 'link2' must be a finite number > 0, got -1.0"),
    ({"base": float("nan")}, r"link 'base' must be a finite number > 0, got nan"),
    ({"link3": float("inf")}, r"link 'link3' must be a finite number > 0"),
    ({"link1": "2"}, r"link 'link1' must be a finite number > 0"),
    ({"link1": True}, r"link 'link1' must be a finite number > 0"),
    ({"end_effector": 1.2}, r"link 'end_effector': the link is massless"),
    ([("link1", 1.2)], r"inertia factors must be \{link name: factor\}"),
])
def test_bad_inertia_factors_are_refused_naming_the_link(factors, match):
    m = _thesis_model(FFSMSParameters.nominal())
    q = [0.3, -0.4, 1.0]
    m.set_inertia_factors({"link1": 1.2})
    H = m.H_star(q)
    with pytest.raises(ModelError, match=match) as e:
        # a valid factor next to the bad one: nothing may be applied before the check
        m.set_inertia_factors({"link2": 1.1, **factors} if isinstance(factors, dict) else factors)
    assert "\n" not in str(e.value)
    assert np.array_equal(m.H_star(q), H)  # a refused set changes nothing
