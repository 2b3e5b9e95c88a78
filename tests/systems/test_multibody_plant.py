import numpy as np
import pytest

from ffsms_drake.diagrams.open_loop import simulate_open_loop
from ffsms_drake.model.dynamics import mass_matrix
from ffsms_drake.model.kinematics import (
    base_rate,
    end_effector_pose,
    generalized_jacobian,
    jacobian,
)
from ffsms_drake.model.signals import MEASURED_NAMES, measured_from_state
from ffsms_drake.systems.multibody_plant import MultibodyFFSMSPlant
from tests.helpers import random_parameters

Q0 = np.radians([45.0, 110.0, 40.0])


def _mb(params, h=0.0):
    sys = MultibodyFFSMSPlant(params, h)
    return sys, sys.CreateDefaultContext()


def test_ports_and_sizes(nominal):
    sys, ctx = _mb(nominal)
    assert sys.num_input_ports() == 2 and sys.HasInputPort("spatial_forces") and sys.GetInputPort("tau").size() == 3
    assert sys.GetOutputPort("measured").size() == 14 == len(MEASURED_NAMES)
    assert sys.GetOutputPort("state").size() == 8
    assert sys.GetOutputPort("multibody_state").size() == 12
    assert ctx.num_continuous_states() == 12 and ctx.num_discrete_state_groups() == 0
    assert sys.plant.num_actuators() == 3 and sys.plant.time_step() == 0.0
    assert np.all(sys.plant.gravity_field().gravity_vector() == 0.0)
    with pytest.raises(TypeError, match="params must be FFSMSParameters"):
        MultibodyFFSMSPlant({"m": 1})


def test_mass_matrix_is_schur_complement_of_multibody(rng):
    """H(q) = M_qq - M_qb M_bb^-1 M_bq: the base eliminated under zero momentum."""
    worst = 0.0
    for _ in range(10):
        p = random_parameters(rng)
        sys, ctx = _mb(p)
        pc = sys.plant_context(ctx)
        base, joints = sys.handles["base_joint"], sys.handles["joints"]
        ib = [base.velocity_start() + k for k in range(3)]
        iq = [j.velocity_start() for j in joints]
        for _ in range(10):
            q = rng.uniform(-np.pi, np.pi, 3)
            sys.set_initial_state(ctx, q, np.zeros(3), rng.uniform(-np.pi, np.pi))
            M = sys.plant.CalcMassMatrix(pc)
            schur = M[np.ix_(iq, iq)] - M[np.ix_(iq, ib)] @ np.linalg.solve(M[np.ix_(ib, ib)], M[np.ix_(ib, iq)])
            H = mass_matrix(p, q)
            worst = max(worst, np.abs(H - schur).max() / np.abs(schur).max())
    assert worst < 1e-9


def test_generalized_jacobian_matches_multibody_velocity(rng):
    for _ in range(20):
        p = random_parameters(rng)
        sys, ctx = _mb(p)
        q, qd, th0 = rng.uniform(-np.pi, np.pi, 3), rng.normal(size=3), rng.uniform(-np.pi, np.pi)
        sys.set_initial_state(ctx, q, qd, th0)
        y = sys.GetOutputPort("measured").Eval(ctx)
        assert np.allclose(y[11:14], jacobian(p, q, th0) @ qd, atol=1e-9)
        # in the base frame the same velocity is J* q'
        R = np.array([[np.cos(th0), np.sin(th0)], [-np.sin(th0), np.cos(th0)]])
        assert np.allclose(R @ y[11:13], (generalized_jacobian(p, q) @ qd)[:2], atol=1e-9)


