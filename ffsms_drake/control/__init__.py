"""Model-based PD / PID / PD + MPC control laws (Chapter 4), their gains and the linear error loops."""

from ffsms_drake.control.control_laws import commanded_acceleration, model_based_torque
from ffsms_drake.control.gains import OMEGA_N, ZETA, ControlGains, pd_gains, pid_gains

__all__ = [
    "OMEGA_N",
    "ZETA",
    "ControlGains",
    "commanded_acceleration",
    "model_based_torque",
    "pd_gains",
    "pid_gains",
]
