"""The tube MPC's disturbance set on any arm model (control.arm_disturbance_set): the torque box's worst
vertex through the plant's H*, a model-perturbed pair by hand, the pairs counted, and the refusals."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ffsms_drake.control.arm_disturbance_set import (
    arm_disturbance_bounds,
    arm_disturbance_series,
    factor_pairs,
)
from ffsms_drake.control.free_floating_law import FreeFloatingLaw
from ffsms_drake.model.free_floating import FreeFloatingModel
from ffsms_drake.planning.quintic import QuinticTrajectory

PLANAR4 = Path(__file__).parents[2] / "scenarios" / "robots" / "planar4.urdf"
EE = ("end_effector", [0.0, 0.0, 0.0])
DT = 1.0 / 1024.0


def _model():
    return FreeFloatingModel.from_file(PLANAR4, mode="planar", end_effector=EE)


def _joint_path(n_t=41):
    """A joint-space quintic of planar4 sampled on [0, 2] s: (t, desired [q, q', q''], measured [q, q'])."""
    traj = QuinticTrajectory.from_boundary(6.0, np.radians([30, 60, -30, 20]), np.radians([10, 90, -60, 40]))
    t = np.linspace(0.0, 2.0, n_t)
    d = np.array([np.concatenate(traj.evaluate(float(x))) for x in t])
    return t, d, d[:, :8]


def test_a_torque_bound_alone_is_the_worst_vertex_through_the_plants_inertia():
    """Perfect model: w0 = 0 to rounding, and |w(0)| <= |H*(q0)^-1| d_max exactly (Eq. (2-56))."""
    law = FreeFloatingLaw(_model(), "joint", 56.7, 10.5)
    t, des, meas = _joint_path()
    d = np.array([4.6, 1.9, 0.25, 0.015])
    w0, Md = arm_disturbance_series(law, _model(), des, meas)
    assert np.abs(w0).max() < 1e-9
    b = arm_disturbance_bounds(law, _model(), t, des, meas, DT, torque_bound=d, safety_factor=1.0)
    H0 = _model().H_star(meas[0, :4])
    expected = np.abs(np.linalg.inv(H0)) @ d
    assert np.allclose(b.w_peak - b.delta_peak, expected, rtol=1e-9, atol=1e-12)
    assert b.n_pairs == 1 and np.all(b.delta_peak > 0)  # H* changes along the path
    b2 = arm_disturbance_bounds(law, _model(), t, des, meas, DT, torque_bound=d)
    assert np.allclose(b2.w_bar, 2.0 * b.w_bar) and np.allclose(b2.delta_bar, 2.0 * b.delta_bar)


def test_a_model_perturbed_pair_is_the_law_against_the_plant_by_hand():
    """Model P f, plant P, joint space: w = a - H_p^-1 (H_m a + b_m - b_p), at every state."""
    model, plant = _model(), _model()
    f = {"base": 0.9, "link2": 1.1}
    model.set_parameter_factors(f)
    law = FreeFloatingLaw(model, "joint", 56.7, 10.5)
    t, des, meas = _joint_path(5)
    w0, Md = arm_disturbance_series(law, plant, des, meas)
    for k in range(len(t)):
        q, qd, a = des[k, :4], des[k, 4:8], des[k, 8:]
        Hm, bm = model.arm_dynamics(q, qd)
        Hp, bp = plant.arm_dynamics(q, qd)
        assert np.allclose(w0[k], a - np.linalg.solve(Hp, Hm @ a + bm - bp), rtol=1e-10, atol=1e-12)
        assert np.allclose(Md[k], -np.linalg.inv(Hp), rtol=1e-10, atol=1e-14)
    assert np.abs(w0).max() > 1e-3  # the 10 % errors in the model's inertias show


def test_the_pairs_and_the_spread_widen_the_set():
    names = _model().body_names
    pairs = factor_pairs(names, 0.05, samples=3, seed=1)
    assert pairs[0] == (None, None)
    assert len(pairs) == 1 + 3 * (3 + 2 + 2 * len(names))
    assert factor_pairs(names, 0.0) == [(None, None)]
    law = FreeFloatingLaw(_model(), "joint", 56.7, 10.5)
    t, des, meas = _joint_path(21)
    d = [1.0, 1.0, 0.1, 0.01]
    narrow = arm_disturbance_bounds(law, _model(), t, des, meas, DT, torque_bound=d)
    wide = arm_disturbance_bounds(law, _model(), t, des, meas, DT, torque_bound=d, parameter_spread=0.05, samples=3)
    assert np.all(wide.w_bar > narrow.w_bar) and np.all(wide.delta_bar > narrow.delta_bar)
    # the law's model comes back with the declared values
    assert np.allclose(law.model.H_star(meas[0, :4]), _model().H_star(meas[0, :4]), rtol=0, atol=0)


@pytest.mark.parametrize("kw, fragment", [
    (dict(torque_bound=[1.0, 2.0]), "torque_bound must be 4"),
    (dict(torque_bound=[1.0, -1.0, 0.0, 0.0]), "torque_bound must be 4"),
    (dict(parameter_spread=1.2), "parameter_spread"),
    (dict(safety_factor=0.5), "safety_factor"),
])
def test_bad_arguments_are_refused_naming_them(kw, fragment):
    law = FreeFloatingLaw(_model(), "joint", 56.7, 10.5)
    t, des, meas = _joint_path(5)
    with pytest.raises(ValueError, match=fragment):
        arm_disturbance_bounds(law, _model(), t, des, meas, DT, **kw)


def test_on_the_thesis_arm_it_is_the_closed_forms_set():
    """The thesis's arm through the interface (ThesisArmModel), joint space, S1's torque bound: the same
    w_bar and delta_bar as the closed forms' ``disturbance_bounds`` on the same grid (no spread: the
    thesis's factors include lengths, a file's do not)."""
    from ffsms_drake.control.gains import ControlGains
    from ffsms_drake.model.parameters import FFSMSParameters
    from ffsms_drake.model.thesis_arm_model import ThesisArmModel
    from ffsms_drake.mpc.disturbance_set import disturbance_bounds

    P = FFSMSParameters.nominal()
    traj = QuinticTrajectory.from_boundary(6.0, np.radians([45.0, 110.0, 40.0]), np.radians([20.0, 70.0, -60.0]))
    t = np.linspace(0.0, 6.0, 601)
    des = np.array([np.concatenate(traj.evaluate(float(x))) for x in t])
    law = FreeFloatingLaw(ThesisArmModel(P), "joint", 56.7, 10.5)
    d = (12.0, 6.0, 4.0)
    general = arm_disturbance_bounds(law, ThesisArmModel(P), t, des, des[:, :6], DT, torque_bound=d)
    closed = disturbance_bounds(P, "joint", traj, ControlGains.pd(), DT, torque_bound=d)
    assert np.allclose(general.w_bar, closed.w_bar, rtol=1e-12, atol=0)
    assert np.allclose(general.delta_bar, closed.delta_bar, rtol=1e-10, atol=0)
    assert np.allclose(general.w_max, closed.w_max, rtol=1e-12, atol=0)
