"""Mass and geometric parameters of the planar FFSMS (thesis Table 5-1).

Body 0 is the base, bodies 1-3 the links. ``l[i-1]`` is the distance from
joint i to the CM of link i, ``r[i]`` the distance from the CM of body i to
joint i+1 (for the base: to joint 1; for link 3: to the end-effector). All
bodies have their CM on the line through their joints (Figure 2-1).
"""


import dataclasses
import math

from ffsms_drake.common.yaml_config import ConfigError, load_config

_LENGTHS = {"m": 4, "I": 4, "l": 3, "r": 4}


@dataclasses.dataclass(frozen=True)
class FFSMSParameters:
    """Parameters of the base and the three links, SI units.

    Attributes:
        m: masses (m0, m1, m2, m3), kg.
        I: moments of inertia about each body's CM, (I0..I3), kg m^2.
        l: joint-to-CM distances (l1, l2, l3), m.
        r: CM-to-next-joint distances (r0, r1, r2, r3), m; r3 reaches the
            end-effector.

    Raises:
        ValueError: a field has the wrong length or a non-finite or
            non-positive entry; the message names it (``m[1] must be > 0``).
    """

    m: tuple
    I: tuple  # noqa: E741 - thesis notation
    l: tuple  # noqa: E741 - thesis notation
    r: tuple

    def __post_init__(self):
        for name, n in _LENGTHS.items():
            value = getattr(self, name)
            if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
                raise ValueError(f"{name} must be a sequence of {n} numbers, got {value!r}")
            if len(value) != n:
                raise ValueError(f"{name} must have {n} entries, got {len(value)}")
            out = []
            for i, x in enumerate(value):
                if isinstance(x, bool) or not isinstance(x, (int, float)) and not hasattr(
                    x, "__float__"
                ):
                    raise ValueError(f"{name}[{i}] must be a number, got {x!r}")
                x = float(x)
                if not math.isfinite(x):
                    raise ValueError(f"{name}[{i}] must be finite, got {x}")
                if x <= 0.0:
                    raise ValueError(f"{name}[{i}] must be > 0, got {x}")
                out.append(x)
            object.__setattr__(self, name, tuple(out))

    @classmethod
    def nominal(cls) -> "FFSMSParameters":
        """Table 4-2 / 5-1 as corrected in docs/thesis-notes.md Section 1."""
        return cls(
            m=(600.0, 40.0, 40.0, 20.0),
            I=(500.0, 20.0, 20.0, 15.0),
            l=(1.0, 1.0, 0.25),
            r=(1.4, 1.0, 1.0, 0.25),
        )

    @property
    def M(self) -> float:
        """Total mass, kg (Eq. (2-10))."""
        return sum(self.m)

    def with_captured_object(self, m_s: float, I_s: float, r_s: float) -> "FFSMSParameters":
        """Link 3 merged with a captured object, Eq. (5-18) to Eq. (5-20).

        Args:
            m_s: object mass, kg.
            I_s: object moment of inertia about its CM, kg m^2.
            r_s: distance from the CM of link 3 to the object's CM, m.

        The merged link's r3 is the thesis's r3' of Eq. (5-20), the distance
        from the new CM to the object's CM: the point the system positions
        after capture is the object's CM. (r3 does not enter the dynamics.)
        """
        for name, v in (("m_s", m_s), ("I_s", I_s), ("r_s", r_s)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {v!r}")
        m3, I3, l3 = self.m[3], self.I[3], self.l[2]
        m3p = m3 + m_s  # Eq. (5-18)
        l3p = (m3 * l3 + m_s * (l3 + r_s)) / (m3 + m_s)  # Eq. (5-20)
        r3p = r_s + l3 - l3p  # Eq. (5-20)
        I3p = I3 + I_s + m3 * (l3p - l3) ** 2 + m_s * r3p**2  # Eq. (5-19)
        return FFSMSParameters(
            m=self.m[:3] + (m3p,),
            I=self.I[:3] + (I3p,),
            l=self.l[:2] + (l3p,),
            r=self.r[:3] + (r3p,),
        )

    def perturbed(self, *, m_scale=(1, 1, 1, 1), l_scale=(1, 1, 1), r_scale=(1, 1, 1, 1)):
        """A copy with scaled masses and lengths; each I scales with its mass.

        This is the sampling model of Eq. (5-15): the moment of inertia of each
        body varies in proportion to its mass (Section 5.3.1).
        """
        for name, s, n in (("m_scale", m_scale, 4), ("l_scale", l_scale, 3), ("r_scale", r_scale, 4)):
            if len(s) != n:
                raise ValueError(f"{name} must have {n} entries, got {len(s)}")
        return FFSMSParameters(
            m=tuple(x * s for x, s in zip(self.m, m_scale)),
            I=tuple(x * s for x, s in zip(self.I, m_scale)),
            l=tuple(x * s for x, s in zip(self.l, l_scale)),
            r=tuple(x * s for x, s in zip(self.r, r_scale)),
        )

    def scaled_inertias_to(self, m) -> "FFSMSParameters":
        """A copy with masses ``m`` and each I scaled by m_i / m_i(self)."""
        m = tuple(float(x) for x in m)
        if len(m) != 4:
            raise ValueError(f"m must have 4 entries, got {len(m)}")
        return self.perturbed(m_scale=tuple(a / b for a, b in zip(m, self.m)))

    def as_dict(self) -> dict:
        """Plain-dict form (lists), e.g. for JSON."""
        return {k: list(getattr(self, k)) for k in _LENGTHS}


@dataclasses.dataclass
class FFSMSParametersConfig:
    """YAML schema of ``FFSMSParameters`` (lists, since the typed loader has no tuples).

    Absent keys take the nominal values.
    """

    m: list[float] = dataclasses.field(default_factory=lambda: list(FFSMSParameters.nominal().m))
    I: list[float] = dataclasses.field(default_factory=lambda: list(FFSMSParameters.nominal().I))  # noqa: E741
    l: list[float] = dataclasses.field(default_factory=lambda: list(FFSMSParameters.nominal().l))  # noqa: E741
    r: list[float] = dataclasses.field(default_factory=lambda: list(FFSMSParameters.nominal().r))

    def to_parameters(self) -> FFSMSParameters:
        """Validated parameters (raises ValueError naming the field)."""
        return FFSMSParameters(m=tuple(self.m), I=tuple(self.I), l=tuple(self.l), r=tuple(self.r))


def load_parameters(filename=None, *, data=None, child_name=None) -> FFSMSParameters:
    """Load and validate parameters from YAML (file or text).

    Raises:
        ConfigError: unknown key, wrong type or invalid value, naming the key.
    """
    cfg = load_config(FFSMSParametersConfig, filename=filename, data=data, child_name=child_name)
    try:
        return cfg.to_parameters()
    except ValueError as e:
        raise ConfigError(str(e)) from e
