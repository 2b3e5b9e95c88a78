"""Constraints of the Laguerre MPC at one sample, Section 3.3, and their schedule.

Every builder returns ``(A_cons, b)`` with ``A_cons eta <= b`` in the decision
variables eta of the design (Eq. (3-34)); rows whose bound is infinite are
left out, so a one-sided limit gives one row.

Input amplitude, Eq. (3-44) to Eq. (3-46): with u(t_i) = u(t_i - dt) + dt L0 eta,
    u_min - u(t_i - dt) <= dt L0 eta <= u_max - u(t_i - dt).
This is exact for the controller, which integrates u' with that very step.

Output / state, Eq. (3-47) to Eq. (3-51): a bound on a state is turned into a
bound on each higher derivative with backward differences over the previous
sample,
    z^(k+1)_max = (z^(k)_max - z^(k)(t_i - dt)) / dt,
until the derivative in which u' appears; there Eq. (3-50) reads
    zdot_min - a_j x <= b_j L0 eta <= zdot_max - a_j x
for the row j of the augmented model x' = A x + B u'.

The arithmetic of the bounds is written once, in three float functions that
both ways of solving a sample use (``ffsms_drake.mpc.constrained_step``: the
general path through the builders below, the dual path on its precomputed
rows): ``amplitude_bounds`` (Eq. (3-46)), ``chain`` (Eq. (3-48), Eq. (3-49))
and ``rate_bounds`` (Eq. (3-50), Eq. (3-51)). Each returns the bounds of a
pair of rows [g; -g] as (upper, -lower), the order of the rows built here.

Choices made where the thesis is open (``error_output_constraints``):

* The 3-state error model x = [e', e'', e] of Eq. (4-11) (and the
  mass-damper-spring model, Eq. (3-54), which has the same structure) has u'
  only in the e'' row, whose derivative is e'''. A bound on the output e is
  therefore propagated e -> e' -> e'' -> e''' with Eq. (3-48), Eq. (3-49) and
  one more step of the same rule. Only the e'' row of Eq. (3-50) is kept: the
  e and e' rows do not contain u', so they would be constant rows 0 <= c that
  eta cannot change (at best redundant, at worst infeasible).
* In the term A x of Eq. (3-50) the thesis puts the bounds x_max themselves;
  we use the measured state x(t_i), so that a_j x + b_j u' is the model's
  e'''(t_i) (with the bounds in place of the states the inequality mixes a
  bound with values the controller knows exactly).
* Two rules for the chain, chosen per schedule (``barrier_time``, see
  ``error_chain``):

  - ``barrier_time=None``, the thesis taken literally: every step over the
    sample period dt, from the previous samples e(t_i - dt), e'(t_i - dt),
    e''(t_i - dt) (at the first sample, the current ones). u' then acts on
    the bound only through dt^3, so the limit is met by a one-sample force
    impulse; and a chain with equal steps h at every level reads, to first
    order, e + h e' + h^2 e'' + h^3 e''' <= e_max, whose characteristic
    polynomial 1 + h s + h^2 s^2 + h^3 s^3 = (1 + h s)(1 + h^2 s^2) is only
    marginally stable, so nothing makes the impulse's effect decay. On the
    mass-damper-spring example at dt = 1/1024 s this rule kicks the force to
    about -5300 N and the run diverges (tests/scenarios/test_msd.py shows it).
  - ``barrier_time=h`` > 0: the same three steps but over the intervals
    (3h, h, h/3) and from the current samples, i.e.
    e''' <= (e_max - e)/h^3 - 3 e'/h^2 - 3 e''/h, which is
    (1 + h d/dt)^3 e <= e_max: e is then that bound filtered by three real
    lags of time constant h (a non-negative impulse response with unit DC
    gain), so in continuous time e stays below e_max once it starts there
    with the chain satisfied (a high-order control barrier function). h of
    a few samples gives a short force dip instead of an impulse; the
    mass-damper-spring scenario uses h = 0.01 s.

Input priority (Sections 3.4, 5.2.2, docs/thesis-notes.md Section 4): the QP
is first solved with the output rows alone; if its answer would take u(t_i)
past the input limits (or the solve fails), the output rows are dropped and
the QP is solved with the input rows alone, which then "produce the next
control signal". ``prioritize`` is that rule, whatever the solver and however
the rows are held; ``solve_with_input_priority`` applies it to (A_cons, b)
pairs. For one input per QP (the per-axis SISO designs used here) every row
is a multiple of L0 eta = u', so each family is an interval for u' and this
rule gives the same u' as solving both families together and dropping the
output rows only when they conflict with the input rows (tested).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ffsms_drake.common.checks import positive
from ffsms_drake.mpc.qp import QPResult

__all__ = [
    "ActiveFamilies",
    "ConstraintSchedule",
    "Limits",
    "PrioritizedSolve",
    "TimeWindow",
    "VIOLATION_RTOL",
    "amplitude_bounds",
    "chain",
    "check_error_design",
    "derivative_bounds",
    "error_chain",
    "error_output_constraints",
    "input_amplitude_constraints",
    "prioritize",
    "rate_bounds",
    "solve_with_input_priority",
    "stack",
    "state_rate_constraints",
]


def _vec(name, v, m) -> np.ndarray:
    a = np.array(v, dtype=float).reshape(-1) if np.ndim(v) else np.full(m, float(v))
    if a.shape != (m,):
        raise ValueError(f"{name} must have {m} entries, got shape {a.shape}")
    if np.any(np.isnan(a)):
        raise ValueError(f"{name} must not be NaN")
    return a


def _rows(G: np.ndarray, b_up: np.ndarray, b_dn: np.ndarray):
    """Rows G eta <= b_up and -G eta <= b_dn as A eta <= b, non-finite bounds left out."""
    up = np.isfinite(b_up)
    dn = np.isfinite(b_dn)
    A_cons = np.vstack([G[up], -G[dn]])
    b = np.concatenate([b_up[up], b_dn[dn]])
    return A_cons, b


def stack(*cons):
    """Stack several (A_cons, b) pairs into one; None entries are skipped."""
    cons = [c for c in cons if c is not None]
    if not cons:
        raise ValueError("nothing to stack")
    return np.vstack([c[0] for c in cons]), np.concatenate([c[1] for c in cons])


# ---------------------------------------------------------------------------
# The bounds at one sample: floats (or arrays, elementwise) and no checks; the
# builders below check their arguments, the dual path is given finite values
# ---------------------------------------------------------------------------


def amplitude_bounds(u_prev, u_min, u_max):
    """(upper, -lower) bounds on dt L0 eta for u_min <= u(t_i) <= u_max, Eq. (3-46)."""
    return u_max - u_prev, -(u_min - u_prev)


def chain(lower, upper, start, steps):
    """Bounds (lower, upper) on the derivative len(start) levels up, Eq. (3-48), Eq. (3-49).

    ``start`` holds the samples z, z', ... the chain starts from and ``steps``
    the step (s) of each level. An infinite bound stays infinite when the
    samples are finite.
    """
    for zk, h in zip(start, steps):
        # z^(k+1)_max = (z^(k)_max - z^(k)(t_i - dt)) / dt
        lower = (lower - zk) / h
        upper = (upper - zk) / h
    return lower, upper


def rate_bounds(lower_rate, upper_rate, ax):
    """(upper, -lower) bounds on b_j L0 eta from bounds on x_j' and ax = a_j x, Eq. (3-50), Eq. (3-51)."""
    return upper_rate - ax, -(lower_rate - ax)


