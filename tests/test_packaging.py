"""What the built package ships: the ``py.typed`` marker (PEP 561) and the built-in models."""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from importlib import resources
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_installed_package_has_py_typed() -> None:
    assert resources.files("robotcal").joinpath("py.typed").is_file()


@pytest.mark.slow
def test_wheel_ships_py_typed_and_models(tmp_path: Path) -> None:
    # Build from a copy so that the worktree gets no build/ or egg-info; offline, no isolation.
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, tmp_path / name)
    shutil.copytree(ROOT / "src", tmp_path / "src", ignore=shutil.ignore_patterns("*.egg-info", "__pycache__"))
    code = "import setuptools.build_meta as b; print(b.build_wheel('dist'))"
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    wheel = tmp_path / "dist" / proc.stdout.strip().splitlines()[-1]
    names = set(zipfile.ZipFile(wheel).namelist())
    assert "robotcal/py.typed" in names
    assert "robotcal/data/models/paper-arm.yaml" in names
    assert "robotcal/apps/cli.py" in names
