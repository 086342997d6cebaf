"""Shared fixtures: random chains of both conventions and joint types; how the suite runs in parallel."""

from __future__ import annotations

import os
import re
import sys
from dataclasses import replace
from typing import Any

import numpy as np
import pytest

from robotcal.core import xyz_rpy_to_matrix
from robotcal.model import Inertial, Joint, RobotModel

# The suite writes bytecode even under PYTHONDONTWRITEBYTECODE: pytest then keeps its rewritten test
# modules (half the CPU time of collecting them, in every xdist worker), and each command-line
# subprocess the tests start finds robotcal compiled. The __pycache__ folders are git-ignored.
sys.dont_write_bytecode = False
os.environ.pop("PYTHONDONTWRITEBYTECODE", None)


def pytest_configure(config: pytest.Config) -> None:
    """With ``-n N`` (pytest-xdist), distribute by test file (``--dist loadfile``) unless told otherwise.

    The tests of one file then run on one worker: a module-scoped fixture (a simulated data set, a
    result folder, a report) is built once, and so is a documentation block's run that several tests
    of tests/test_readme.py check. (``--dist loadgroup`` cannot group by fixture here: xdist 3.8
    renames a test's node id to name its group, which pytest 9.2 no longer lets it do.)
    """
    if getattr(config.option, "dist", "no") == "load":
        config.option.dist = "loadfile"


_PAGE = re.compile(r"\[([^\]:]+\.md)[\]:]")