def error_chain(dt, barrier_time=None):
    """(steps, from_current) of the error model's chain e -> e' -> e'' -> e''' (module docstring).

    (dt, dt, dt) from the previous samples for the thesis's rule
    (``barrier_time`` None), (3h, h, h/3) from the current samples for
    ``barrier_time`` h. The chain starts from e, e', e'': entries 2, 0, 1 of
    x = [e', e'', e].
    """
    if barrier_time is None:
        dt = positive("dt", dt)
        return (dt, dt, dt), False
    h = positive("barrier_time", barrier_time)
    return (3.0 * h, h, h / 3.0), True


# ---------------------------------------------------------------------------
# Builders: (A_cons, b) at one sample, checked, any limits
# ---------------------------------------------------------------------------


def input_amplitude_constraints(L0, dt, u_prev, u_min, u_max):
    """Input amplitude limits at one sample, Eq. (3-44) to Eq. (3-46).

    Args:
        L0: (m, n_eta) block matrix of Eq. (3-30) (or (n_eta,) for one input).
        dt: sample period (s), > 0.
        u_prev: u(t_i - dt), shape (m,) or scalar.
        u_min, u_max: limits, shape (m,) or scalars; +-inf for no limit.

    Returns:
        (A_cons, b) in eta.
    """
    L0 = np.atleast_2d(np.asarray(L0, dtype=float))
    m = L0.shape[0]
    dt = positive("dt", dt)
    u_prev = _vec("u_prev", u_prev, m)
    u_min = _vec("u_min", u_min, m)
    u_max = _vec("u_max", u_max, m)
    if np.any(u_min > u_max):
        raise ValueError("u_min must be <= u_max")
    if not np.all(np.isfinite(u_prev)):
        raise ValueError("u_prev must be finite")
    return _rows(dt * L0, *amplitude_bounds(u_prev, u_min, u_max))