def test_initial_state_places_cm_at_origin_with_requested_momentum(nominal, rng):
    for h in (0.0, 7.5):
        sys, ctx = _mb(nominal, h)
        q, qd = rng.uniform(-2, 2, 3), rng.normal(size=3)
        sys.set_initial_state(ctx, q, qd, 0.3)
        pc = sys.plant_context(ctx)
        p_cm = sys.plant.CalcCenterOfMassPositionInWorld(pc)
        L = sys.plant.CalcSpatialMomentumInWorldAboutPoint(pc, p_cm)
        assert np.abs(p_cm).max() < 1e-13
        assert np.abs(L.translational()).max() < 1e-10
        assert L.rotational()[2] == pytest.approx(h, abs=1e-10)
        y = sys.GetOutputPort("measured").Eval(ctx)
        assert np.allclose(y, measured_from_state(nominal, 0.3, q, qd, h), atol=1e-10)  # ReducedModel
        # and the array forms: J q' (Eq. (4-13)) plus the rigid spin about the CM that h_CM adds
        pose = end_effector_pose(nominal, q, 0.3)
        spin = base_rate(nominal, q, qd, h) - base_rate(nominal, q, qd, 0.0)
        reference = jacobian(nominal, q, 0.3) @ qd + spin * np.array([-pose[1], pose[0], 1.0])
        assert np.allclose(y[11:14], reference, atol=1e-10)


def _angle(X):
    """Rotation about z of a RigidTransform, rad."""
    R = X.rotation().matrix()
    return np.arctan2(R[1, 0], R[0, 0])


def _wrapped(a):
    return np.angle(np.exp(1j * np.asarray(a)))


def test_measured_and_state_outputs_are_the_bodies_own_kinematics(rng):
    """The outputs against MultibodyPlant's body poses and spatial velocities: q from the relative
    body rotations, theta0 from the base, the end-effector r3 along link 3 from its CM."""
    p = random_parameters(rng)
    sys, ctx = _mb(p, 2.0)
    pc = sys.plant_context(ctx)
    bodies = sys.handles["bodies"]
    for _ in range(10):
        q, qd, th0 = rng.uniform(-np.pi, np.pi, 3), rng.normal(size=3), rng.uniform(-np.pi, np.pi)
        sys.set_initial_state(ctx, q, qd, th0)
        y = sys.GetOutputPort("measured").Eval(ctx)
        X = [sys.plant.EvalBodyPoseInWorld(pc, b) for b in bodies]
        w = [sys.plant.EvalBodySpatialVelocityInWorld(pc, b).rotational()[2] for b in bodies]
        phi = [_angle(x) for x in X]
        assert np.allclose(_wrapped(y[0:3] - np.diff(phi)), 0.0, atol=1e-12)
        assert np.allclose(y[3:6], np.diff(w), atol=1e-12)
        assert _wrapped(y[6] - phi[0]) == pytest.approx(0.0, abs=1e-12) and y[7] == pytest.approx(w[0], abs=1e-12)
        arm = X[3].rotation().matrix()[:2, 0] * p.r[3]  # link 3's CM to the end-effector
        v3 = sys.plant.EvalBodySpatialVelocityInWorld(pc, bodies[3]).translational()[:2]
        assert np.allclose(y[8:10], X[3].translation()[:2] + arm, atol=1e-12)
        assert _wrapped(y[10] - phi[3]) == pytest.approx(0.0, abs=1e-12)
        assert np.allclose(y[11:13], v3 + w[3] * np.array([-arm[1], arm[0]]), atol=1e-12)
        assert y[13] == pytest.approx(w[3], abs=1e-12)
        s = sys.GetOutputPort("state").Eval(ctx)
        assert np.array_equal(s, y[[6, 0, 1, 2, 7, 3, 4, 5]])  # theta0, q, theta0', q'


