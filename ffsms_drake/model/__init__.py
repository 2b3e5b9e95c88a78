"""The planar FFSMS model of Chapter 2: parameters, barycentric vectors, kinematics, dynamics.

Pure math (NumPy, no Simulator). The names most users need are re-exported here::

    from ffsms_drake.model import FFSMSParameters, end_effector_pose, mass_matrix
"""

from ffsms_drake.model.dynamics import (
    coriolis_matrix,
    forward_dynamics,
    inverse_dynamics,
    kinetic_energy,
    mass_matrix,
)
from ffsms_drake.model.kinematics import (
    UnreachablePoseError,
    base_rate,
    det_generalized_jacobian,
    end_effector_pose,
    end_effector_velocity,
    generalized_jacobian,
    inverse_kinematics,
    jacobian,
)
from ffsms_drake.model.parameters import FFSMSParameters, load_parameters
from ffsms_drake.model.reduced_model import ReducedModel, reduced_model
from ffsms_drake.model.workspace import Workspace, in_pdw, workspace

__all__ = [
    "FFSMSParameters",
    "ReducedModel",
    "UnreachablePoseError",
    "Workspace",
    "base_rate",
    "coriolis_matrix",
    "det_generalized_jacobian",
    "end_effector_pose",
    "end_effector_velocity",
    "forward_dynamics",
    "generalized_jacobian",
    "in_pdw",
    "inverse_dynamics",
    "inverse_kinematics",
    "jacobian",
    "kinetic_energy",
    "load_parameters",
    "mass_matrix",
    "reduced_model",
    "workspace",
]