def derivative_bounds(lower, upper, previous, dt):
    """Bounds on the derivatives of a bounded variable, Eq. (3-47) to Eq. (3-49).

    Args:
        lower, upper: bounds on z(t_i); +-inf allowed.
        previous: [z(t_i - dt), z'(t_i - dt), ..., z^(r-1)(t_i - dt)] (or
            whichever samples the chain starts from).
        dt: the step (s) of every level, or one step per level (length r).

    Returns:
        (lo, hi): arrays of length r with the bounds on z', ..., z^(r) at t_i;
        an infinite bound stays infinite, whatever the samples.
    """
    previous = np.asarray(previous, dtype=float).reshape(-1)
    steps = np.broadcast_to(np.asarray(dt, dtype=float), previous.shape)
    for h in steps:
        positive("dt", h)
    lo, hi = float(lower), float(upper)
    if lo > hi:
        raise ValueError("lower must be <= upper")
    los, his = [], []
    for zk, h in zip(previous.tolist(), steps.tolist()):
        lo_k, hi_k = chain(lo, hi, (zk,), (h,))  # one level
        # a non-finite sample would turn an infinite bound into NaN
        lo = lo_k if math.isfinite(lo) else lo
        hi = hi_k if math.isfinite(hi) else hi
        los.append(lo)
        his.append(hi)
    return np.array(los), np.array(his)


def state_rate_constraints(A, B, L0, x, row, lower_rate, upper_rate):
    """Eq. (3-50), Eq. (3-51) for one row j of x' = A x + B L0 eta.

    lower_rate - a_j x <= b_j L0 eta <= upper_rate - a_j x, with x the
    augmented state at the sample.

    Raises:
        ValueError: if u' does not enter the row (b_j L0 = 0).
    """
    A = np.asarray(A, dtype=float)
    B = np.atleast_2d(np.asarray(B, dtype=float).T).T
    L0 = np.atleast_2d(np.asarray(L0, dtype=float))
    x = np.asarray(x, dtype=float)
    G = (B[row] @ L0)[None, :]
    if not np.any(G):
        raise ValueError(f"row {row} of the model does not contain the input")
    b_up, b_dn = rate_bounds(lower_rate, upper_rate, float(A[row] @ x))
    return _rows(G, np.array([b_up]), np.array([b_dn]))


