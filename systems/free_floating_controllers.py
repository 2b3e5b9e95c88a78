"""Model-based PD, PID and PD + MPC controllers for any free-floating model (n joints).

The Drake-system form of ``ffsms_drake.control.free_floating_law``: a torque-law LeafSystem
that evaluates the controller's own FreeFloatingModel (H*, b*, J*, a_0 from MultibodyPlant
routines) at every integrator stage, in a Diagram with a Drake Integrator for the PID term.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import DiscreteTimeIntegrator, Integrator, MatrixGain

from ffsms_drake.common.checks import positive
from ffsms_drake.control.free_floating_law import FreeFloatingLaw, is_finite
from ffsms_drake.systems.controllers import DynamicSingularityError


class FreeFloatingTorqueLaw(LeafSystem):
    """tau = H* a_cmd + b* (joint space) or H* q''_cmd + b* (Cartesian space), no state.

    .. pydrake_system::

        name: FreeFloatingTorqueLaw
        input_ports:
        - desired
        - measured
        - integral (only with K_I)
        - u_mpc (only with use_mpc)
        output_ports:
        - tau
        - error

    - ``desired`` (3m): [x_d, x_d', x_d''] of the m tracked axes (``FreeFloatingLaw``).
    - ``measured``: the plant's measured vector (``model.signals.MeasuredLayout``: 2n + 8 planar,
      2n + 26 spatial; for the thesis's arm its 14 signals).
    - ``integral`` (m): int e dt; ``u_mpc`` (m): the MPC's auxiliary acceleration.
    - ``tau`` (n): N m (N for a prismatic joint); ``error`` (2m): [e, e'].

    Cartesian space: when the singularity measure (|det J*| for a square J*, else the
    manipulability) falls below ``singularity_threshold``, the torque calculation raises
    ``DynamicSingularityError`` with the time and configuration, which stops the run.
    """

    def __init__(self, law: FreeFloatingLaw, use_mpc: bool = False,
                 singularity_threshold: float | None = None):
        super().__init__()
        if not isinstance(law, FreeFloatingLaw):
            raise TypeError(f"law must be a FreeFloatingLaw, got {type(law).__name__}")
        self.law, self.use_mpc, self.space = law, bool(use_mpc), law.space
        if law.space == "cartesian":
            if singularity_threshold is None:
                raise ValueError("singularity_threshold is needed in Cartesian space")
            singularity_threshold = positive("singularity_threshold", singularity_threshold)
        self.singularity_threshold = singularity_threshold
        m = law.m
        self.desired_port = self.DeclareVectorInputPort("desired", 3 * m)
        self.measured_port = self.DeclareVectorInputPort("measured", law.layout.size)
        self.integral_port = self.DeclareVectorInputPort("integral", m) if law.has_integral else None
        self.u_port = self.DeclareVectorInputPort("u_mpc", m) if self.use_mpc else None
        self.DeclareVectorOutputPort("tau", BasicVector(law.n), self._calc_tau,
                                     prerequisites_of_calc={self.all_input_ports_ticket()})
        self.DeclareVectorOutputPort("error", BasicVector(2 * m), self._calc_error,
                                     prerequisites_of_calc={self.all_input_ports_ticket()})

    def _measured(self, context):
        y = self.measured_port.Eval(context)
        if not is_finite(y):
            raise FloatingPointError(f"{self.get_name()}: non-finite measured signals at "
                                     f"t = {context.get_time():.6f} s")
        return y

    def _calc_error(self, context, output):
        output.SetFromVector(self.law.error(self.desired_port.Eval(context), self._measured(context)))

    def _calc_tau(self, context, output):
        d, y = self.desired_port.Eval(context), self._measured(context)
        z = self.integral_port.Eval(context) if self.integral_port is not None else None
        u = self.u_port.Eval(context) if self.u_port is not None else None
        check = None
        if self.space == "cartesian":
            def check(w):
                if not w >= self.singularity_threshold:
                    L = self.law.layout
                    raise DynamicSingularityError(
                        f"dynamic singularity at t = {context.get_time():.6f} s: singularity measure "
                        f"{w:.3e} < {self.singularity_threshold:g} at q = "
                        f"{np.array2string(np.degrees(y[L.q]), precision=3)} deg")
        output.SetFromVector(self.law.torque(d, y, z, u, check=check))

    def torque_series(self, desired, measured, integral=None, u_mpc=None) -> np.ndarray:
        """The torque (rows per sample, N m) this law outputs for logged inputs (no singularity stop)."""
        rows = []
        for i in range(len(desired)):
            z = None if integral is None else integral[i]
            u = None if u_mpc is None else u_mpc[i]
            rows.append(self.law.torque(desired[i], measured[i], z, u))
        return np.array(rows)


class FreeFloatingController(Diagram):
    """Model-based PD, PID (with K_I) or PD + MPC controller of a FreeFloatingModel.

    .. pydrake_system::

        name: FreeFloatingController
        input_ports:
        - desired
        - measured
        - u_mpc (only with use_mpc)
        output_ports:
        - tau
        - error
        - integral (only with K_I)

    Ports as :class:`FreeFloatingTorqueLaw`; ``integral`` (m) the PID state int e dt.
    Continuous state: int e (m) for PID, else none; with ``integral_time_step`` a
    forward-Euler sum at that period (a Drake DiscreteTimeIntegrator) instead.

    Args:
        law: the FreeFloatingLaw (the controller's model, space, gains).
        use_mpc: add the ``u_mpc`` input.
        singularity_threshold: Cartesian space: the refusal threshold of the singularity measure.
        integral_time_step: None (exact integral) or the period of a forward-Euler sum, s.
    """

    def __init__(self, law: FreeFloatingLaw, use_mpc: bool = False,
                 singularity_threshold: float | None = None, integral_time_step: float | None = None):
        super().__init__()
        builder = DiagramBuilder()
        tl = self.law = builder.AddNamedSystem("law", FreeFloatingTorqueLaw(law, use_mpc, singularity_threshold))
        self.space, self.use_mpc = law.space, bool(use_mpc)
        builder.ExportInput(tl.GetInputPort("desired"), "desired")
        builder.ExportInput(tl.GetInputPort("measured"), "measured")
        if use_mpc:
            builder.ExportInput(tl.GetInputPort("u_mpc"), "u_mpc")
        builder.ExportOutput(tl.GetOutputPort("tau"), "tau")
        builder.ExportOutput(tl.GetOutputPort("error"), "error")
        self._integrator = None
        if law.has_integral:
            m = law.m
            if integral_time_step is None:
                integ = Integrator(m)
            else:
                integ = DiscreteTimeIntegrator(m, positive("integral_time_step", integral_time_step))
            self._integrator = builder.AddNamedSystem("integral", integ)
            # e is the first half of [e, e'], picked in C++
            pick = builder.AddNamedSystem("position_error", MatrixGain(np.eye(m, 2 * m)))
            builder.Connect(tl.GetOutputPort("error"), pick.get_input_port())
            builder.Connect(pick.get_output_port(), integ.get_input_port())
            builder.Connect(integ.get_output_port(), tl.GetInputPort("integral"))
            builder.ExportOutput(integ.get_output_port(), "integral")
        builder.BuildInto(self)


__all__ = ["FreeFloatingController", "FreeFloatingTorqueLaw"]
