"""Reading a robot file into a MultibodyPlant: URDF or SDFormat text, with its inertias checked.

``parse_into`` refuses (``ModelError``, one line) text that does not parse and a link whose
``<inertial>`` is not a physical rigid body (a non-positive mass, a non-symmetric or
non-positive-definite inertia, principal moments that break the triangle inequality), which
Drake would only warn about and replace, then adds the models with Drake's Parser.
"""

from __future__ import annotations

import contextlib
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

from ffsms_drake.model.arm_model import ModelError

_FILE_TYPES = ("urdf", "sdf")


def _one_line(text: str) -> str:
    """The first line of a (Drake) message."""
    return str(text).strip().splitlines()[0] if str(text).strip() else repr(text)


def _inertia_problem(mass: float, I: np.ndarray) -> str | None:
    """Why (mass kg, inertia about the CM kg m^2) is not a physical rigid body, or None."""
    if not (math.isfinite(mass) and np.all(np.isfinite(I))):
        return "has a non-finite mass or inertia"
    if mass == 0.0 and not np.any(I):
        return None  # massless: allowed where it moves nothing (checked on the plant)
    if mass <= 0.0:
        return f"has mass {mass:g} kg (must be > 0)"
    if np.abs(I - I.T).max() > 1e-12 * max(1.0, np.abs(I).max()):
        return "has a non-symmetric inertia"
    p = np.linalg.eigvalsh(I)
    if p[0] <= 0.0:
        return f"has an inertia that is not positive definite (principal moments {p.tolist()} kg m^2)"
    if p[0] + p[1] < p[2] * (1.0 - 1e-12):
        return f"has principal moments {p.tolist()} kg m^2 that break the triangle inequality"
    return None


def _inertial_of(inertial: ET.Element, file_type: str):
    """(mass kg, 3x3 inertia about the CM kg m^2) of an <inertial>, with the format's defaults
    (URDF: zeros; SDFormat: mass 1, ixx = iyy = izz = 1)."""
    mass_el, inertia_el = inertial.find("mass"), inertial.find("inertia")
    keys = ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")
    if file_type == "urdf":
        mass = float(mass_el.get("value", 0.0)) if mass_el is not None else 0.0
        values = [float(inertia_el.get(k, 0.0)) if inertia_el is not None else 0.0 for k in keys]
    else:
        mass = float(mass_el.text) if mass_el is not None else 1.0
        subs = [inertia_el.find(k) if inertia_el is not None else None for k in keys]
        values = [float(e.text) if e is not None else float(i < 3) for i, e in enumerate(subs)]
    ixx, iyy, izz, ixy, ixz, iyz = values
    return mass, np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


def _check_inertias(root: ET.Element, file_type: str, source: str) -> None:
    """Refuse a link whose <inertial> is not a physical body (Drake would only warn and replace it)."""
    for link in root.iter("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        try:
            problem = _inertia_problem(*_inertial_of(inertial, file_type))
        except (TypeError, ValueError):
            problem = "has an <inertial> that is not numbers"
        if problem:
            raise ModelError(f"{source}: link '{link.get('name')}' {problem}")


def parse_into(plant: MultibodyPlant, text: str, file_type: str, source: str,
                path: Path | None = None, package_folder=None) -> None:
    """Check ``text`` (XML, inertias) and add its models to ``plant`` with Drake's Parser."""
    if file_type not in _FILE_TYPES:
        raise ModelError(f"file_type must be one of {_FILE_TYPES}, got {file_type!r}")
    try:
        root = ET.fromstring(text)
    except ET.ParseError as e:
        raise ModelError(f"{source} does not parse: {e}") from None
    _check_inertias(root, file_type, source)
    parser = Parser(plant)
    # package:// URIs: an explicit folder is searched for package.xml files; otherwise the packages
    # that enclose the file (each package.xml in its folder or above, the ROS layout). Scanning the
    # file's folder recursively instead would walk whatever else lives there (a venv, a home).
    if package_folder is not None:
        parser.package_map().PopulateFromFolder(str(package_folder))
    elif path is not None:
        for folder in (path.resolve().parent, *path.resolve().parent.parents):
            xml = folder / "package.xml"
            if xml.is_file():
                with contextlib.suppress(RuntimeError):  # a package already known by that name
                    parser.package_map().AddPackageXml(str(xml))
    try:
        if path is not None:
            parser.AddModels(str(path))
        else:
            parser.AddModelsFromString(text, file_type)
    except RuntimeError as e:
        raise ModelError(f"{source} does not parse: {_one_line(e)}") from None