def test_measured_is_the_plants_own_port_of_each_context(rng):
    """``measured`` and ``state`` are ports of the MultibodyPlant itself, computed from its cache of
    the context being evaluated (issue #26: no Python system converting the plant's abstract
    body ports at every stage, and no private context): two contexts evaluated in turn keep
    their own values, and the actuation input does not enter them (no algebraic loop through a
    controller)."""
    p = random_parameters(rng)
    sys = MultibodyFFSMSPlant(p, 3.0)
    # the C++ MatrixGain picking q'' out of the plant's v' is evaluated only when read (plant_true);
    # "h_cm" (a constant source) only holds h_CM as a numeric parameter, nothing evaluates it
    assert sorted(s.get_name() for s in sys.GetSystems()) == ["h_cm", "joint_acceleration", "plant", "scene_graph"]
    ctxs = [sys.CreateDefaultContext() for _ in range(2)]
    expected = []
    for ctx in ctxs:
        q, qd, th0 = rng.uniform(-np.pi, np.pi, 3), rng.normal(size=3), rng.uniform(-np.pi, np.pi)
        sys.set_initial_state(ctx, q, qd, th0)
        expected.append(measured_from_state(p, th0, q, qd, 3.0))
    assert np.abs(expected[0] - expected[1]).max() > 0.1
    measured, state = sys.GetOutputPort("measured"), sys.GetOutputPort("state")
    for _ in range(2):
        for ctx, y in zip(ctxs, expected):
            assert np.allclose(measured.Eval(ctx), y, atol=1e-10)
            assert np.array_equal(state.Eval(ctx), measured.Eval(ctx)[[6, 0, 1, 2, 7, 3, 4, 5]])
    tau = sys.GetInputPort("tau")
    tau.FixValue(ctxs[0], [1.0, 2.0, 3.0])
    y0 = measured.Eval(ctxs[0]).copy()
    tau.FixValue(ctxs[0], [-5.0, 0.5, 40.0])
    assert np.array_equal(measured.Eval(ctxs[0]), y0)


@pytest.mark.parametrize("h_cm", [0.0, 4.0])
def test_open_loop_plants_agree_to_1e_12(h_cm):
    """The README's claim: on the same torques the two plants agree to 1e-12 (all 14 measured
    signals, on their common 0.01 s log grid). RK5 at accuracy 1e-12; the log events bound its
    steps to 0.01 s. Measured: 1.3e-15 (h_CM = 0) and 1.8e-15 (h_CM = 4); RK3 at accuracy 1e-10
    gives 1.3e-12, RK5 at 1e-14 1.1e-11 (steps so small that rounding adds up)."""
    runs = {k: simulate_open_loop(plant_kind=k, h_cm=h_cm, accuracy=1e-12, integration_scheme="runge_kutta5")
            for k in ("analytic", "multibody")}
    a, m = runs["analytic"], runs["multibody"]
    assert np.array_equal(a.t, m.t) and a.t[-1] == pytest.approx(6.0) and len(a.t) == 601
    # the motion is non-trivial: joints move by tenths of a radian
    assert np.ptp(a.measured[:, :3], axis=0).min() > 0.05
    assert np.abs(a.measured - m.measured).max() < 1e-12
    # and not by sharing an integration error: an analytic run at 5x smaller steps agrees as well
    # with the multibody one (measured 1.0e-14 for both h_CM), so both are the converged motion
    fine = simulate_open_loop(plant_kind="analytic", h_cm=h_cm, accuracy=1e-12, integration_scheme="runge_kutta5",
                              publish_period=0.002)
    assert np.array_equal(fine.t[::5], m.t)
    assert np.abs(fine.measured[::5] - m.measured).max() < 1e-12


def _cm_and_momentum(sys, xs):
    ctx = sys.plant.CreateDefaultContext()
    cms, moms = [], []
    for x in xs:
        sys.plant.SetPositionsAndVelocities(ctx, x)
        p = sys.plant.CalcCenterOfMassPositionInWorld(ctx)
        L = sys.plant.CalcSpatialMomentumInWorldAboutPoint(ctx, p)
        cms.append(np.linalg.norm(p))
        moms.append(max(np.abs(L.translational()).max(), abs(L.rotational()[2])))
    return max(cms), max(moms)


def test_momentum_and_cm_conserved_under_forced_motion(nominal):
    sys = MultibodyFFSMSPlant(nominal)
    drift = {}
    for acc in (1e-9, 1e-10):
        r = simulate_open_loop(plant_kind="multibody", accuracy=acc)
        cm, mom = _cm_and_momentum(sys, r.multibody_state)
        drift[acc] = cm
        assert mom < 1e-8
        assert cm < 1e-9
    assert drift[1e-10] < drift[1e-9]


