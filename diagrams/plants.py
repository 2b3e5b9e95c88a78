"""Choosing a plant by name, for the thesis's arm (``make_plant``) and a model file's robot
(``make_file_plant``)."""

from __future__ import annotations

from ffsms_drake.model.parameters import FFSMSParameters

PLANT_KINDS = ("multibody", "analytic")


def make_plant(kind: str, params: FFSMSParameters, h_cm: float = 0.0):
    """A new plant system: ``"multibody"`` (MultibodyPlant) or ``"analytic"`` (Eq. (2-56)).

    Raises:
        ValueError: unknown ``kind``.
    """
    if kind == "multibody":
        from ffsms_drake.systems.multibody_plant import MultibodyFFSMSPlant

        return MultibodyFFSMSPlant(params, h_cm)
    if kind == "analytic":
        from ffsms_drake.systems.analytic_plant import AnalyticFFSMSPlant

        return AnalyticFFSMSPlant(params, h_cm)
    raise ValueError(f"plant must be one of {', '.join(PLANT_KINDS)}; got {kind!r}")


def make_file_plant(kind: str, path, *, base=None, mode="spatial", end_effector=None):
    """A new plant of the robot in model file ``path``: ``"multibody"`` (its MultibodyPlant,
    ``FreeFloatingPlant``) or ``"analytic"`` (its reduced dynamics, Eq. (2-56), with the base
    recovered from the momentum: ``ReducedFreeFloatingPlant``); the same ports and setters.

    Raises:
        ValueError: unknown ``kind``. ModelError: the file is refused.
    """
    if kind == "multibody":
        from ffsms_drake.systems.free_floating_plant import FreeFloatingPlant

        return FreeFloatingPlant(path, base=base, mode=mode, end_effector=end_effector)
    if kind == "analytic":
        from ffsms_drake.model.free_floating import FreeFloatingModel
        from ffsms_drake.systems.reduced_plant import ReducedFreeFloatingPlant

        return ReducedFreeFloatingPlant(FreeFloatingModel.from_file(path, base=base, mode=mode,
                                                                    end_effector=end_effector))
    raise ValueError(f"plant must be one of {', '.join(PLANT_KINDS)}; got {kind!r}")
