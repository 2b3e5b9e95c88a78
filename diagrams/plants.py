"""Choosing a plant by name."""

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
