"""The reduced dynamics of one parameter set with a memo: the hot path of plants and controllers.

The closed forms themselves (Eq. (2-28), Eq. (2-56), Eq. (2-57), Eq. (2-9), Eq. (2-37), Eq. (4-20))
are ``ffsms_drake.model.thesis_arm``'s, written once in scalars; this class holds one parameter
set's coefficients (or an ensemble's, ``ReducedModel.stack``: arrays of one entry per member,
each member's numbers bit for bit those of a float evaluation) and remembers the last
evaluation. AutoDiffXd callers (the discrete model, ``ThesisArmModel``) call ``thesis_arm``
directly: the memo compares values only and would hand out stale derivatives.

One evaluation serves every output at the same (q, q', h_CM): the plant asks for its
measured signals and then for its derivatives at each integrator stage, so the model
memoizes the last two states it saw (two: with measurement noise, a controller sharing the
model asks at the noisy state between the plant's two calls). The memo's rule:

- the key is every input of the evaluation, (q1, q2, q3, q1', q2', q3', h_CM), compared
  exactly (floats by ==, arrays elementwise, so NaN never hits); the parameters are not in
  the key because a model never changes them: a ReducedModel is immutable after
  construction (``stack`` builds a new one, and stacked coefficient arrays are read-only);
- float and array calls never share an entry, and array entries copy their key and hand
  out read-only results, so no caller can alias or alter what is cached;
- what it saves (``benchmarks/memo.py``, S1 PD + MPC, analytic plant): of 73,731 calls
  only 18,433 evaluate (one per integrator stage; the rest are the same stage's other
  outputs), and the run takes 0.66 of its time without the memo, with identical results.
"""

from __future__ import annotations

import functools

import numpy as np

from ffsms_drake.model import thesis_arm as arm
from ffsms_drake.model.parameters import FFSMSParameters

# bound once: the hot path calls them at every integrator stage (no module attribute lookups)
_evaluate, _rates, _joint_torque, _measured = arm.evaluate, arm.rates, arm.joint_torque, arm.measured


def _same_key(a, b) -> bool:
    """Equal memo keys of arrays (elementwise; NaN never equals)."""
    return all(np.array_equal(x, y) for x, y in zip(a, b))


def _frozen_copy(values):
    """Read-only copies of the arrays in ``values`` (the memo key must not alias its callers' arrays)."""
    out = []
    for v in values:
        if isinstance(v, np.ndarray):
            v = v.copy()
            v.setflags(write=False)
        out.append(v)
    return tuple(out)


def _read_only(value):
    """``value`` (an array, or a tuple of them) made read-only in place: results the memo hands out."""
    for v in value if isinstance(value, tuple) else (value,):
        if isinstance(v, np.ndarray):
            v.setflags(write=False)
    return value


