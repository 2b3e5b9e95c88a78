import re

import numpy as np
import pytest

from ffsms_drake.control.control_laws import model_based_torque
from ffsms_drake.control.free_floating_law import FreeFloatingLaw, MeasuredLayout
from ffsms_drake.control.gains import ControlGains
from ffsms_drake.model.dynamics import coriolis_matrix, mass_matrix
from ffsms_drake.model.free_floating import FreeFloatingModel
from ffsms_drake.model.kinematics import jacobian, jacobian_dot
from ffsms_drake.model.reduced_model import ReducedModel
from ffsms_drake.model.signals import measured_from_state
from ffsms_drake.model.urdf import ffsms_urdf
from ffsms_drake.model.workspace import singular_q2
from ffsms_drake.systems.controllers import (
    CartesianController,
    DynamicSingularityError,
    JointSpaceController,
)
from tests.helpers import random_parameters


def test_gains_from_omega_n_and_zeta_unrounded():
    pd, pid = ControlGains.pd(), ControlGains.pid()
    assert pd.kp[0] == pytest.approx(56.7310, abs=1e-4) and pd.kd[0] == pytest.approx(10.5448, abs=1e-4)
    assert pid.kp[0] == pytest.approx(136.1545, abs=1e-4)
    assert pid.kd[0] == pytest.approx(18.0768, abs=1e-4)
    assert pid.ki[0] == pytest.approx(427.2981, abs=1e-4)
    assert not pd.has_integral and pid.has_integral
    # PID characteristic polynomial (s + w)(s^2 + 2 z w s + w^2), Eq. (4-33)
    roots = np.sort_complex(np.roots([1, pid.kd[0], pid.kp[0], pid.ki[0]]))
    w, z = 7.532, 0.7
    expected = np.sort_complex(np.array([-w, -z * w + 1j * w * np.sqrt(1 - z * z), -z * w - 1j * w * np.sqrt(1 - z * z)]))
    assert np.allclose(roots, expected)
    with pytest.raises(ValueError, match="gains.kp must be"):
        ControlGains(kp=(-1, 1, 1), kd=(1, 1, 1))


@pytest.mark.parametrize("cls", [JointSpaceController, CartesianController])
@pytest.mark.parametrize("gains, use_mpc, n_states", [
    (ControlGains.pd(), False, 0), (ControlGains.pid(), False, 3), (ControlGains.pd(), True, 0)])
def test_ports_states_feedthrough(nominal, cls, gains, use_mpc, n_states):
    c = cls(nominal, gains, use_mpc)
    assert c.GetInputPort("desired").size() == 9 and c.GetInputPort("measured").size() == 14
    assert c.HasInputPort("u_mpc") == use_mpc
    assert c.GetOutputPort("tau").size() == 3 and c.GetOutputPort("error").size() == 6
    # a Cartesian law adds the singularity stop's shortfall state (systems.singularity_stop)
    assert c.CreateDefaultContext().num_continuous_states() == n_states + (cls is CartesianController)
    tau, err = c.GetOutputPort("tau").get_index(), c.GetOutputPort("error").get_index()
    assert c.HasDirectFeedthrough(c.GetInputPort("measured").get_index(), tau)
    if use_mpc:  # the error the MPC reads does not depend on the MPC's output: no algebraic loop
        assert not c.HasDirectFeedthrough(c.GetInputPort("u_mpc").get_index(), err)


def _fix(c, ctx, desired, measured, u=None):
    c.GetInputPort("desired").FixValue(ctx, desired)
    c.GetInputPort("measured").FixValue(ctx, measured)
    if u is not None:
        c.GetInputPort("u_mpc").FixValue(ctx, u)


