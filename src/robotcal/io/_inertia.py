"""Mass properties read from a file: kept when consistent, else refused or made consistent.

One rule for the robot-file readers: physically invalid mass properties (see
:func:`robotcal.model._robot.inertia_problem`) raise the reader's error, unless the caller asked
for ``repair_inertia=True``; then they are made consistent
(:func:`robotcal.model._robot.repair_inertia`) with a :class:`~robotcal.core._errors.RobotcalWarning`,
or the link is taken as massless when they cannot be. The URDF and MJCF readers call
:func:`checked_inertia`, and so does the YAML reader (``tests/test_inertia_rule.py`` checks all three).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence

from robotcal.core._errors import RobotcalWarning
from robotcal.model._robot import inertia_problem, repair_inertia


def warn_repair(message: str, stacklevel: int = 3) -> None:
    """Warn (:class:`~robotcal.core._errors.RobotcalWarning`) that mass properties were made consistent."""
    warnings.warn(message, RobotcalWarning, stacklevel=stacklevel)


def checked_inertia(
    mass: float,
    inertia: Sequence[float],
    *,
    repair: bool,
    refuse: Callable[[str], Exception],
    warning: Callable[[str, bool], str],
    problem: str | None = None,
) -> tuple[float, tuple[float, ...]] | None:
    """The mass properties to use: as given when consistent, else refused or made consistent.

    Parameters
    ----------
    mass : float
        kg.
    inertia : sequence of float, shape (6,)
        ``(ixx, iyy, izz, ixy, ixz, iyz)`` about the centre of mass, kg m^2.
    repair : bool
        Make invalid mass properties consistent (with a warning) instead of raising.
    refuse : callable
        ``refuse(problem)`` is the error raised without ``repair``; it names the file and the link.
    warning : callable
        ``warning(problem, repaired)`` is the warning's message (``repaired`` False: the link is
        taken as massless).
    problem : str, optional
        What is wrong (given, it is a problem even when empty); default
        :func:`~robotcal.model._robot.inertia_problem`'s finding.

    Returns
    -------
    (mass, inertia (6,)) or None
        None for a link taken as massless.
    """
    problem = inertia_problem(mass, inertia) if problem is None else problem
    if problem is None:
        return mass, tuple(inertia)
    if not repair:
        raise refuse(problem) from None  # not chained to a caller's MuJoCo error
    fixed = repair_inertia(mass, inertia)
    warn_repair(warning(problem, fixed is not None), stacklevel=4)
    return fixed
