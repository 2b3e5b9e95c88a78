"""The estimators' discrete model of any free-floating arm (``model.discrete_arm_model``).

References independent of its own code: the arm model's H*, b* and base velocity (float
MultibodyPlant routines), the FreeFloatingPlant's measured output and its Drake simulation, the
thesis arm's closed-form discrete model on its URDF, and central differences in the error state.
"""

import numpy as np
import pytest
from pydrake.math import RollPitchYaw, RotationMatrix
from pydrake.systems.analysis import Simulator

from ffsms_drake.model.discrete_arm_model import (
    DiscreteArmModel,
    quaternion_exp,
    quaternion_log,
    quaternion_product,
)
from ffsms_drake.model.discrete_model import DiscreteFFSMSModel
from ffsms_drake.model.free_floating import FreeFloatingModel
from ffsms_drake.scenarios.scenario import SCENARIO_DIR
from ffsms_drake.systems.free_floating_plant import FreeFloatingPlant
from tests.helpers import thesis_multibody

TS = 1.0 / 256.0
ROBOTS = {"spatial": "robots/spatial7.urdf", "planar": "robots/planar4.urdf"}
MOMENTUM = {"spatial": [0.3, -0.2, 0.5, 0.0, 0.0, 0.0], "planar": 0.4}


@pytest.fixture(scope="module", params=["spatial", "planar"])
def robot(request):
    mode = request.param
    return mode, FreeFloatingModel.from_file(SCENARIO_DIR / ROBOTS[mode], mode=mode)


def _state(mode, n, seed=1, d=True):
    """(x, q, q', d, base pose) at a random state: the attitude away from the identity."""
    rng = np.random.default_rng(seed)
    q, qd, dist = 0.5 * rng.normal(size=n), 0.3 * rng.normal(size=n), rng.normal(size=n)
    if mode == "spatial":
        R = RotationMatrix(RollPitchYaw(0.3, -0.2, 0.8))
        att, pose = R.ToQuaternion().wxyz(), R
    else:
        att, pose = [0.7], 0.7
    return np.concatenate([att, q, qd, dist if d else []]), q, qd, dist, pose


def test_the_rates_are_the_arm_models_reduced_dynamics_with_momentum(robot):
    mode, arm = robot
    n = arm.n
    dm = DiscreteArmModel(arm, TS, momentum=MOMENTUM[mode], with_disturbance=True)
    x, q, qd, d, pose = _state(mode, n)
    u = np.linspace(-1.0, 1.0, n)
    r = dm.rates(x, u)
    H, b = arm.arm_dynamics(q, qd, MOMENTUM[mode], pose)
    a = 4 if mode == "spatial" else 1
    assert np.abs(r[a + n:a + 2 * n] - np.linalg.solve(H, u + d - b)).max() < 1e-12  # Eq. (2-56)
    assert np.array_equal(r[a:a + n], qd) and not np.any(r[a + 2 * n:])
    v_b = arm.base_velocity(q, qd, MOMENTUM[mode], pose)
    if mode == "spatial":  # q0' = 1/2 [0, w] (x) q0
        assert np.abs(r[:4] - 0.5 * quaternion_product(np.r_[0.0, v_b[:3]], x[:4])).max() < 1e-14
    else:
        assert r[0] == pytest.approx(v_b[2], abs=1e-14)  # theta0', Eq. (2-28)


def test_h_is_the_plants_measured_output_and_state_from_measured_inverts_it(robot):
    mode, arm = robot
    n = arm.n
    dm = DiscreteArmModel(arm, TS, momentum=MOMENTUM[mode])
    x, q, qd, _, pose = _state(mode, n, d=False)
    fp = FreeFloatingPlant(str(SCENARIO_DIR / ROBOTS[mode]), mode=mode)
    ctx = fp.CreateDefaultContext()
    fp.set_initial_state(ctx, q, qd, pose, MOMENTUM[mode])
    y = fp.GetOutputPort("measured").Eval(ctx)
    assert dm.n_y == y.size == (2 * n + 26 if mode == "spatial" else 2 * n + 8)
    assert np.abs(dm.h(x) - y).max() < 1e-13
    assert np.abs(dm.state_from_measured(y) - x).max() < 1e-14


def test_one_step_agrees_with_the_simulated_plant(robot):
    """f against Drake's own integration of the FreeFloatingPlant (RK3 with error control at 1e-12)."""
    mode, arm = robot
    n = arm.n
    dm = DiscreteArmModel(arm, TS, momentum=MOMENTUM[mode])
    x, q, qd, _, pose = _state(mode, n, d=False)
    u = np.linspace(2.0, -1.0, n)
    fp = FreeFloatingPlant(str(SCENARIO_DIR / ROBOTS[mode]), mode=mode)
    sim = Simulator(fp)
    ctx = sim.get_mutable_context()
    fp.set_initial_state(ctx, q, qd, pose, MOMENTUM[mode])
    fp.GetInputPort("tau").FixValue(ctx, u)
    sim.get_mutable_integrator().set_target_accuracy(1e-12)
    sim.AdvanceTo(4 * TS)
    y = fp.GetOutputPort("measured").Eval(ctx)
    x4 = x
    for _ in range(4):
        x4 = dm.f(x4, u)
    assert np.abs(dm.minus(x4, dm.state_from_measured(y))).max() < 1e-10  # measured 3e-11 (both modes)
    assert np.abs(dm.minus(x4, x)).max() > 1e-3  # it moved


