"""Built-in robot models shipped inside the package (``robotcal/data/models/*.yaml``)."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from robotcal.core import ModelError
from robotcal.io._yaml import load_as_built, load_model
from robotcal.model import RobotModel


def _models_dir() -> Path:
    return Path(str(resources.files("robotcal") / "data" / "models"))


def builtin_models() -> list[str]:
    """Names of the built-in models, sorted."""
    return sorted(p.stem for p in _models_dir().glob("*.yaml"))


def builtin_path(name: str) -> Path:
    """Path of the YAML file of built-in model ``name``.

    Raises
    ------
    ModelError
        If there is no such built-in model.
    """
    path = _models_dir() / f"{name}.yaml"
    if not path.is_file():
        raise ModelError(f"unknown model {name!r}; built-in models: {', '.join(builtin_models())}")
    return path


def resolve_model_path(name_or_path: str | Path) -> Path:
    """A built-in model's file for a bare name, else the path itself."""
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") or p.exists():
        return p
    return builtin_path(str(name_or_path))


def load_builtin(name: str) -> RobotModel:
    """The nominal model of a built-in robot (what a calibration starts from)."""
    return load_model(builtin_path(name))


def load_builtin_as_built(name: str) -> RobotModel:
    """The as-built robot of a built-in model, the truth its simulated measurements come from."""
    return load_as_built(builtin_path(name))