def test_acceleration_ports_of_the_two_plants_agree(rng):
    """q'' (acceleration_error: plant_true): the MultibodyPlant's forward dynamics and the analytic
    plant's Eq. (2-56) at one state and torque, an independent pair; the torque feeds through."""
    from ffsms_drake.systems.analytic_plant import AnalyticFFSMSPlant

    p = random_parameters(rng)
    q, qd, th0, tau = rng.uniform(-np.pi, np.pi, 3), rng.normal(size=3), 0.3, rng.normal(size=3) * 10
    out = []
    for sys in (MultibodyFFSMSPlant(p), AnalyticFFSMSPlant(p)):
        ctx = sys.CreateDefaultContext()
        sys.set_initial_state(ctx, q, qd, th0)
        sys.GetInputPort("tau").FixValue(ctx, tau)
        out.append(sys.GetOutputPort("acceleration").Eval(ctx).copy())
        sys.GetInputPort("tau").FixValue(ctx, 2 * tau)
        assert not np.allclose(sys.GetOutputPort("acceleration").Eval(ctx), out[-1])
    assert np.abs(out[0]).max() > 0.1
    assert np.allclose(out[0], out[1], rtol=1e-10, atol=1e-10)


def test_parameters_set_in_the_context_are_those_of_a_plant_built_with_them(nominal, rng):
    """A sweep's reused plant: built on the nominal set, a sample's Table 5-1 set and h_CM put in its
    Context (``set_parameters``). Its state, measured signals and derivatives equal bit for bit those
    of a plant built with that set, and agree with the analytic plant's Eq. (2-56) on it (the 1e-10
    of the cross-checks above); the end-effector's velocity follows the Context's r3 (Drake's own
    frame velocity would shift by the default offset)."""
    from ffsms_drake.systems.analytic_plant import AnalyticFFSMSPlant

    reused = MultibodyFFSMSPlant(nominal)
    ctx = reused.CreateDefaultContext()
    for _ in range(5):
        p, h = random_parameters(rng), float(rng.normal(scale=3.0))
        reused.set_parameters(ctx, p, h)
        fresh, analytic = MultibodyFFSMSPlant(p, h), AnalyticFFSMSPlant(p, h)
        fctx, actx = fresh.CreateDefaultContext(), analytic.CreateDefaultContext()
        q, qd, th0, tau = rng.uniform(-np.pi, np.pi, 3), rng.normal(size=3), rng.uniform(-np.pi, np.pi), rng.normal(size=3)
        out = []
        for sys, c in ((reused, ctx), (fresh, fctx), (analytic, actx)):
            sys.set_initial_state(c, q, qd, th0)
            sys.GetInputPort("tau").FixValue(c, tau)
            out.append([sys.GetOutputPort(k).Eval(c).copy() for k in ("measured", "state", "acceleration")])
        # the reused plant reads E's offset from its Context, the fresh one takes Drake's frame velocity
        assert reused.measurement.offsets_in_context and not fresh.measurement.offsets_in_context
        assert all(np.array_equal(x, y) for x, y in zip(out[0], out[1]))
        assert np.array_equal(reused.GetOutputPort("multibody_state").Eval(ctx),
                              fresh.GetOutputPort("multibody_state").Eval(fctx))
        for x, y in zip(out[0], out[2]):
            assert np.allclose(x, y, rtol=1e-10, atol=1e-10)
        reused.set_parameters(nctx := reused.CreateDefaultContext(), nominal, h)
        reused.set_initial_state(nctx, q, qd, th0)
        assert np.abs(reused.GetOutputPort("measured").Eval(nctx) - out[0][0]).max() > 1e-3  # the set matters
    with pytest.raises(TypeError, match="params must be FFSMSParameters"):
        reused.set_parameters(ctx, {"m": 1})
