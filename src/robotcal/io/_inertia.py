"""Mass properties read from a file: kept when consistent, else refused, kept with a warning, or made consistent.

One rule for the robot-file readers: physically invalid mass properties (see
:func:`robotcal.model._robot.inertia_problem`) raise the reader's error, unless the caller asked
for ``repair_inertia=True``; then they are made consistent
(:func:`robotcal.model._robot.repair_inertia`) with a :class:`~robotcal.core._errors.RobotcalWarning`,
or the link is taken as massless when they cannot be. A caller that uses the kinematics only
(``kinematic=True``: pose design, identification, validation) gets a warning instead of the error,
and the link is read without those mass properties (a model holds none that are invalid); a
simulation needs them, so the commands that simulate keep the error. The URDF and MJCF readers call :func:`checked_inertia`,
and so does the YAML reader (``tests/test_inertia_rule.py`` checks all three).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from typing import Literal

from robotcal.core import RobotcalWarning
from robotcal.model import inertia_problem, repair_inertia

InertiaRule = Literal["refuse", "keep", "repair"]
"""What a reader does with physically invalid mass properties: raise, leave them out with a warning
(the caller uses the kinematics only), or make them consistent with a warning."""


def inertia_rule(repair_inertia: bool, kinematic: bool) -> InertiaRule:
    """The rule of a reader's ``repair_inertia=`` and ``kinematic=`` (repairing wins)."""
    return "repair" if repair_inertia else ("keep" if kinematic else "refuse")


KEPT = "left out, as the kinematics do not use it (a simulation makes it consistent, as repair_inertia=True does)"
"""The end of the warning about invalid mass properties that a kinematic reader leaves out."""


def warn_repair(message: str, stacklevel: int = 3) -> None:
    """Warn (:class:`~robotcal.core._errors.RobotcalWarning`) that mass properties were made consistent."""
    warnings.warn(message, RobotcalWarning, stacklevel=stacklevel)


def checked_inertia(
    mass: float,
    inertia: Sequence[float],
    *,
    repair: InertiaRule,
    refuse: Callable[[str], Exception],
    warning: Callable[[str, bool | None], str],
    problem: str | None = None,
) -> tuple[float, tuple[float, ...]] | None:
    """The mass properties to use: as given when consistent, else refused or made consistent.

    Parameters
    ----------
    mass : float
        kg.
    inertia : sequence of float, shape (6,)
        ``(ixx, iyy, izz, ixy, ixz, iyz)`` about the centre of mass, kg m^2.
    repair : {"refuse", "keep", "repair"}
        Invalid mass properties raise, are left out (None) with a warning, or are made consistent
        (with a warning); see :func:`inertia_rule`.
    refuse : callable
        ``refuse(problem)`` is the error raised by ``"refuse"``; it names the file and the link.
    warning : callable
        ``warning(problem, repaired)`` is the warning's message (``repaired`` False: the link is
        taken as massless; None: left out by ``"keep"``, and the message ends in :data:`KEPT`).
    problem : str, optional
        What is wrong (given, it is a problem even when empty); default
        :func:`~robotcal.model._robot.inertia_problem`'s finding.

    Returns
    -------
    (mass, inertia (6,)) or None
        None for a link taken as massless, or read without mass properties (``"keep"``).
    """
    problem = inertia_problem(mass, inertia) if problem is None else problem
    if problem is None:
        return mass, tuple(inertia)
    if repair == "refuse":
        raise refuse(problem) from None  # not chained to a caller's MuJoCo error
    if repair == "keep":
        warn_repair(warning(problem, None), stacklevel=4)
        return None
    fixed = repair_inertia(mass, inertia)
    said = warning(problem, fixed is not None)
    warn_repair(said if fixed is None else f"{said}: {changed(inertia, fixed[1])}", stacklevel=4)
    return fixed


def changed(inertia: Sequence[float], repaired: Sequence[float]) -> str:
    """What a repair changed: ``principal moments 0.002, 0.004, 0.008 -> 0.003004, 0.005004, 0.008 kg m^2 (mass kept)``.

    Parameters
    ----------
    inertia, repaired : sequence of float, shape (6,)
        ``(ixx, iyy, izz, ixy, ixz, iyz)`` before and after, kg m^2.
    """
    import numpy as np

    def moments(six: Sequence[float]) -> str:
        ixx, iyy, izz, ixy, ixz, iyz = (float(v) for v in six)
        e = np.linalg.eigvalsh(np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]))
        return ", ".join(f"{v:.4g}" for v in e)

    return f"principal moments {moments(inertia)} -> {moments(repaired)} kg m^2 (mass kept)"
