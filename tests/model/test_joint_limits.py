"""Joint limits as numbers: ffsms_drake.model.joint_limits (excursions) and the exact crossing of a
quintic joint path, ffsms_drake.planning.path_check.quintic_limit_exit."""

import numpy as np
import pytest

from ffsms_drake.model.joint_limits import JointLimits
from ffsms_drake.planning.path_check import quintic_limit_exit
from ffsms_drake.planning.quintic import QuinticTrajectory

INF = np.inf


def test_excursion_is_signed_and_zero_inside():
    lim = JointLimits(("a", "b", "c"), np.array([-1.0, -INF, 0.0]), np.array([1.0, INF, 0.5]), (False, False, True))
    assert lim.excursion([1.5, 100.0, -0.25]).tolist() == [0.5, 0.0, -0.25]
    assert lim.excursion([0.0, -1e9, 0.5]).tolist() == [0.0, 0.0, 0.0]
    assert lim.finite() == {"a": [pytest.approx(-57.29577951308232), pytest.approx(57.29577951308232)], "c": [0.0, 0.5]}
    assert lim.limit_text(2, -1) == "lower limit 0 m" and lim.limit_text(0, 1) == "upper limit 57.2958 deg"


def test_a_quintic_crosses_a_limit_at_the_root_of_its_polynomial():
    tr = QuinticTrajectory.from_boundary(2.0, [0.0, 1.0], [1.0, -1.0])  # axis 1 falls from 1 to -1
    t, i, side = quintic_limit_exit(tr, 2.0, [-INF, -0.5], [INF, INF])
    s = t / 2.0
    assert (i, side) == (1, -1) and 1.0 - 2.0 * s**3 * (10 - 15 * s + 6 * s**2) == pytest.approx(-0.5, abs=1e-12)
    assert quintic_limit_exit(tr, 2.0, [-INF, -1.0], [1.0, INF], 1e-9) is None  # ends exactly on both limits
    assert quintic_limit_exit(tr, 2.0, [-INF, -INF], [0.5, INF])[:2] == (pytest.approx(1.0), 0)  # the midpoint


def test_a_start_beyond_a_limit_exits_at_zero_and_the_earliest_exit_wins():
    tr = QuinticTrajectory.from_boundary(1.0, [0.0, 2.0], [1.0, 2.0])
    assert quintic_limit_exit(tr, 1.0, [-INF, -INF], [0.5, 1.5]) == (0.0, 1, 1)


def test_motion_past_t_f_at_the_final_rate_is_checked_up_to_t_end():
    tr = QuinticTrajectory.from_boundary(1.0, [0.0], [1.0], vf=[1.0])  # moves on at 1 rad/s after t_f
    assert quintic_limit_exit(tr, 1.0, [-INF], [1.5]) is None
    t, i, side = quintic_limit_exit(tr, 3.0, [-INF], [1.5])
    assert (i, side) == (0, 1) and t == pytest.approx(1.5, abs=1e-12)