def pytest_xdist_make_scheduler(config: pytest.Config, log: Any) -> Any:
    """Under ``--dist loadfile``, the file's tests go to one worker, but tests/test_readme.py's by page.

    The documentation's examples are a third of the suite's time: one work unit per page (a test of that
    file whose id names a page, ``[docs/x.md:12]`` or ``[README.md]``) spreads them over the workers,
    and keeps a block's run and the tests that check what it wrote on one worker.
    """
    if config.option.dist != "loadfile":
        return None
    from xdist.scheduler import LoadScopeScheduling

    class ByFileAndPage(LoadScopeScheduling):
        def _split_scope(self, nodeid: str) -> str:
            path, _, rest = nodeid.partition("::")
            page = _PAGE.search(rest) if path.endswith("test_readme.py") else None
            return f"{path}::{page.group(1)}" if page else path

    return ByFileAndPage(config, log)


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Every ``study`` and ``pipeline`` test is ``slow`` too: ``pytest -m "not slow"`` is the inner loop."""
    for item in items:
        if item.get_closest_marker("study") or item.get_closest_marker("pipeline"):
            item.add_marker(pytest.mark.slow)


def random_model(
    rng: np.random.Generator,
    n: int = 6,
    convention: str = "mdh",
    prismatic: tuple[int, ...] = (),
    parallel: tuple[int, ...] = (),
) -> RobotModel:
    if convention == "urdf":
        return random_urdf_model(rng, n, prismatic)
    return _random_dh_model(rng, n, convention, prismatic, parallel)


def random_urdf_model(rng: np.random.Generator, n: int = 6, prismatic: tuple[int, ...] = ()) -> RobotModel:
    """URDF/MJCF-style joints: random origins, axes not along z, axes off the frame origin."""
    joints = []
    for i in range(n):
        axis = rng.normal(size=3)
        joints.append(
            Joint(
                name=f"u{i + 1}",
                theta=rng.uniform(-1, 1),
                d=rng.uniform(-0.1, 0.1),
                a=0.0,
                alpha=0.0,
                type="prismatic" if i in prismatic else "revolute",
                convention="urdf",
                limits=(-0.5, 0.5) if i in prismatic else (-np.pi, np.pi),
                origin=tuple(xyz_rpy_to_matrix(rng.uniform(-0.3, 0.3, 3), rng.uniform(-1, 1, 3)).ravel()),
                axis=tuple(axis / np.linalg.norm(axis)),
                axis_point=tuple(rng.uniform(-0.05, 0.05, 3)),
                inertial=Inertial(1.0, tuple(rng.uniform(-0.05, 0.05, 3)), (0.02, 0.03, 0.025, 0.001, -0.002, 0.0005)),
            )
        )
    base = xyz_rpy_to_matrix(rng.uniform(-0.5, 0.5, 3), rng.uniform(-1, 1, 3))
    tool = xyz_rpy_to_matrix(rng.uniform(-0.1, 0.1, 3), rng.uniform(-1, 1, 3))
    return RobotModel(name="random-urdf", joints=tuple(joints), base=base, tool=tool)


def _random_dh_model(
    rng: np.random.Generator, n: int, convention: str, prismatic: tuple[int, ...], parallel: tuple[int, ...]
) -> RobotModel:
    """A chain with non-zero theta, d, a, alpha everywhere, a random base and tool.

    Rows in ``parallel`` (0-based) join nearly parallel axes and become Hayati rows with a
    random beta.
    """
    joints = []
    for i in range(n):
        hayati = {"hayati": False}  # random twists may come near 0 or pi: only the rows asked for
        if i in parallel:
            hayati = dict(alpha=rng.uniform(-0.01, 0.01), beta=rng.uniform(-0.05, 0.05), hayati=None)
        joints.append(
            Joint(
                name=f"j{i + 1}",
                theta=rng.uniform(-1, 1),
                d=rng.uniform(-0.3, 0.3),
                a=rng.uniform(-0.3, 0.3),
                alpha=rng.uniform(-np.pi, np.pi),
                type="prismatic" if i in prismatic else "revolute",
                convention=convention,
                limits=(-0.5, 0.5) if i in prismatic else (-np.pi, np.pi),
                inertial=Inertial(1.0, tuple(rng.uniform(-0.05, 0.05, 3)), (0.02, 0.03, 0.025, 0.001, -0.002, 0.0005)),
            )
        )
        joints[-1] = replace(joints[-1], **hayati)
    base = xyz_rpy_to_matrix(rng.uniform(-0.5, 0.5, 3), rng.uniform(-1, 1, 3))
    tool = xyz_rpy_to_matrix(rng.uniform(-0.1, 0.1, 3), rng.uniform(-1, 1, 3))
    return RobotModel(name=f"random-{convention}", joints=tuple(joints), base=base, tool=tool)


CASES = [
    ("mdh", (), ()),
    ("dh", (), ()),
    ("mdh", (1, 4), ()),
    ("dh", (0, 3), ()),
    ("mdh", (), (2, 3)),  # Hayati rows
    ("dh", (4,), (1, 2)),
    ("urdf", (), ()),
    ("urdf", (2,), ()),
]


def _case_id(case: tuple) -> str:
    conv, prism, par = case
    return conv + ("-P" + "".join(map(str, prism)) if prism else "") + ("-H" + "".join(map(str, par)) if par else "")


@pytest.fixture(params=CASES, ids=[_case_id(c) for c in CASES])
def chain(request: pytest.FixtureRequest) -> RobotModel:
    conv, prism, par = request.param
    model = random_model(np.random.default_rng(1234), 6, conv, prism, par)
    assert sum(j.beta is not None for j in model.joints) == len(par)
    return model


def perturbed(
    model: RobotModel,
    rng: np.random.Generator,
    length: float = 1e-3,
    angle: float = 1e-3,
    names: list[str] | None = None,
) -> RobotModel:
    """An as-built robot: small random errors in every geometric parameter and in the device frame
    and markers (or only in ``names``); no gain errors."""
    return model.with_parameters(perturbed_values(model, rng, length, angle, names))


def perturbed_values(
    model: RobotModel,
    rng: np.random.Generator,
    length: float = 1e-3,
    angle: float = 1e-3,
    names: list[str] | None = None,
) -> dict[str, float]:
    """The as-built values of :func:`perturbed` by name (SI): the robot's parameters and the set-up's."""
    from robotcal.simulation import as_built_values

    return as_built_values(model, rng, length, angle, names)


def perturbed_vector(
    model: RobotModel,
    rng: np.random.Generator,
    length: float = 1e-3,
    angle: float = 1e-3,
    names: list[str] | None = None,
) -> np.ndarray:
    """The as-built values of :func:`perturbed` as a vector of ``model``'s calibration space (SI), shape (C,):
    the robot's parameters (``model.parameter_names``, so a robot parameter's index is its own),
    then the set-up's (``model.setup_names``); ``model.with_parameters`` takes it."""
    values = perturbed_values(model, rng, length, angle, names)
    space = calibration_space(model)
    return np.array([values.get(n, v) for n, v in zip(space.names, space.nominal)])


def calibration_space(model: RobotModel):
    """``ParameterSpace.from_model(model)``: the robot's parameters, the device frame, the markers."""
    from robotcal.params import ParameterSpace

    return ParameterSpace.from_model(model)


def measure(truth: RobotModel, q: np.ndarray, sigma: float = 0.0, seed: int = 0, orientation: bool = False):
    """Exact tool positions (and orientations) of ``truth`` at ``q``, plus seeded noise."""
    from robotcal import Measurements, forward_kinematics

    T = forward_kinematics(truth, q)
    m = Measurements(q, T[:, :3, 3], orientation=T[:, :3, :3] if orientation else None)
    return m.with_noise(sigma, seed=seed) if sigma else m


def base_set(model: RobotModel, q: np.ndarray, spec: str = "all") -> list[str]:
    """The identifiable base set of ``spec`` over poses ``q`` (position data), noise-free."""
    from robotcal import identify

    return identify(model, measure(model, q), spec).names
