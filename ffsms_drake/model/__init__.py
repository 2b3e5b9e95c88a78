"""The FFSMS models: the thesis's planar arm of Chapter 2 (parameters, barycentric vectors, its
closed forms in ``thesis_arm``) and any free-floating robot from a URDF/SDFormat file, both behind
the arm-model interface ``ArmModel`` (``ThesisArmModel``, ``FreeFloatingModel``).

Pure math (NumPy, no Simulator). The names most users need are re-exported here::

    from ffsms_drake.model import FFSMSParameters, end_effector_pose, mass_matrix
"""

from ffsms_drake.model.arm_model import ArmModel
from ffsms_drake.model.dynamics import (
    coriolis_matrix,
    forward_dynamics,
    inverse_dynamics,
    kinetic_energy,
    mass_matrix,
)
from ffsms_drake.model.free_floating import FreeFloatingModel, ModelError
from ffsms_drake.model.kinematics import (
    UnreachablePoseError,
    det_generalized_jacobian,
    end_effector_pose,
    generalized_jacobian,
    inverse_kinematics,
)
from ffsms_drake.model.parameters import FFSMSParameters, load_parameters
from ffsms_drake.model.reduced_model import ReducedModel, reduced_model
from ffsms_drake.model.thesis_arm_model import ThesisArmModel
from ffsms_drake.model.urdf import ffsms_urdf
from ffsms_drake.model.workspace import Workspace, in_pdw, workspace

__all__ = [
    "ArmModel",
    "FFSMSParameters",
    "FreeFloatingModel",
    "ModelError",
    "ReducedModel",
    "ThesisArmModel",
    "UnreachablePoseError",
    "Workspace",
    "coriolis_matrix",
    "det_generalized_jacobian",
    "end_effector_pose",
    "ffsms_urdf",
    "forward_dynamics",
    "generalized_jacobian",
    "in_pdw",
    "inverse_dynamics",
    "inverse_kinematics",
    "kinetic_energy",
    "load_parameters",
    "mass_matrix",
    "reduced_model",
    "workspace",
]
