"""Exception types raised by robotcal.

Every error that is the user's to fix (a bad file, an unknown parameter, data that cannot
determine what was asked) is a :class:`RobotcalError`; the command line prints its message on
one line and exits with status 2.
"""

from __future__ import annotations


class RobotcalError(Exception):
    """Base class of every error robotcal raises for bad input or an ill-posed problem."""


class ModelError(RobotcalError):
    """A robot description is malformed (missing field, wrong length, NaN, unknown value)."""


class ParameterError(RobotcalError):
    """A parameter name or pattern does not name a parameter of the model."""


class DataError(RobotcalError):
    """Measurements are malformed or too few for the problem asked."""


class IdentifiabilityError(RobotcalError):
    """The data cannot determine the parameters asked for (rank-deficient Jacobian)."""


class SimulationError(RobotcalError):
    """The multibody simulation could not be built or became unstable."""


class RobotcalWarning(UserWarning):
    """Something was accepted but changed or doubtful (an inertia made consistent); the message names it."""


class RobotcalNote(RobotcalWarning):
    """A choice made for the caller that shapes the result (the chain a robot file implies); the message says which.

    A :class:`RobotcalWarning`, so filters and ``pytest.warns`` see it; the command line prints it
    as a note, not a warning.
    """