def test_joint_space_law_hand_computed(rng):
    for _ in range(10):
        p = random_parameters(rng)
        q, qd, th0 = rng.uniform(-2, 2, 3), rng.normal(size=3), rng.uniform(-1, 1)
        d = rng.normal(size=9)
        u = rng.normal(size=3)
        z = rng.normal(size=3)
        for gains, use_mpc in ((ControlGains.pd(), False), (ControlGains.pid(), False), (ControlGains.pd(), True)):
            c = JointSpaceController(p, gains, use_mpc)
            ctx = c.CreateDefaultContext()
            _fix(c, ctx, d, measured_from_state(p, th0, q, qd), u if use_mpc else None)
            a = d[6:9] + np.array(gains.kd) * (d[3:6] - qd) + np.array(gains.kp) * (d[0:3] - q)
            if gains.has_integral:
                c.set_initial_integral(ctx, z)
                a = a + np.array(gains.ki) * z
            if use_mpc:
                a = a + u
            tau = mass_matrix(p, q) @ a + coriolis_matrix(p, q, qd) @ qd  # Eq. (4-3)/(4-6)/(4-8)
            assert np.allclose(c.GetOutputPort("tau").Eval(ctx), tau, rtol=1e-10, atol=1e-9)
            assert np.allclose(c.GetOutputPort("error").Eval(ctx), np.concatenate([d[:3] - q, d[3:6] - qd]))


def _random_arm_state(rng):
    """(params, q, q', theta0, measured) near the Section 4.5 start, for the Cartesian law tests."""
    p = random_parameters(rng)
    q = np.radians([45, 110, 40]) + rng.normal(scale=0.3, size=3)
    qd, th0 = rng.normal(size=3), rng.uniform(-1, 1)
    return p, q, qd, th0, measured_from_state(p, th0, q, qd)


def test_cartesian_law_identity_literal_form_and_multibody_plant(rng):
    """The Cartesian law the systems use (``model_based_torque`` on the closed forms) with x' = J q':
    the identity and the literal H_x, C_x* of Eq. (4-19) to Eq. (4-20), and the general law on
    MultibodyPlant (FreeFloatingLaw on the thesis arm's URDF, which uses q' for x')."""
    gains = ControlGains.pd()
    for _ in range(20):
        p, q, qd, th0, y = _random_arm_state(rng)
        d = rng.normal(size=9)
        a = d[6:9] + np.array(gains.kd) * (d[3:6] - y[11:14]) + np.array(gains.kp) * (d[0:3] - y[8:11])
        tau = np.array(model_based_torque(ReducedModel(p), gains, "cartesian", d.tolist(), y.tolist()))
        J, Jd = jacobian(p, q, th0), jacobian_dot(p, q, qd, th0, y[7])
        H, C = mass_matrix(p, q), coriolis_matrix(p, q, qd)
        # identity of (4-19)-(4-20) when x' = J q'
        assert np.allclose(tau, H @ np.linalg.solve(J, a - Jd @ qd) + C @ qd, rtol=1e-9, atol=1e-8)
        # literal H_x, C_x* of Eq. (4-19) with tau = J^T f of Eq. (4-20)
        Ji = np.linalg.inv(J)
        Hx = Ji.T @ H @ Ji
        Cx = Ji.T @ (C - H @ Ji @ Jd) @ Ji
        assert np.allclose(tau, J.T @ (Hx @ a + Cx @ y[11:14]), rtol=1e-8, atol=1e-8)
        model = FreeFloatingModel.from_string(ffsms_urdf(p), end_effector=("end_effector", [0, 0, 0]),
                                              mode="planar")
        assert MeasuredLayout(3, "planar").size == y.size  # one layout: the law reads the thesis's 14 signals
        law = FreeFloatingLaw(model, "cartesian", gains.kp, gains.kd)
        assert np.allclose(law.torque(d, y), tau, rtol=1e-10, atol=1e-9 * np.abs(tau).max())


def test_cartesian_controller_stops_at_singularity(nominal):
    q1 = 1.0
    q = np.array([q1, singular_q2(nominal, np.array([q1]))[0][0] + 1e-3, 0.3])
    c = CartesianController(nominal, ControlGains.pd())
    ctx = c.CreateDefaultContext()
    ctx.SetTime(1.25)
    _fix(c, ctx, np.zeros(9), measured_from_state(nominal, 0.0, q, np.zeros(3)))
    assert np.all(c.GetOutputPort("tau").Eval(ctx) == 0.0)  # no 1 / det J*-sized torque
    law = c.law
    status = law.singularity_status(law.GetMyContextFromRoot(ctx))
    assert status.severity() == status.Severity.kDidNothing  # no shortfall integrated yet
    shortfall = c.GetSubsystemByName("law_shortfall")  # a Drake Integrator of the law's shortfall rate
    sctx = c.GetMutableSubsystemContext(shortfall, ctx)
    assert shortfall.EvalTimeDerivatives(sctx).CopyToVector()[0] > 0.0
    shortfall.set_integral_value(sctx, [1e-9])
    status = law.singularity_status(law.GetMyContextFromRoot(ctx))
    assert status.severity() == status.Severity.kReachedTermination
    assert re.search(r"t = 1.250000 s: \|det J\*\| went below 0.1 m\^2 in the step ending here \(.* m\^2 now\) at q = ", status.message())
    with pytest.raises(ValueError, match="singularity_threshold"):
        CartesianController(nominal, ControlGains.pd(), singularity_threshold=0.0)


