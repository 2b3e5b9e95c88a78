"""The layering contract of pyproject.toml ([tool.importlinter]), checked with import-linter.

The design card's folders (systems/, diagrams/, scenarios/) are installed as sub-packages of
``ffsms_drake`` through setuptools' package-dir map, so in the work tree they do not sit under
``ffsms_drake/`` where import-linter's graph builder looks for sub-modules. The test therefore
lays the package out as a wheel installs it (the map read from pyproject.toml) in a temporary
folder and runs ``lint-imports`` there. A second test plants a back-import into such a copy
and checks that the same contract then fails, so the first cannot pass vacuously.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

tomllib = pytest.importorskip("tomllib", reason="reading pyproject.toml needs Python 3.11's tomllib")

ROOT = Path(__file__).resolve().parents[1]
LINT_IMPORTS = Path(sys.executable).with_name("lint-imports")

pytestmark = pytest.mark.skipif(
    not LINT_IMPORTS.exists(), reason="import-linter is not installed (pip install -e '.[test]')"
)


def _stage(dest: Path) -> Path:
    """Copy the package into ``dest`` with the layout of an installed wheel."""
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())
    package_dir = config["tool"]["setuptools"]["package-dir"]
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    # Parents before children, so a child folder lands inside its parent's copy.
    for package in sorted(config["tool"]["setuptools"]["packages"], key=lambda s: s.count(".")):
        source = ROOT / package_dir.get(package, package.replace(".", "/"))
        target = dest.joinpath(*package.split("."))
        shutil.copytree(source, target, ignore=ignore, dirs_exist_ok=True)
    shutil.copy(ROOT / "pyproject.toml", dest / "pyproject.toml")
    return dest


def _lint(staged: Path) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["PYTHONPATH"] = str(staged)
    return subprocess.run(
        [str(LINT_IMPORTS), "--config", "pyproject.toml", "--no-cache"],
        cwd=staged, env=env, capture_output=True, text=True, timeout=300,
    )


def test_layers_contract_holds(tmp_path):
    r = _lint(_stage(tmp_path))
    assert r.returncode == 0, r.stdout + r.stderr
    assert "1 kept, 0 broken" in r.stdout


@pytest.mark.parametrize(
    "module, back_import",
    [
        ("ffsms_drake/model/kinematics.py", "import ffsms_drake.systems.analytic_plant"),
        ("ffsms_drake/mpc/qp.py", "import ffsms_drake.cli.main"),
        ("ffsms_drake/systems/noise.py", "import ffsms_drake.diagrams.closed_loop"),
        ("ffsms_drake/diagrams/plants.py", "import ffsms_drake.scenarios.scenario"),
    ],
)
def test_a_back_import_breaks_the_contract(tmp_path, module, back_import):
    staged = _stage(tmp_path)
    path = staged / module
    path.write_text(path.read_text() + f"\n{back_import}  # planted by the test\n")
    r = _lint(staged)
    assert r.returncode != 0
    assert "0 kept, 1 broken" in r.stdout
    assert back_import.split()[-1] in r.stdout


# Below the systems layer the code is math: no Drake systems framework (no LeafSystem, Diagram or
# Simulator) and no plotting. import-linter forbids external packages only by their top-level name
# (all of pydrake), so this part of the contract is checked on the syntax tree. The one exception is
# Drake's LQR, a matrix function that happens to live in pydrake.systems.controllers (the brief asks
# for Drake's (Discrete)LinearQuadraticRegulator rather than a hand-written Riccati solver).
MATH_PACKAGES = ("common", "model", "mpc", "planning", "control", "analysis", "estimation")
FORBIDDEN_BELOW_SYSTEMS = ("pydrake.systems", "matplotlib")
ALLOWED_NAMES = {"pydrake.systems.controllers": {"LinearQuadraticRegulator", "DiscreteTimeLinearQuadraticRegulator"}}


def _forbidden_imports(root: Path) -> list:
    import ast

    found = []
    for package in MATH_PACKAGES:
        for path in sorted((root / "ffsms_drake" / package).rglob("*.py")):
            tree = ast.parse(path.read_text(), filename=str(path))
            for node in ast.walk(tree):  # function-level imports count as much as top-level ones
                if isinstance(node, ast.Import):
                    pairs = [(a.name, None) for a in node.names]
                elif isinstance(node, ast.ImportFrom) and node.module:
                    pairs = [(node.module, {a.name for a in node.names})]
                else:
                    continue
                for module, names in pairs:
                    if not any(module == f or module.startswith(f + ".") for f in FORBIDDEN_BELOW_SYSTEMS):
                        continue
                    if names is not None and names <= ALLOWED_NAMES.get(module, set()):
                        continue
                    found.append(f"{path.relative_to(root)}:{node.lineno}: {module}")
    return found


def test_no_systems_framework_or_plotting_below_the_systems_layer():
    assert _forbidden_imports(ROOT) == []


@pytest.mark.parametrize("line", ["from pydrake.systems.framework import LeafSystem",
                                  "import matplotlib.pyplot as plt",
                                  "from pydrake.systems.controllers import LinearQuadraticRegulator, LinearSystem"])
def test_a_planted_systems_import_is_found(tmp_path, line):
    package = tmp_path / "ffsms_drake" / "model"
    package.mkdir(parents=True)
    (package / "planted.py").write_text(f"def f():\n    {line}\n")
    for other in MATH_PACKAGES:
        (tmp_path / "ffsms_drake" / other).mkdir(parents=True, exist_ok=True)
    assert _forbidden_imports(tmp_path) == [f"ffsms_drake/model/planted.py:2: {line.split()[1]}"]
