"""The NMPC's optimal-control problem (ffsms_drake.mpc.nmpc): settings checks, dynamics at the
nodes, torque limits, warm start."""

from __future__ import annotations

import numpy as np
import pytest

from ffsms_drake.model.discrete_model import DiscreteFFSMSModel
from ffsms_drake.model.parameters import FFSMSParameters
from ffsms_drake.mpc.nmpc import NMPCSettings, NMPCSolution, NonlinearMPC
from ffsms_drake.planning.quintic import QuinticTrajectory

PARAMS = FFSMSParameters.nominal()
JOINT_PATH = QuinticTrajectory.from_boundary(6.0, np.radians([45.0, 110.0, 40.0]), np.radians([20.0, 70.0, -60.0]))


def _reference(ocp, traj, t0):
    return np.array([np.concatenate(traj.evaluate(t0 + k * ocp.dt)[:2]) for k in range(ocp.N + 1)])


def _joint_problem(ocp, t0=2.0, offset=1e-4):
    yref = _reference(ocp, JOINT_PATH, t0)
    x0 = np.concatenate([[0.1], yref[0, :3] + offset, yref[0, 3:]])
    return x0, yref


@pytest.mark.parametrize("field, value", [
    ("horizon", 0.0), ("horizon", float("nan")), ("intervals", 0), ("intervals", 2.5), ("substeps", 0),
    ("q_position", (1.0, -1.0, 1.0)), ("q_rate", (1.0, 2.0)), ("r_rate", "x"), ("terminal_factor", -1.0),
    ("tau_max", (10.0, 0.0, 10.0)), ("solver", "cplex"), ("max_iterations", 0), ("tolerance", 0.0),
    ("time_budget", -1.0),
])
def test_bad_settings_name_the_field(field, value):
    with pytest.raises(ValueError) as e:
        NMPCSettings(**{field: value})
    msg = str(e.value)
    assert f"NMPCSettings.{field}" in msg and "\n" not in msg


def test_bad_constructor_arguments():
    with pytest.raises(ValueError, match="space"):
        NonlinearMPC(PARAMS, "task", NMPCSettings())
    with pytest.raises(ValueError, match="settings"):
        NonlinearMPC(PARAMS, "joint", {"horizon": 1.0})


@pytest.mark.parametrize("solver", ["ipopt", "snopt"])
def test_solution_satisfies_the_dynamics_at_the_nodes(solver):
    s = NMPCSettings(solver=solver, tolerance=1e-10, substeps=2)
    ocp = NonlinearMPC(PARAMS, "joint", s)
    x0, yref = _joint_problem(ocp)
    d = np.array([12.0, 6.0, 4.0])
    sol = ocp.solve(x0, yref, np.zeros(3), d)
    assert isinstance(sol, NMPCSolution) and sol.success, sol.status
    assert sol.u.shape == (ocp.N, 3) and sol.x.shape == (ocp.N + 1, 7)
    np.testing.assert_array_equal(sol.x[0], x0)
    # recomputed independently with the model's own f (its public, checked interface)
    model = DiscreteFFSMSModel(PARAMS, s.horizon / s.intervals, substeps=2)
    defects = [np.abs(sol.x[k + 1] - model.f(sol.x[k], sol.u[k] + d)).max() for k in range(ocp.N)]
    assert max(defects) < 1e-8
    assert sol.max_defect == pytest.approx(max(defects), abs=1e-12)
    # and it is an optimum worth having: the 1e-4 rad start error is removed at the nodes
    assert np.abs(sol.x[-1, 1:4] - yref[-1, :3]).max() < 1e-5


def test_cartesian_problem_tracks_the_pose():
    ocp = NonlinearMPC(PARAMS, "cartesian", NMPCSettings())
    traj = QuinticTrajectory.from_boundary(6.0, [0.2675, 1.9220, np.radians(195.0)], [-2.0, 1.8, np.radians(170.0)])
    yref = _reference(ocp, traj, 0.0)
    x0 = np.concatenate([[0.0], np.radians([45.0, 110.0, 40.0]), np.zeros(3)])  # the start of S1 (elbow +1)
    model = DiscreteFFSMSModel(PARAMS, ocp.dt)
    d = np.array([12.0, 6.0, 4.0])
    sol = ocp.solve(x0, yref, np.zeros(3), d)
    assert sol.success, sol.status
    assert sol.max_defect < 1e-8
    # the start (IK of the rounded Table 5-2 pose) is 4e-6 m off the path; the plan closes the gap
    pose = np.array([model.h(x)[8:11] for x in sol.x])
    gap = np.abs(pose - yref[:, :3]).max(axis=1)
    assert gap[0] > 3e-6 and gap[-1] < 1e-6
    # the dynamics see u + d only: told of d, the plan shifts by -d (up to the small torque-change cost)
    blind = ocp.solve(x0, yref, np.zeros(3))
    assert np.abs(sol.u + d - blind.u).max() < 0.5  # against |d| = 12 N m


def test_torque_limits_are_respected():
    tm = (5.0, 5.0, 5.0)
    ocp = NonlinearMPC(PARAMS, "joint", NMPCSettings(tau_max=tm))
    x0, yref = _joint_problem(ocp, offset=1e-3)  # needs far more than 5 N m to remove in 1/16 s
    free = NonlinearMPC(PARAMS, "joint", NMPCSettings()).solve(x0, yref, np.zeros(3))
    assert np.abs(free.u).max() > 20.0
    sol = ocp.solve(x0, yref, np.zeros(3))
    assert sol.success, sol.status
    assert np.abs(sol.u).max() <= 5.0 + 1e-6
    assert np.abs(sol.u).max() > 4.9  # the box is active


def test_warm_start_shift_and_a_tiny_time_budget():
    ocp = NonlinearMPC(PARAMS, "joint", NMPCSettings())
    U = np.arange(ocp.N * 3, dtype=float).reshape(ocp.N, 3)
    np.testing.assert_array_equal(ocp.shift_plan(U, ocp.dt), np.vstack([U[1:], U[-1:]]))
    np.testing.assert_array_equal(ocp.shift_plan(U, 0.0), U)
    np.testing.assert_array_equal(ocp.shift_plan(U, 10.0), np.tile(U[-1], (ocp.N, 1)))
    x0, yref = _joint_problem(ocp)
    first = ocp.solve(x0, yref, np.zeros(3))
    again = ocp.solve(x0, yref, np.zeros(3), warm_start=first, elapsed=0.0)
    assert again.success and again.evaluations <= first.evaluations
    np.testing.assert_allclose(again.u, first.u, atol=1e-3)
    late = NonlinearMPC(PARAMS, "joint", NMPCSettings(time_budget=1e-7)).solve(x0, yref, np.zeros(3))
    assert not late.success and "time budget" in late.status


def test_a_diverged_state_is_refused_not_solved():
    # a loop that has blown up: the solvers must not see the overflowing program (IPOPT crashed on one)
    ocp = NonlinearMPC(PARAMS, "joint", NMPCSettings())
    x0, yref = _joint_problem(ocp)
    x0 = x0 * 1e140
    sol = ocp.solve(x0, yref, np.zeros(3))
    assert not sol.success and sol.status.startswith("not solved")
    assert np.all(np.isnan(sol.u))
