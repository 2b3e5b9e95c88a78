"""Scaled link inertias (Eq. (5-15)): each named link's spatial inertia times a factor."""

from __future__ import annotations

import math
from collections.abc import Mapping
from numbers import Real

from pydrake.multibody.tree import BodyIndex, SpatialInertia

from ffsms_drake.model.arm_model import ModelError


def apply_inertia_factors(plant, context, factors) -> None:
    """Set each named link's spatial inertia in ``context`` to its default times a factor.

    ``factors``: {link name: factor > 0}, or None (every link back to its default). A
    ``ModelError`` names an unknown or massless link or a factor that is not a finite number > 0.
    """
    if factors is not None and not isinstance(factors, Mapping):
        raise ModelError(f"inertia factors must be {{link name: factor}}, got {factors!r}")
    factors = dict(factors or {})
    for name, f in factors.items():
        if not plant.HasBodyNamed(name):
            raise ModelError(f"inertia factor for link '{name}': no such link")
        # a bool is an int to Python, but True as a factor is a caller's mistake
        if isinstance(f, bool) or not (isinstance(f, Real) and math.isfinite(f) and f > 0):
            raise ModelError(f"inertia factor for link '{name}' must be a finite number > 0, got {f!r}")
        if plant.GetBodyByName(name).default_mass() == 0.0:
            raise ModelError(f"inertia factor for link '{name}': the link is massless")
    for i in range(1, plant.num_bodies()):
        body = plant.get_body(BodyIndex(i))
        M = body.default_spatial_inertia()
        f = float(factors.get(body.name(), 1.0))
        body.SetSpatialInertiaInBodyFrame(context, SpatialInertia(
            M.get_mass() * f, M.get_com(), M.get_unit_inertia(), skip_validity_check=True))
