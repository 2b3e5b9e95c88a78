"""Joint-space reference trajectories and the check that a planned path stays clear of singularities."""

from ffsms_drake.planning.path_check import InfeasiblePathError, PathCheck, predict_cartesian_path
from ffsms_drake.planning.quintic import QuinticTrajectory, quintic_coefficients

__all__ = [
    "InfeasiblePathError",
    "PathCheck",
    "QuinticTrajectory",
    "predict_cartesian_path",
    "quintic_coefficients",
]
