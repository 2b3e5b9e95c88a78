"""The thesis arm's closed forms through CasADi (ffsms_drake.model.casadi_arm) against the float
closed forms and against the arm-model interface."""

from __future__ import annotations

import numpy as np
import pytest

from ffsms_drake.model import thesis_arm as arm
from ffsms_drake.model.casadi_arm import arm_functions, base_rate_function
from ffsms_drake.model.parameters import FFSMSParameters
from ffsms_drake.model.thesis_arm_model import ThesisArmModel

PARAMS = FFSMSParameters.nominal()


@pytest.mark.parametrize("h_cm", [0.0, 2.5])
def test_graph_equals_the_float_closed_forms(h_cm):
    fns = arm_functions(ThesisArmModel(PARAMS), h_cm)
    base_rate = base_rate_function(ThesisArmModel(PARAMS), h_cm)
    coef = arm.coefficients(PARAMS)
    rng = np.random.default_rng(7)
    for _ in range(20):
        q, qd = rng.uniform(-np.pi, np.pi, 3), rng.uniform(-2.0, 2.0, 3)
        theta0 = float(rng.uniform(-np.pi, np.pi))
        c = arm.evaluate(coef, *q.tolist(), *qd.tolist(), h_cm)
        H, b = (np.array(v) for v in fns.dynamics(q, qd))
        H_ref = np.array([[c.H[0], c.H[1], c.H[2]], [c.H[1], c.H[3], c.H[4]], [c.H[2], c.H[4], c.H[5]]])
        np.testing.assert_allclose(H, H_ref, rtol=0, atol=1e-12 * np.abs(H_ref).max())
        np.testing.assert_allclose(b.ravel(), c.b, rtol=0, atol=1e-12 * max(1.0, np.abs(c.b).max()))
        assert abs(float(base_rate(q, qd)) - c.th0d) <= 1e-12
        x, xd = (np.array(v).ravel() for v in fns.output(q, qd, [theta0, c.th0d]))
        meas = arm.measured(coef, c, theta0, q.tolist(), qd.tolist())
        np.testing.assert_allclose(x, meas[8:11], rtol=0, atol=1e-12)
        np.testing.assert_allclose(xd, meas[11:14], rtol=0, atol=1e-12)


def test_graph_matches_the_arm_model_interface():
    model = ThesisArmModel(PARAMS)
    fns = arm_functions(model)
    q, qd = np.array([0.4, 1.2, -0.7]), np.array([0.3, -0.2, 0.5])
    H_star, b_star = model.arm_dynamics(q, qd)  # the interface's (H*, b*): Eq. (2-57), Eq. (2-56)
    H, b = (np.array(v) for v in fns.dynamics(q, qd))
    np.testing.assert_allclose(H, H_star, rtol=0, atol=1e-12 * np.abs(H_star).max())
    np.testing.assert_allclose(b.ravel(), b_star, rtol=0, atol=1e-12)
    pose = np.array(fns.output(q, qd, [0.3, float(base_rate_function(model)(q, qd))])[0]).ravel()
    np.testing.assert_allclose(pose, model.end_effector_pose(q, 0.3), rtol=0, atol=1e-12)


def test_other_models_are_refused_in_one_line():
    for build in (arm_functions, base_rate_function):
        with pytest.raises(ValueError) as e:
            build(PARAMS)
        assert "ThesisArmModel" in str(e.value) and "\n" not in str(e.value)