def test_the_jacobians_are_the_error_states_derivatives(robot):
    """F and H against central differences of f (-) and h along x (+) dx (a check, not the method)."""
    mode, arm = robot
    dm = DiscreteArmModel(arm, TS, momentum=MOMENTUM[mode], with_disturbance=True)
    x, *_ = _state(mode, arm.n)
    u = np.linspace(-1.0, 1.0, arm.n)
    F, H = dm.F(x, u), dm.H(x)
    assert F.shape == (dm.n_x, dm.n_x) and H.shape == (dm.n_y, dm.n_x)
    f0, eps = dm.f(x, u), 1e-6
    Fd, Hd = np.zeros_like(F), np.zeros_like(H)
    for i in range(dm.n_x):
        e = np.zeros(dm.n_x)
        e[i] = eps
        Fd[:, i] = (dm.minus(dm.f(dm.plus(x, e), u), f0) - dm.minus(dm.f(dm.plus(x, -e), u), f0)) / (2 * eps)
        Hd[:, i] = (dm.h(dm.plus(x, e)) - dm.h(dm.plus(x, -e))) / (2 * eps)
    # measured: F 1e-9 (spatial) and 4e-11 (planar), H 3e-10: the differences' own error
    assert np.abs(F - Fd).max() < 1e-7 and np.abs(H - Hd).max() < 1e-7
    assert np.array_equal(F[-arm.n:], np.eye(dm.n_x)[-arm.n:])  # d' = 0
    assert not np.any(H[:, -arm.n:])


def test_on_the_thesis_arms_urdf_it_is_the_closed_form_model(nominal):
    """The two back-ends of the estimators' discrete model agree on the thesis arm (h_CM = 1)."""
    closed = DiscreteFFSMSModel(nominal, 1.0 / 1024.0, h_cm=1.0, with_disturbance=True)
    general = DiscreteArmModel(thesis_multibody(nominal), 1.0 / 1024.0, momentum=1.0, with_disturbance=True)
    assert (general.n_x, general.state_size, general.n_y) == (closed.n_x, closed.n_x, closed.n_y) == (10, 10, 14)
    x = np.array([0.1, 0.4, -0.8, 0.6, 0.3, -0.2, 0.5, 1.0, -2.0, 0.5])
    u = np.array([5.0, -3.0, 2.0])
    # measured: f equal bit for bit, h, F and H within 9e-16
    assert np.abs(general.f(x, u) - closed.f(x, u)).max() < 1e-14
    assert np.abs(general.h(x) - closed.h(x)).max() < 1e-14
    assert np.abs(general.F(x, u) - closed.F(x, u)).max() < 1e-14
    assert np.abs(general.H(x) - closed.H(x)).max() < 1e-14


def test_the_quaternion_stays_unit_and_plus_minus_are_inverse():
    mode = "spatial"
    arm = FreeFloatingModel.from_file(SCENARIO_DIR / ROBOTS[mode], mode=mode)
    dm = DiscreteArmModel(arm, TS, momentum=MOMENTUM[mode])
    x, *_ = _state(mode, arm.n, d=False)
    for _ in range(50):
        x = dm.f(x, np.full(arm.n, 3.0))
    assert abs(np.linalg.norm(x[:4]) - 1.0) < 1e-15
    dx = np.random.default_rng(2).normal(size=dm.n_x)
    assert np.abs(dm.minus(dm.plus(x, dx), x) - dx).max() < 1e-12
    r = np.array([0.4, -1.1, 2.0])
    assert np.abs(quaternion_log(quaternion_exp(r)) - r).max() < 1e-14
    assert np.abs(quaternion_log(-quaternion_exp(r)) - r).max() < 1e-14  # either sign, one attitude


def test_measurement_signs_flip_a_quaternion_from_the_other_hemisphere(robot):
    mode, arm = robot
    dm = DiscreteArmModel(arm, TS)
    x, *_ = _state(mode, arm.n, d=False)
    y = dm.h(x)
    assert np.array_equal(dm.measurement_signs(y, y), np.ones(dm.n_y))
    if mode == "spatial":
        L = dm.layout
        z = y.copy()
        z[L.ee_quaternion] *= -1.0
        s = dm.measurement_signs(z, y)
        assert np.all(s[L.ee_quaternion] == -1.0) and np.sum(s == -1.0) == 4


def test_refusals_name_the_argument(robot):
    mode, arm = robot
    linear = [0.0, 0.0, 0.0, 0.1, 0.0, 0.0] if mode == "spatial" else [0.2, 0.0, 0.0]
    with pytest.raises(ValueError, match="^momentum: .*angular momentum only"):
        DiscreteArmModel(arm, TS, momentum=linear)
    dm = DiscreteArmModel(arm, TS)
    with pytest.raises(ValueError, match="^x"):
        dm.f(np.zeros(3), np.zeros(arm.n))
    with pytest.raises(ValueError, match="^u"):
        dm.f(dm.origin(), np.zeros(arm.n + 1))
    with pytest.raises(ValueError, match="^Ts"):
        DiscreteArmModel(arm, 0.0)
    with pytest.raises(TypeError, match="FreeFloatingModel"):
        DiscreteArmModel("robot.urdf", TS)
