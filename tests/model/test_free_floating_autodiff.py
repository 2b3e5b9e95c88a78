"""The AutoDiffXd reduced dynamics of a file robot (the NMPC's prediction model) against the
model's own double-precision H*, b* and base velocity, and its derivatives against differences."""

from pathlib import Path

import numpy as np
import pytest
from pydrake.math import RollPitchYaw, RotationMatrix

from ffsms_drake.model.free_floating import FreeFloatingModel
from ffsms_drake.model.free_floating_autodiff import Dual, FreeFloatingAutoDiff

ROBOTS = Path(__file__).resolve().parents[2] / "scenarios" / "robots"


@pytest.fixture(scope="module", params=[("planar4.urdf", "planar"), ("spatial7.urdf", "spatial")])
def model(request):
    f, mode = request.param
    return FreeFloatingModel.from_file(ROBOTS / f, mode=mode)


def _state(model, rng):
    q, qd = rng.normal(size=model.n), rng.normal(size=model.n)
    if model.mode == "planar":
        return 0.3, np.concatenate([[0.3], q, qd]), q, qd
    R = RotationMatrix(RollPitchYaw([0.1, -0.4, 0.7]))
    return R, np.concatenate([R.ToQuaternion().wxyz(), q, qd]), q, qd


def test_rates_are_the_models_reduced_dynamics(model, rng):
    att, x, q, qd = _state(model, rng)
    tau = rng.normal(size=model.n)
    ad = FreeFloatingAutoDiff(model, with_attitude=True)
    r = ad.rates(Dual.constant(x, 0), Dual.constant(tau, 0)).v
    H, b = model.arm_dynamics(q, qd, None, att)
    na = ad.n_att
    assert np.abs(r[na + model.n:] - np.linalg.solve(H, tau - b)).max() < 1e-11  # Eq. (2-56)
    assert np.array_equal(r[na:na + model.n], qd)
    w = model.base_velocity(q, qd, None, att)
    if model.mode == "planar":
        assert abs(r[0] - w[2]) < 1e-12
    else:  # the quaternion's rate is (1/2) (0, w) x quat for the base's world-frame angular velocity
        qw, qv = x[0], x[1:4]
        expected = 0.5 * np.concatenate([[-w[:3] @ qv], qw * w[:3] + np.cross(w[:3], qv)])
        assert np.abs(r[:4] - expected).max() < 1e-12


def test_gradients_match_central_differences(model, rng):
    _, x, _, _ = _state(model, rng)
    tau = rng.normal(size=model.n)
    ad = FreeFloatingAutoDiff(model, with_attitude=True)
    z = np.concatenate([x, tau])
    nx = x.size
    out = ad.rates(Dual.seed(z)[:nx], Dual.seed(z)[nx:])
    h = 1e-6
    fd = np.column_stack([(ad.rates(Dual.constant(z[:nx] + h * e[:nx], 0), Dual.constant(z[nx:] + h * e[nx:], 0)).v
                           - ad.rates(Dual.constant(z[:nx] - h * e[:nx], 0), Dual.constant(z[nx:] - h * e[nx:], 0)).v)
                          / (2 * h) for e in np.eye(z.size)])
    assert np.abs(out.g - fd).max() < 1e-6 * max(1.0, np.abs(fd).max())
