import numpy as np
import pytest

from ffsms_drake.diagrams.open_loop import simulate_open_loop
from ffsms_drake.model.dynamics import mass_matrix
from ffsms_drake.model.kinematics import end_effector_velocity, generalized_jacobian, jacobian
from ffsms_drake.model.signals import MEASURED_NAMES, measured_from_state
from ffsms_drake.systems.multibody_plant import MultibodyFFSMSPlant
from tests.helpers import random_parameters

Q0 = np.radians([45.0, 110.0, 40.0])


def _mb(params, h=0.0):
    sys = MultibodyFFSMSPlant(params, h)
    return sys, sys.CreateDefaultContext()


def test_ports_and_sizes(nominal):
    sys, ctx = _mb(nominal)
    assert sys.num_input_ports() == 1 and sys.GetInputPort("tau").size() == 3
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
        assert np.allclose(y, measured_from_state(nominal, 0.3, q, qd, h), atol=1e-10)
        assert np.allclose(y[11:14], end_effector_velocity(nominal, q, qd, 0.3, h), atol=1e-10)


@pytest.mark.parametrize("h_cm", [0.0, 4.0])
def test_open_loop_plants_agree(h_cm):
    """Same torques, both plants, RK3 at accuracy 1e-10: q, theta0, pose within 1e-7."""
    runs = {k: simulate_open_loop(plant_kind=k, h_cm=h_cm, accuracy=1e-10) for k in ("analytic", "multibody")}
    a, m = runs["analytic"], runs["multibody"]
    assert np.array_equal(a.t, m.t) and a.t[-1] == pytest.approx(6.0)
    # the motion is non-trivial: joints move by tenths of a radian
    assert np.ptp(a.measured[:, :3], axis=0).min() > 0.05
    diff = np.abs(a.measured - m.measured)
    assert diff[:, [0, 1, 2, 6, 8, 9, 10]].max() < 1e-7
    assert diff.max() < 1e-7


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