def test_non_finite_measurement_is_reported(nominal):
    c = JointSpaceController(nominal, ControlGains.pd())
    ctx = c.CreateDefaultContext()
    y = measured_from_state(nominal, 0.0, [0.5, 1.0, 0.2], [0, 0, 0])
    y[4] = np.nan
    _fix(c, ctx, np.zeros(9), y)
    with pytest.raises(FloatingPointError, match="non-finite measured signals at t = 0.000000 s"):
        c.GetOutputPort("tau").Eval(ctx)


def test_cartesian_law_hand_computed_with_inconsistent_rates(rng):
    """Eq. (4-20) literally, tau = J^T (H_x a + C_x* x'), with x' not equal to J q' (noisy cameras)."""
    for _ in range(10):
        p, q, qd, th0, y = _random_arm_state(rng)
        y[11:14] += rng.normal(scale=0.1, size=3)  # measured x' off J q'
        d = rng.normal(size=9)
        for gains, use_mpc in ((ControlGains.pd(), False), (ControlGains.pd(), True)):
            u = rng.normal(size=3)
            c = CartesianController(p, gains, use_mpc)
            ctx = c.CreateDefaultContext()
            _fix(c, ctx, d, y, u if use_mpc else None)
            a = d[6:9] + np.array(gains.kd) * (d[3:6] - y[11:14]) + np.array(gains.kp) * (d[0:3] - y[8:11])
            if use_mpc:
                a = a + u
            J, Jd = jacobian(p, q, th0), jacobian_dot(p, q, qd, th0, y[7])
            H, C = mass_matrix(p, q), coriolis_matrix(p, q, qd)
            Ji = np.linalg.inv(J)
            Hx, Cx = Ji.T @ H @ Ji, Ji.T @ (C - H @ Ji @ Jd) @ Ji  # Eq. (4-19)
            assert np.allclose(c.GetOutputPort("tau").Eval(ctx), J.T @ (Hx @ a + Cx @ y[11:14]),
                               rtol=1e-9, atol=1e-8)


@pytest.mark.parametrize("space, pos, vel", [("joint", slice(0, 3), slice(3, 6)), ("cartesian", slice(8, 11), slice(11, 14))])
def test_tracking_error_system(rng, space, pos, vel):
    from ffsms_drake.systems.controllers import TrackingError

    s = TrackingError(space)
    ctx = s.CreateDefaultContext()
    assert ctx.num_total_states() == 0
    d, y = rng.normal(size=9), rng.normal(size=14)
    s.GetInputPort("desired").FixValue(ctx, d)
    s.GetInputPort("measured").FixValue(ctx, y)
    e = s.GetOutputPort("error").Eval(ctx)
    assert np.array_equal(e, np.concatenate([d[0:3] - y[pos], d[3:6] - y[vel]]))  # exact: a - b, no rounding
    assert np.array_equal(s.GetOutputPort("position_error").Eval(ctx), e[:3])
    with pytest.raises(ValueError, match="space must be one of"):
        TrackingError("polar")


def test_set_initial_integral_needs_an_integral_term(nominal):
    c = JointSpaceController(nominal, ControlGains.pd())
    with pytest.raises(ValueError, match="no integral term"):
        c.set_initial_integral(c.CreateDefaultContext(), [1.0, 2.0, 3.0])


