"""Numeric parameters in the Context that a hot calc reads only once they may differ from their defaults.

A sweep changes a sample's plant and model through numeric parameters in the Context (Drake's
idiom: one diagram, many Contexts). Reading them costs Python->C++ calls at every integrator stage:
on the thesis arm's analytic plant and its closed-form laws that was 17-20 % of a whole S1 or
Section 4.5 run (``benchmarks/instructions.py``), for runs whose parameters never leave their
defaults. A system with this mixin keeps its defaults' evaluation and reads the Context only after
its parameters *may* have moved: once its ``set_*`` method wrote one (any Context of the system), or
once the Simulator's initialization found a Context whose parameters are not bit for bit the
defaults (an initialization publish event, so a parameter changed through Drake's own
``get_mutable_numeric_parameter`` before the run starts is read too). The flag only ever goes from
"defaults" to "read the Context": it decides how fast, never what, a calc computes. What it does not
see is a parameter changed through Drake's raw API in the middle of a run (between two ``AdvanceTo``
calls of one Simulator); the systems' ``set_*`` methods are the way to do that.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, EventStatus


class WatchedParameters:
    """Mixin for a LeafSystem: :meth:`_declare_watched_parameter` instead of ``DeclareNumericParameter``,
    :attr:`parameters_moved` in the hot calcs, :meth:`_mark_parameters_moved` in every setter."""

    #: whether a Context may hold parameters other than the defaults (then calcs read the Context)
    parameters_moved = False

    def _declare_watched_parameter(self, default) -> int:
        """Declare a numeric parameter with value ``default``; its index."""
        default = np.array(default, dtype=float)
        index = self.DeclareNumericParameter(BasicVector(default))
        if "_watched" not in self.__dict__:
            self._watched = []
            self.DeclareInitializationPublishEvent(self._watch_parameters)
        self._watched.append((index, default.tobytes()))
        return index

    def _mark_parameters_moved(self) -> None:
        """From now on the calcs read their parameters from the Context."""
        self.parameters_moved = True

    def _watch_parameters(self, context) -> EventStatus:
        """At the Simulator's initialization: a Context whose parameters are not the defaults (bit for
        bit) makes the calcs read them."""
        if not self.parameters_moved:
            for index, default in self._watched:
                if context.get_numeric_parameter(index).value().tobytes() != default:
                    self._mark_parameters_moved()
                    break
        return EventStatus.DidNothing()


__all__ = ["WatchedParameters"]