def error_output_constraints(design, x, x_prev, dt, e_min, e_max, *, barrier_time=None):
    """Output limits e_min <= e <= e_max on the 3-state error model, Eq. (3-47) to Eq. (3-51).

    Args:
        design: a single-input LaguerreMPCDesign on x = [e', e'', e] with u'
            in the e'' row only (Eq. (4-11) or Eq. (3-54)).
        x: [e'(t_i), e''(t_i), e(t_i)].
        x_prev: the same at the previous sample t_i - dt (used by the literal
            rule only).
        dt: sample period (s).
        e_min, e_max: output limits (units of e); +-inf for none.
        barrier_time: None for the thesis's chain over dt from the previous
            samples; h > 0 (s) for the chain over (3h, h, h/3) from the
            current samples, (1 + h d/dt)^3 e <= e_max. See the module docstring.

    Returns:
        (A_cons, b) in eta.
    """
    check_error_design(design)
    x = np.asarray(x, dtype=float)
    x_prev = np.asarray(x_prev, dtype=float)
    if x.shape != (3,) or x_prev.shape != (3,):
        raise ValueError("x and x_prev must have shape (3,)")
    steps, from_current = error_chain(dt, barrier_time)
    z = x if from_current else x_prev
    lo, hi = derivative_bounds(e_min, e_max, [z[2], z[0], z[1]], steps)
    return state_rate_constraints(design.A, design.B, design.L0, x, 1, lo[2], hi[2])


def check_error_design(design):
    """Raise ValueError unless ``design`` is single-input on x = [e', e'', e], u' in row e''."""
    A, B = design.A, design.B
    ok = (
        A.shape == (3, 3)
        and B.shape == (3, 1)
        and B[0, 0] == 0.0
        and B[2, 0] == 0.0
        and B[1, 0] != 0.0
        and np.array_equal(A[0], [0.0, 1.0, 0.0])
        and np.array_equal(A[2], [1.0, 0.0, 0.0])
    )
    if not ok:
        raise ValueError(
            "design must be a single-input model on x = [e', e'', e] with u' in the e'' row"
        )


# ---------------------------------------------------------------------------
# Schedule
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class TimeWindow:
    """A half-open time window [t_on, t_off) in s."""

    t_on: float = 0.0
    t_off: float = math.inf

    def __post_init__(self):
        if math.isnan(self.t_on) or math.isnan(self.t_off) or not self.t_on < self.t_off:
            raise ValueError(f"TimeWindow needs t_on < t_off, got [{self.t_on}, {self.t_off})")

    def contains(self, t: float) -> bool:
        """Whether t_on <= t < t_off."""
        return self.t_on <= t < self.t_off


@dataclass(frozen=True)
class Limits:
    """Lower/upper limits per axis, switched on during the given windows.

    Attributes:
        lower, upper: one entry per axis (units of the limited signal);
            -inf/+inf for a one-sided limit.
        windows: the time windows (s) in which the limits are active; the
            default is always.
    """

    lower: tuple
    upper: tuple
    windows: tuple = field(default=(TimeWindow(),))

    def __post_init__(self):
        lo = tuple(float(v) for v in np.atleast_1d(self.lower))
        hi = tuple(float(v) for v in np.atleast_1d(self.upper))
        if len(lo) != len(hi):
            raise ValueError("lower and upper must have the same length")
        if any(math.isnan(a) or math.isnan(b) or a > b for a, b in zip(lo, hi)):
            raise ValueError("limits need lower <= upper")
        windows = tuple(self.windows)
        if not all(isinstance(w, TimeWindow) for w in windows):
            raise ValueError("windows must be TimeWindow instances")
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)
        object.__setattr__(self, "windows", windows)

    @classmethod
    def symmetric(cls, bound, windows=(TimeWindow(),)) -> "Limits":
        """Limits -bound <= z <= bound."""
        hi = tuple(float(v) for v in np.atleast_1d(bound))
        return cls(tuple(-v for v in hi), hi, tuple(windows))

    @property
    def size(self) -> int:
        """Number of axes."""
        return len(self.lower)

    def active(self, t: float) -> bool:
        """Whether t lies in one of the windows."""
        return any(w.contains(t) for w in self.windows)


@dataclass(frozen=True)
class ActiveFamilies:
    """Which constraint families are on at a time."""

    input: bool = False
    output: bool = False