def test_discrete_integral_is_a_forward_euler_sum():
    """integral_time_step h: int e becomes discrete state, z_{k+1} = z_k + h e(t_k) (a sampled PID)."""
    from ffsms_drake.model.parameters import FFSMSParameters

    p, h = FFSMSParameters.nominal(), 1.0 / 64.0
    c = JointSpaceController(p, ControlGains.pid(), integral_time_step=h)
    assert c.integral_time_step == h
    ctx = c.CreateDefaultContext()
    assert ctx.num_continuous_states() == 0 and ctx.num_discrete_state_groups() == 1
    assert JointSpaceController(p, ControlGains.pid()).CreateDefaultContext().num_continuous_states() == 3
    c.GetInputPort("desired").FixValue(ctx, np.r_[0.1, 0.2, 0.3, np.zeros(6)])
    c.GetInputPort("measured").FixValue(ctx, np.zeros(14))
    c.set_initial_integral(ctx, [1.0, 0.0, 0.0])
    values = c.EvalUniquePeriodicDiscreteUpdate(ctx)
    assert np.allclose(values.get_vector(0).CopyToVector(), [1.0 + 0.1 * h, 0.2 * h, 0.3 * h], rtol=0, atol=1e-15)
    with pytest.raises(ValueError, match="integral_time_step"):
        JointSpaceController(p, ControlGains.pid(), integral_time_step=0.0)


@pytest.mark.parametrize("cls, h_cm", [(JointSpaceController, 0.7), (CartesianController, 0.0)])
def test_the_closed_form_laws_model_is_a_parameter_of_the_controllers_context(rng, nominal, cls, h_cm):
    """A controller built on the nominal model with another model and h_CM put in its Context gives,
    bit for bit, the torque of the controller built on them (and its torque series), in that Context only."""
    p = random_parameters(rng)
    _, q, qd, th0, y = _random_arm_state(rng)
    d, z = rng.normal(size=9), rng.normal(size=3)
    kw = {"h_cm": h_cm} if cls is JointSpaceController else {}
    built, reused = cls(p, ControlGains.pid(), **kw), cls(nominal, ControlGains.pid())
    ctx_b, ctx_r, ctx_default = built.CreateDefaultContext(), reused.CreateDefaultContext(), reused.CreateDefaultContext()
    reused.set_model_parameters(ctx_r, p, h_cm)
    for c, ctx in ((built, ctx_b), (reused, ctx_r), (reused, ctx_default)):
        _fix(c, ctx, d, y)
        c.set_initial_integral(ctx, z)
    tau = built.GetOutputPort("tau").Eval(ctx_b)
    assert np.array_equal(reused.GetOutputPort("tau").Eval(ctx_r), tau)
    assert not np.array_equal(reused.GetOutputPort("tau").Eval(ctx_default), tau)
    series = reused.torque_series(ctx_r, d[None], y[None], z[None])
    assert np.array_equal(series[0], built.torque_series(ctx_b, d[None], y[None], z[None])[0])
    if cls is CartesianController:
        with pytest.raises(ValueError, match="h_CM = 0 only"):
            reused.set_model_parameters(ctx_r, p, 0.5)


def test_the_cartesian_threshold_is_a_parameter_of_the_controllers_context(nominal):
    """The threshold in the Context is the one the stop compares with: a Context holding one above
    the measure stops a run the default threshold lets go on."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    q = np.radians([45.0, 110.0, 40.0])
    y = measured_from_state(nominal, 0.0, q, np.zeros(3))
    det = abs(np.linalg.det(jacobian(nominal, q, 0.0)))

    def run(threshold):
        b = DiagramBuilder()
        c = b.AddSystem(CartesianController(nominal, ControlGains.pd()))
        b.Connect(b.AddSystem(ConstantVectorSource(np.concatenate([y[8:11], np.zeros(6)]))).get_output_port(),
                  c.GetInputPort("desired"))
        b.Connect(b.AddSystem(ConstantVectorSource(y)).get_output_port(), c.GetInputPort("measured"))
        sim = Simulator(b.Build())
        ctx = c.GetMyMutableContextFromRoot(sim.get_mutable_context())
        if threshold is not None:
            c.set_singularity_threshold(ctx, threshold)
        sim.set_monitor(lambda root: c.law.singularity_status(c.law.GetMyContextFromRoot(root)))
        sim.Initialize()
        return sim.AdvanceTo(0.01), c.law.threshold(c.law.GetMyContextFromRoot(sim.get_context()))

    status, thr = run(None)
    assert status.reason() == status.ReturnReason.kReachedBoundaryTime and thr == 0.1
    status, thr = run(2.0 * det)
    assert status.reason() == status.ReturnReason.kReachedTerminationCondition and thr == 2.0 * det
    assert f"{2.0 * det:g} m^2" in status.message()
    with pytest.raises(TypeError, match="no singularity threshold"):
        JointSpaceController(nominal, ControlGains.pd()).set_singularity_threshold(None, 1.0)
