"""Feedback gains of the PD and PID laws, Eq. (4-29) and Eq. (4-33), and their diagonal container."""

from __future__ import annotations

import dataclasses

import numpy as np

from ffsms_drake.common.checks import positive


def pd_gains(omega_n: float, zeta: float):
    """PD gains of Eq. (4-29): K_P = omega_n^2 (1/s^2), K_D = 2 zeta omega_n (1/s).

    Args:
        omega_n: natural frequency (rad/s), > 0.
        zeta: damping ratio, > 0.
    """
    omega_n, zeta = positive("omega_n", omega_n), positive("zeta", zeta)
    return omega_n**2, 2.0 * zeta * omega_n  # Eq. (4-29)


def pid_gains(omega_n: float, zeta: float):
    """PID gains of Eq. (4-33): (K_P, K_I, K_D).

    K_P = (1 + 2 zeta) omega_n^2 (1/s^2), K_I = omega_n^3 (1/s^3),
    K_D = (2 zeta + 1) omega_n (1/s): the characteristic polynomial
    (s + omega_n)(s^2 + 2 zeta omega_n s + omega_n^2).
    """
    omega_n, zeta = positive("omega_n", omega_n), positive("zeta", zeta)
    # Eq. (4-33)
    return (1.0 + 2.0 * zeta) * omega_n**2, omega_n**3, (2.0 * zeta + 1.0) * omega_n


OMEGA_N = 7.532  # rad/s, Sections 4.5.3-4.5.4
ZETA = 0.7


@dataclasses.dataclass(frozen=True)
class ControlGains:
    """Diagonal gains, the same form for joints (rad) and Cartesian axes (m, m, rad).

    Attributes:
        kp: proportional gains, 1/s^2.
        kd: derivative gains, 1/s.
        ki: integral gains, 1/s^3 (all zero: no integral state).
    """

    kp: tuple
    kd: tuple
    ki: tuple = (0.0, 0.0, 0.0)

    def __post_init__(self):
        for name in ("kp", "kd", "ki"):
            v = np.broadcast_to(np.asarray(getattr(self, name), float), (3,))
            if not np.all(np.isfinite(v)) or np.any(v < 0):
                raise ValueError(f"gains.{name} must be 3 finite numbers >= 0, got {getattr(self, name)!r}")
            object.__setattr__(self, name, tuple(float(x) for x in v))

    @property
    def has_integral(self) -> bool:
        """Whether any K_I is non-zero (the controller then carries int e as state)."""
        return self.ki != (0.0, 0.0, 0.0)

    @classmethod
    def pd(cls, omega_n: float = OMEGA_N, zeta: float = ZETA) -> "ControlGains":
        """PD gains of Eq. (4-29): K_P = omega_n^2, K_D = 2 zeta omega_n (unrounded)."""
        kp, kd = pd_gains(omega_n, zeta)
        return cls(kp=(kp,) * 3, kd=(kd,) * 3)

    @classmethod
    def pid(cls, omega_n: float = OMEGA_N, zeta: float = ZETA) -> "ControlGains":
        """PID gains of Eq. (4-33): poles at -omega_n and the PD pair."""
        kp, ki, kd = pid_gains(omega_n, zeta)
        return cls(kp=(kp,) * 3, kd=(kd,) * 3, ki=(ki,) * 3)
