"""The uncertain inertias of ``FreeFloatingModel`` (math only): the links a sweep's factors scale
(Eq. (5-15)), the factors or an adaptive law's inertial parameters set in the model's own context,
and the AutoDiffXd copy of the plant kept in step with them. A mixin of ``FreeFloatingModel``
(``model.free_floating``), which holds the plant and its context.
"""

from __future__ import annotations

from pydrake.multibody.tree import BodyIndex

from ffsms_drake.model.inertia_factors import apply_inertia_factors


class UncertainInertias:
    """Inertia factors, inertial parameters and the AutoDiffXd plant of a ``FreeFloatingModel``."""

    @property
    def body_names(self) -> tuple:
        """The links with mass (base first), whose inertias :meth:`set_inertia_factors` scales."""
        plant = self._plant
        names = [b.name() for b in (plant.get_body(BodyIndex(i)) for i in range(1, plant.num_bodies()))
                 if b.default_mass() > 0.0]
        base = self._base_body.name()
        return (base, *[x for x in names if x != base])

    def set_inertia_factors(self, factors=None) -> None:
        """Scale each link's mass, and its rotational inertia with it, by a factor (Eq. (5-15)).

        ``factors``: {link name: factor > 0} (links not named keep their file's values), or
        None to restore the file's values. The centre of mass stays where the file puts it:
        the spatial inertia is multiplied by the factor, the rule of Section 5.3.1 (each moment
        of inertia varies with its body's mass). Every later evaluation uses the new values.
        """
        apply_inertia_factors(self._plant, self._context, factors)
        self._factors = dict(factors or {})
        self._last_dynamics = (None, None)
        if self._ad is not None:
            self._ad[1].SetTimeStateAndParametersFrom(self._context)

    @property
    def inertia_factors(self):
        """{link name: factor} of the last :meth:`set_inertia_factors` ({} for the file's values), or
        None once :meth:`set_inertial_parameters` set inertias that are no factors of the file's."""
        return None if self._factors is None else dict(self._factors)

    def set_parameter_factors(self, factors=None) -> None:
        """The ``ArmModel`` name of :meth:`set_inertia_factors` ({link name: factor})."""
        self.set_inertia_factors(factors)

    def set_inertial_parameters(self, names, theta) -> None:
        """Set links ``names`` to the stacked 10-per-link inertial parameters ``theta``
        (``model.inertial_parameters``: m, m p_BoBcm, I about Bo; an adaptive law's estimate).
        Every later evaluation uses the new values."""
        from ffsms_drake.model.inertial_parameters import set_inertial_parameters

        set_inertial_parameters(self._plant, self._context, names, theta)
        self._factors = None  # no longer the file's inertias times factors
        self._last_dynamics = (None, None)
        if self._ad is not None:
            self._ad[1].SetTimeStateAndParametersFrom(self._context)

    def autodiff_plant(self):
        """(plant, context) on AutoDiffXd: this model's plant converted, its context holding the
        model's inertia factors (kept in step by :meth:`set_inertia_factors`). Shared: a caller
        sets the positions it needs before every evaluation."""
        return self._autodiff()

    def _autodiff(self):
        if self._ad is None:
            plant_ad = self._plant.ToAutoDiffXd()
            self._ad = (plant_ad, plant_ad.CreateDefaultContext())
            self._ad[1].SetTimeStateAndParametersFrom(self._context)  # inertia factors too
        return self._ad
