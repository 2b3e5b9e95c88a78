"""The quintic trajectory planner as a Drake source system."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import Value
from pydrake.systems.framework import BasicVector, Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from ffsms_drake.planning.quintic import QuinticTrajectory


class QuinticPlanner(Diagram):
    """Desired position, velocity and acceleration of each axis from a quintic.

    .. pydrake_system::

        name: QuinticPlanner
        output_ports:
        - desired

    ``desired`` (3n): [p_1..p_n, p_1'..p_n', p_1''..p_n''] at the context's
    time: Eq. (4-27) to Eq. (4-28) on [0, t_f] and constant velocity after t_f
    (see :class:`ffsms_drake.planning.quintic.QuinticTrajectory`), up to ``t_end``.
    The same planner serves joint space (rad) and Cartesian space (m, m, rad).
    No inputs, no state. Built as Drake's TrajectorySource over a
    PiecewisePolynomial, so it is evaluated in C++ (4 us instead of 18 us for
    the equivalent Python LeafSystem, at every integrator stage).

    Args:
        trajectory: the per-axis quintic.
        t_end: s, end of the constant-velocity piece (default 10^4 s).
    """

    def __init__(self, trajectory: QuinticTrajectory, t_end: float = 1e4):
        super().__init__()
        self.trajectory = trajectory
        builder = DiagramBuilder()
        src = builder.AddNamedSystem("trajectory", TrajectorySource(
            trajectory.to_piecewise_polynomial(t_end), output_derivative_order=2,
            zero_derivatives_beyond_limits=True))
        builder.ExportOutput(src.get_output_port(), "desired")
        builder.BuildInto(self)


class PathPlanner(LeafSystem):
    """Desired values and rates from a path held in the Context: a path that a sweep's sample changes.

    .. pydrake_system::

        name: PathPlanner
        output_ports:
        - desired

    ``desired`` (3n): [p, p', p''] of the path's n axes at the context's time (rad or m, and their
    rates), for a path planned on the sample's own plant: a file robot's Cartesian quintic (it
    starts at the end-effector pose of that plant) or an optimized joint path (issue #20). After
    the path's end its last value with zero rates, as Drake's TrajectorySource with
    ``zero_derivatives_beyond_limits``, whose arithmetic it repeats (the path's
    PiecewisePolynomial and its derivatives from ``MakeDerivative``, evaluated by Drake): the
    same values bit for bit. No inputs, no state.

    Abstract parameter (in the Context, so one diagram serves a sweep's samples): the path,
    default ``path``; :meth:`set_path` sets it. One Python call a stage: ~35 000 instructions more
    than the TrajectorySource of :class:`QuinticPlanner` (valgrind: 58 000 against 23 000 a
    SetTime + Eval from Python; ~3 % of a planar 4-joint Cartesian stage), which is why the paths
    fixed by the configuration keep that one.

    Args:
        path: a PiecewisePolynomial (C2), e.g. ``QuinticTrajectory.to_piecewise_polynomial()`` or
            ``PlannedPath.to_piecewise_polynomial()``.
    """

    def __init__(self, path):
        super().__init__()
        self.path = path
        self.n = path.rows()
        self._path_index = self.DeclareAbstractParameter(Value(_with_derivatives(path)))
        self.DeclareVectorOutputPort("desired", BasicVector(3 * self.n), self._calc_desired,
                                     prerequisites_of_calc={self.time_ticket(), self.all_parameters_ticket()})

    def set_path(self, context, path) -> None:
        """Put ``path`` (a PiecewisePolynomial with this planner's number of axes) in its ``context``."""
        if path.rows() != self.n or path.cols() != 1:
            raise ValueError(f"the path must have {self.n} rows and one column, got {path.rows()} x {path.cols()}")
        context.get_mutable_abstract_parameter(self._path_index).set_value(_with_derivatives(path))

    def path_of(self, context):
        """The path (PiecewisePolynomial) in this planner's ``context``."""
        return context.get_abstract_parameter(self._path_index).get_value()[0]

    def _calc_desired(self, context, output):
        t = context.get_time()
        p, stacked = context.get_abstract_parameter(self._path_index).get_value()
        if t < p.start_time() or t > p.end_time():  # TrajectorySource's zero_derivatives_beyond_limits
            output.SetFromVector(np.concatenate([p.value(t)[:, 0], np.zeros(2 * self.n)]))
        else:
            output.SetFromVector(stacked.value(t)[:, 0])


def _with_derivatives(path) -> tuple:
    """(path, [path; path'; path'']): the derivatives made as TrajectorySource makes them, stacked into
    one PiecewisePolynomial on the same breaks (one evaluation a stage instead of three; each entry
    is the same polynomial at the same local time, so the same value)."""
    d1, d2 = path.MakeDerivative(1), path.MakeDerivative(2)
    stacked = [np.vstack([path.getPolynomialMatrix(i), d1.getPolynomialMatrix(i), d2.getPolynomialMatrix(i)])
               for i in range(path.get_number_of_segments())]
    return (path, PiecewisePolynomial(stacked, path.get_segment_times()))
