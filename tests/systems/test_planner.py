import numpy as np
import pytest

from ffsms_drake.planning.quintic import QuinticTrajectory, quintic_coefficients
from ffsms_drake.systems.planner import QuinticPlanner


def test_coefficients_meet_all_six_boundary_conditions(rng):
    for _ in range(20):
        tf = rng.uniform(0.5, 10)
        b = rng.normal(size=(6, 3))
        tr = QuinticTrajectory.from_boundary(tf, *b)
        for t, (p, v, a) in ((0.0, b[[0, 2, 4]]), (tf, b[[1, 3, 5]])):
            pt, vt, at = tr.evaluate(t)
            assert np.allclose(pt, p, atol=1e-10) and np.allclose(vt, v, atol=1e-10)
            assert np.allclose(at, a, atol=1e-9)


def test_table_4_1_coefficients_closed_form():
    # rest-to-rest quintic: p0 + dp (10 s^3 - 15 s^4 + 6 s^5), s = t / tf
    c = quintic_coefficients(6.0, 45.0, 20.0)
    dp, tf = -25.0, 6.0
    assert c == pytest.approx([45, 0, 0, 10 * dp / tf**3, -15 * dp / tf**4, 6 * dp / tf**5])


def test_continues_at_final_velocity_after_tf():
    tr = QuinticTrajectory.from_boundary(6.0, [-2.3, 1.85, 0.0], [-2.0, 1.8, 0.1],
                                         vf=[0.0492, -0.0087, 0.0])
    p6, v6, _ = tr.evaluate(6.0)
    p8, v8, a8 = tr.evaluate(8.0)
    assert np.allclose(v8, v6) and np.allclose(a8, 0.0)
    assert np.allclose(p8, p6 + 2.0 * v6)
    assert np.allclose(tr.evaluate(-1.0)[0], tr.evaluate(0.0)[0])


def test_bad_tf():
    with pytest.raises(ValueError, match="t_f must be"):
        quintic_coefficients(0.0, 1.0, 2.0)


def test_planner_system_ports_and_values():
    tr = QuinticTrajectory.from_boundary(6.0, np.radians([45, 110, 40]), np.radians([20, 70, -60]))
    sys = QuinticPlanner(tr)
    ctx = sys.CreateDefaultContext()
    assert sys.num_input_ports() == 0 and sys.get_output_port().size() == 9
    assert ctx.num_total_states() == 0
    ctx.SetTime(3.0)
    y = sys.get_output_port().Eval(ctx)
    p, v, a = tr.evaluate(3.0)
    assert np.allclose(y, np.concatenate([p, v, a]))
    # midpoint of a rest-to-rest quintic: halfway, peak speed 15/8 dp/tf, zero acceleration
    assert np.allclose(y[0:3], np.radians([32.5, 90, -10]))
    assert np.allclose(y[3:6], 15 / 8 * np.radians([-25, -40, -100]) / 6)
    assert np.allclose(y[6:9], 0.0, atol=1e-12)


def test_planner_system_continues_after_tf():
    tr = QuinticTrajectory.from_boundary(6.0, [-2.3, 1.85, 0.0], [-2.0, 1.8, 0.1], vf=[0.0492, -0.0087, 0.0])
    sys = QuinticPlanner(tr)
    ctx = sys.CreateDefaultContext()
    for t in (0.0, 2.5, 6.0, 7.0, 30.0):
        ctx.SetTime(t)
        p, v, a = tr.evaluate(t)
        assert np.allclose(sys.GetOutputPort("desired").Eval(ctx), np.concatenate([p, v, a]), atol=1e-12)
    with pytest.raises(ValueError, match="t_end must exceed t_f"):
        QuinticPlanner(tr, t_end=5.0)


def test_path_planner_repeats_the_trajectory_source_bit_for_bit_and_holds_its_path_in_the_context():
    """PathPlanner gives what Drake's TrajectorySource gives for the same PiecewisePolynomial (inside the
    path, at its ends and beyond them, where the rates are zero), and a path set in one Context
    changes that Context only."""
    from pydrake.systems.primitives import TrajectorySource

    from ffsms_drake.systems.planner import PathPlanner

    a = QuinticTrajectory.from_boundary(6.0, [-2.3, 1.85, 0.0], [-2.0, 1.8, 0.1], vf=[0.05, -0.01, 0.0])
    b = QuinticTrajectory.from_boundary(6.0, [-2.1, 1.7, 0.2], [-2.0, 1.8, 0.1])
    pa, pb = a.to_piecewise_polynomial(20.0), b.to_piecewise_polynomial(20.0)
    sys = PathPlanner(pa)
    ctx, other = sys.CreateDefaultContext(), sys.CreateDefaultContext()
    sys.set_path(ctx, pb)
    for path, c in ((pa, other), (pb, ctx)):
        src = TrajectorySource(path, output_derivative_order=2, zero_derivatives_beyond_limits=True)
        sc = src.CreateDefaultContext()
        for t in (-1.0, 0.0, 1e-3, 2.5, 6.0, 7.25, 20.0, 25.0):
            sc.SetTime(t)
            c.SetTime(t)
            assert np.array_equal(sys.GetOutputPort("desired").Eval(c), src.get_output_port().Eval(sc)), t
    assert sys.path_of(ctx) is pb  # a new Context holds a copy of the default path
    assert np.array_equal(sys.path_of(other).value(3.0), pa.value(3.0))
    with pytest.raises(ValueError, match="must have 3 rows"):
        sys.set_path(ctx, QuinticTrajectory.from_boundary(1.0, [0.0], [1.0]).to_piecewise_polynomial())
