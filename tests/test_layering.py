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
