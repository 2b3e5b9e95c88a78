"""The thesis's published numbers, loaded from ``thesis.yaml`` through the checked YAML loader.

Report code and scenario drivers read the numbers they compare against from here, never from
constants of their own, so one file says what the thesis prints (sources: docs/thesis-notes.md
Section 6).
"""

# No ``from __future__ import annotations``: pydrake's typed loader reads the field types.
import dataclasses
import functools
from pathlib import Path
from typing import Optional, Union

from ffsms_drake.common.yaml_config import load_config

THESIS_FILE = Path(__file__).with_name("thesis.yaml")

# Printed integers stay integers (the report shows "43 %", not "43.0 %").
Number = Union[int, float]


@dataclasses.dataclass
class ExampleNumbers:
    """Section 4.5: joint errors (rad) and the MPC design of Eq. (4-32)."""

    max_abs_joint_error_rad: dict[str, float] = dataclasses.field(default_factory=dict)
    note: str = ""
    K_mpc: list[float] = dataclasses.field(default_factory=list)
    p: float = 0.0


@dataclasses.dataclass
class MsdNumbers:
    """Section 3.4: the mass-damper-spring design and its peaks (m)."""

    p: float = 0.0
    K_mpc: list[float] = dataclasses.field(default_factory=list)
    closed_loop_poles: list[list[float]] = dataclasses.field(default_factory=list)
    unconstrained_peak_m: float = 0.0
    constrained_limit_m: float = 0.0
    force_drop_time_s: float = 0.0
    note: str = ""


@dataclasses.dataclass
class ScenarioNumbers:
    """Chapter 5, one scenario: what the thesis states, absent keys where it states nothing."""

    reduction_vs_pid: Optional[dict[str, list[Number]]] = None
    max_torque_change_pd_mpc_vs_pid_percent: Optional[list[Number]] = None
    max_torque_change_constrained_vs_pid_percent: Optional[list[Optional[Number]]] = None
    wall_time_s: Optional[dict[str, Number]] = None
    final_error_below: Optional[dict[str, float]] = None
    # qualitative claims: which axes' errors converge with the constrained MPC; whether the two
    # controllers' errors are alike; per noise variance, "similar" or "pid_more" torque variation
    converges_constrained: Optional[dict[str, bool]] = None
    errors_similar: Optional[bool] = None
    torque_variation: Optional[dict[str, str]] = None
    note: str = ""


@dataclasses.dataclass
class Table53:
    """Table 5-3: the Monte-Carlo maxima and the parameters at each."""

    max_error: dict[str, list[float]] = dataclasses.field(default_factory=dict)
    params_at_max: dict[str, dict[str, list[float]]] = dataclasses.field(default_factory=dict)
    note: str = ""


@dataclasses.dataclass
class ThesisNumbers:
    """Every published number the project compares with, by example or scenario."""

    example: ExampleNumbers = dataclasses.field(default_factory=ExampleNumbers)
    msd: MsdNumbers = dataclasses.field(default_factory=MsdNumbers)
    s1: ScenarioNumbers = dataclasses.field(default_factory=ScenarioNumbers)
    s2: ScenarioNumbers = dataclasses.field(default_factory=ScenarioNumbers)
    s3: ScenarioNumbers = dataclasses.field(default_factory=ScenarioNumbers)
    s4: ScenarioNumbers = dataclasses.field(default_factory=ScenarioNumbers)
    montecarlo: Table53 = dataclasses.field(default_factory=Table53)


@functools.lru_cache(maxsize=1)
def thesis_numbers() -> ThesisNumbers:
    """The parsed ``thesis.yaml`` (read once)."""
    return load_config(ThesisNumbers, filename=THESIS_FILE)


def published(name: str) -> dict:
    """The numbers of ``name`` (``example``, ``msd``, ``s1`` ... ``s4``, ``montecarlo``) as a
    plain dict for metrics.json, without the keys the thesis gives no value for; ``{}`` for a
    name the thesis does not have (a user's scenario)."""
    numbers = getattr(thesis_numbers(), name, None)
    if numbers is None:
        return {}
    return {f.name: getattr(numbers, f.name) for f in dataclasses.fields(numbers)
            if getattr(numbers, f.name) is not None}
