"""Continuous-time Laguerre MPC (Chapter 3): design, constraints, the QP and the constrained step.

Pure math, no Simulator; ``ffsms_drake.systems.laguerre_mpc`` wraps it as a sampled Drake system.
"""

from ffsms_drake.mpc.design import (
    LaguerreMPCDesign,
    augment,
    design_laguerre_mpc,
    dominant_lqr_pole,
    error_model,
    error_model_design,
)
from ffsms_drake.mpc.qp import QPResult, hildreth, solve_qp_mathprog

__all__ = [
    "LaguerreMPCDesign",
    "QPResult",
    "augment",
    "design_laguerre_mpc",
    "dominant_lqr_pole",
    "error_model",
    "error_model_design",
    "hildreth",
    "solve_qp_mathprog",
]