@dataclass(frozen=True)
class ConstraintSchedule:
    """Input and output limits of the MPC, each with its own time windows.

    Attributes:
        input_limits: limits on u (the integrated MPC signal), or None.
        output_limits: limits on the regulated output e, or None.
        barrier_time: how output limits reach u' (``error_output_constraints``):
            None for the thesis's chain over the sample period, h > 0 (s) for
            (1 + h d/dt)^3 e <= e_max.
    """

    input_limits: Limits | None = None
    output_limits: Limits | None = None
    barrier_time: float | None = None

    def __post_init__(self):
        if self.barrier_time is not None:
            object.__setattr__(self, "barrier_time", positive("barrier_time", self.barrier_time))
        for name in ("input_limits", "output_limits"):
            v = getattr(self, name)
            if v is not None and not isinstance(v, Limits):
                raise ValueError(f"{name} must be a Limits or None")
        if (
            self.input_limits is not None
            and self.output_limits is not None
            and self.input_limits.size != self.output_limits.size
        ):
            raise ValueError("input_limits and output_limits must have the same number of axes")

    @property
    def size(self) -> int | None:
        """Number of axes, or None if no family is defined."""
        for v in (self.input_limits, self.output_limits):
            if v is not None:
                return v.size
        return None

    def active(self, t: float) -> ActiveFamilies:
        """The families active at time t (s)."""
        return ActiveFamilies(
            input=self.input_limits is not None and self.input_limits.active(t),
            output=self.output_limits is not None and self.output_limits.active(t),
        )


# ---------------------------------------------------------------------------
# Input priority
# ---------------------------------------------------------------------------


def prioritize(inp, out, solve: Callable, keep: Callable):
    """The input-priority rule (module docstring) on two constraint families, however held.

    Args:
        inp, out: the input and the output family (any object ``solve`` takes),
            either None but not both.
        solve: ``solve(family) -> answer``, the QP with that family's rows.
        keep: ``keep(answer, inp) -> bool``: whether the output family's answer
            stands, i.e. it converged and meets the input rows (to
            ``VIOLATION_RTOL``).

    Returns:
        (answer to use, switched, every answer in order); switched is True when
        the output family's answer was rejected for the input rows.
    """
    if out is None:
        r = solve(inp)
        return r, False, (r,)
    r = solve(out)
    if inp is None or keep(r, inp):
        return r, False, (r,)
    r2 = solve(inp)
    return r2, True, (r, r2)


@dataclass(frozen=True, eq=False)
class PrioritizedSolve:
    """Outcome of ``solve_with_input_priority``.

    Attributes:
        result: the QPResult whose eta is to be used.
        family: "output" or "input": the rows that produced eta.
        switched: True if the output answer was rejected for the input limits.
        solves: every QPResult computed, in order (for statistics).
    """

    result: QPResult
    family: str
    switched: bool
    solves: tuple


#: how far (relative) the output family's answer may exceed an input row before the input rows take over
VIOLATION_RTOL = 1e-12


def _keep(r: QPResult, cons) -> bool:
    """Whether the output family's answer ``r`` stands against the input rows ``cons``."""
    A_cons, b = cons
    return r.converged and not bool(np.any(A_cons @ r.eta - b > VIOLATION_RTOL * (1.0 + np.abs(b))))


def solve_with_input_priority(
    E, f, input_cons, output_cons, solve: Callable[..., QPResult]
) -> PrioritizedSolve:
    """Solve the MPC QP with the input limits taking priority (``prioritize``).

    Args:
        E, f: the QP cost, Eq. (3-35).
        input_cons: (A_cons, b) of the input limits, or None.
        output_cons: (A_cons, b) of the output limits, or None.
        solve: ``solve(E, f, A_cons, b) -> QPResult`` (Hildreth or a
            MathematicalProgram solver).
    """
    inp = input_cons if input_cons is not None and input_cons[0].shape[0] > 0 else None
    out = output_cons if output_cons is not None and output_cons[0].shape[0] > 0 else None
    if inp is None and out is None:
        raise ValueError("no constraint rows given")
    r, switched, solves = prioritize(inp, out, lambda cons: solve(E, f, *cons), _keep)
    return PrioritizedSolve(r, "output" if out is not None and not switched else "input", switched, solves)