class ReducedModel:
    """H, C* q' + g_h, theta0', end-effector kinematics and the control laws, for one parameter set.

    Args:
        params: the parameter set (the plant's, or a controller's "hat" model).

    Every method takes and returns floats (tuples); q in rad, q' in rad/s,
    torques in N m, lengths in m. A model from :meth:`stack` takes arrays of
    one entry per member instead, and returns arrays.
    """

    __slots__ = ("_params", "_coef", "_last", "_prev", "_last_array")

    def __init__(self, params: FFSMSParameters):
        if not isinstance(params, FFSMSParameters):
            raise TypeError(f"params must be FFSMSParameters, got {type(params).__name__}")
        self._setup(params, arm.coefficients(params))

    def _setup(self, params, coef):
        """Set the fixed coefficients once; nothing rewrites them afterwards."""
        self._params, self._coef = params, coef
        # two memo slots for floats (with noisy measurements the law's (q, q') comes between the
        # plant's two calls), one for arrays: a float key is never compared with an array key
        self._last = self._prev = self._last_array = None

    @property
    def params(self):
        """The parameter set (a tuple of them for a model from :meth:`stack`)."""
        return self._params

    @property
    def coefficients(self) -> arm.Coefficients:
        """The ``thesis_arm.Coefficients`` the model evaluates with."""
        return self._coef

    @classmethod
    def stack(cls, params_list) -> "ReducedModel":
        """A new model for an ensemble: parameter set k drives entry k of every array argument."""
        params_list = tuple(params_list)
        if not params_list or not all(isinstance(p, FFSMSParameters) for p in params_list):
            raise TypeError("params_list must be a non-empty sequence of FFSMSParameters")
        m = cls.__new__(cls)
        m._setup(params_list, arm.stacked_coefficients(params_list))
        return m

    def _core(self, q1, q2, q3, u1, u2, u3, h) -> arm.Core:
        key = (q1, q2, q3, u1, u2, u3, h)
        if isinstance(q1, np.ndarray):
            c = self._last_array
            if c is not None and _same_key(c.key, key):
                return c
            c = _evaluate(self._coef, q1, q2, q3, u1, u2, u3, h)
            # the memo copies its key and hands out read-only arrays: no aliasing either way
            for name in arm.Core.__slots__[:-1]:
                _read_only(getattr(c, name))
            c.key = _frozen_copy(key)
            self._last_array = c
            return c
        c = self._last
        if c is not None and c.key == key:
            return c
        c = self._prev
        if c is not None and c.key == key:
            return c
        c = _evaluate(self._coef, q1, q2, q3, u1, u2, u3, h)
        c.key = key
        self._prev, self._last = self._last, c
        return c

    def bias(self, q, qdot, h_cm: float = 0.0):
        """(H as (H11, H12, H13, H22, H23, H33), b = C* q' + g_h, theta0'), Eq. (2-28), Eq. (2-56), Eq. (2-57)."""
        c = self._core(q[0], q[1], q[2], qdot[0], qdot[1], qdot[2], h_cm)
        return c.H, c.b, c.th0d

    def rates(self, q, qdot, tau, h_cm: float = 0.0):
        """(theta0', q1'', q2'', q3''): q'' = H^-1 (tau - C* q' - g_h), Eq. (2-56)."""
        return _rates(self._core(q[0], q[1], q[2], qdot[0], qdot[1], qdot[2], h_cm), tau)

    def joint_torque(self, q, qdot, a_cmd, h_cm: float = 0.0):
        """tau = H a_cmd + C* q' + g_h, Eq. (4-3), Eq. (4-6), Eq. (4-8)."""
        return _joint_torque(self._core(q[0], q[1], q[2], qdot[0], qdot[1], qdot[2], h_cm), a_cmd)

    def measured(self, theta0, q, qdot, h_cm: float = 0.0):
        """The 14 measured signals of Section 4.4 (layout ``signals.MEASURED_NAMES``), a list.

        End-effector pose, Eq. (2-9), and rates, Eq. (2-20) to Eq. (2-21), from the system CM,
        with theta0' from Eq. (2-28).
        """
        c = self._core(q[0], q[1], q[2], qdot[0], qdot[1], qdot[2], h_cm)
        return _measured(self._coef, c, theta0, q, qdot)

    def jacobian_star_and_dot(self, q, qdot):
        """(J*, J*', det J*) as row-major 9-tuples and a float, Eq. (2-37), Eq. (2-38)."""
        c = self._core(q[0], q[1], q[2], qdot[0], qdot[1], qdot[2], 0.0)
        return arm.jacobian_star_and_dot(self._coef, c, qdot)

    def coriolis_times(self, q, qdot, v):
        """C*(q, q') v for h_CM = 0: the Christoffel form of H, Eq. (2-57), applied to any v
        (``thesis_arm.polar_bias``)."""
        return arm.polar_bias(self._core(q[0], q[1], q[2], qdot[0], qdot[1], qdot[2], 0.0), v)

    def cartesian_torque(self, jac, q, qdot, theta0, theta0dot, a_cmd, xdot):
        """tau = J^T [H_x a_cmd + C_x* x'] of Eq. (4-19) to Eq. (4-20), for h_CM = 0 (Section 4.3.1).

        Args:
            jac: ``jacobian_star_and_dot(q, qdot)``; its det J* must be non-zero.
        """
        c = self._core(q[0], q[1], q[2], qdot[0], qdot[1], qdot[2], 0.0)
        return arm.cartesian_torque(c, jac, theta0, theta0dot, a_cmd, xdot)


@functools.lru_cache(maxsize=256)
def reduced_model(params: FFSMSParameters) -> ReducedModel:
    """The shared :class:`ReducedModel` of ``params`` (for the functional API)."""
    return ReducedModel(params)
