"""Shared test helpers."""

from ffsms_drake.model.parameters import FFSMSParameters


def random_parameters(rng, spread=0.3):
    """A random but physical parameter set around the nominal one."""
    p = FFSMSParameters.nominal()
    return FFSMSParameters(
        m=tuple(x * rng.uniform(1 - spread, 1 + spread) for x in p.m),
        I=tuple(x * rng.uniform(1 - spread, 1 + spread) for x in p.I),
        l=tuple(x * rng.uniform(1 - spread, 1 + spread) for x in p.l),
        r=tuple(x * rng.uniform(1 - spread, 1 + spread) for x in p.r),
    )
