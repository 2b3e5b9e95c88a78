"""The quintic trajectory planner as a Drake source system."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from ffsms_drake.planning import QuinticTrajectory


class QuinticPlanner(LeafSystem):
    """Desired position, velocity and acceleration of each axis from a quintic.

    .. pydrake_system::

        name: QuinticPlanner
        output_ports:
        - desired

    ``desired`` (3n): [p_1..p_n, p_1'..p_n', p_1''..p_n''] at the context's
    time, Eqs. (4-27)-(4-28) on [0, t_f] and constant velocity afterwards
    (see :class:`ffsms_drake.planning.QuinticTrajectory`). The same planner
    serves joint space (rad) and Cartesian space (m, m, rad). No state, no
    inputs; the output depends on time only.

    Args:
        trajectory: the per-axis quintic.
    """

    def __init__(self, trajectory: QuinticTrajectory):
        super().__init__()
        self.trajectory = trajectory
        n = trajectory.num_axes
        self.DeclareVectorOutputPort("desired", BasicVector(3 * n), self._calc,
                                     prerequisites_of_calc={self.time_ticket()})

    def _calc(self, context, output):
        p, v, a = self.trajectory.evaluate(context.get_time())
        output.SetFromVector(np.concatenate([p, v, a]))
