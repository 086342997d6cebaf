"""Random as-built arms for calibration studies: small errors in every geometric parameter.

The errors cover the robot's own geometric parameters and its set-up's (the device frame
``base_*`` and the markers' offsets), and the encoder gains only when ``gain_std`` asks for
them. They are drawn in one fixed order: joint rows, device frame, tool, markers (the order of
the robot's vector before the set-up left it, so that a seed gives the same arm as it always
did), then the gains: a draw without gains is the one it always was, and a draw with gains
differs from it in the gains only.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from robotcal.core import DataError, is_length
from robotcal.model import ROBOT_FAMILIES, RobotModel
from robotcal.params import ParameterSpace


def draw_order(model: RobotModel) -> list[str]:
    """The geometric parameters of ``model`` and its set-up, in the order their errors are drawn.

    They are the parameters of the built-in families ``rows`` and ``mimic`` (in the robot's
    order), the device frame, ``tool`` and the markers; a plug-in family's parameters are not
    drawn (they stay at the model's values).
    """
    kinds = {f.kind: {p.name for p in f.params(model)} for f in ROBOT_FAMILIES}
    rows = [n for n in model.parameter_names if n in kinds["rows"] | kinds["mimic"]]
    tool = [n for n in model.parameter_names if n in kinds["tool"]]
    return rows + list(model.setup_names[:6]) + tool + list(model.setup_names[6:])


def as_built_values(
    model: RobotModel,
    rng: np.random.Generator,
    length: float = 1e-3,
    angle: float = 1e-3,
    names: Sequence[str] | None = None,
    gain_std: float | None = None,
) -> dict[str, float]:
    """As-built values by name (SI): nominal plus N(0, length) or N(0, angle) errors.

    Parameters
    ----------
    model : RobotModel
        The nominal robot.
    rng : numpy.random.Generator
        The draws' generator (seeded by the caller).
    length, angle : float
        Standard deviations of the errors of lengths (m) and of angles (rad).
    names : sequence of str, optional
        Only these parameters get their error (the others stay nominal; every error is still
        drawn, so a seed gives the same error to a parameter whatever ``names`` holds).
    gain_std : float, optional
        Standard deviation of the encoder gains' errors (dimensionless: 1e-4 is 100 ppm), drawn
        after every geometric error; None (the default) leaves the gains nominal and out of the
        result, and draws nothing more. ``names`` does not select gains: ``gain_std`` does.

    Returns
    -------
    dict of str to float
        Every name of :func:`draw_order`, and with ``gain_std`` every gain
        (``model.gain_names``); ``model.with_parameters`` takes it.
    """
    if not all(np.isfinite(v) and v >= 0 for v in (length, angle)):
        raise DataError(f"length= and angle= must be finite and non-negative, got {length!r} and {angle!r}")
    if gain_std is not None and not (np.isfinite(gain_std) and 0 <= gain_std < 0.1):
        raise DataError(f"gain_std= must be a finite number in [0, 0.1) (0.1 is 10 %), got {gain_std!r}")
    space = ParameterSpace.from_model(model)
    order = draw_order(model)
    lengths = np.array([is_length(space.units[space.index(n)]) for n in order])
    errors = np.where(lengths, rng.normal(0, length, lengths.size), rng.normal(0, angle, lengths.size))
    if names is not None:
        unknown = sorted(set(names) - set(order))
        if unknown:
            raise DataError(f"names= holds {', '.join(unknown)}, not geometric parameters of model {model.name!r}")
        errors = np.where([n in names for n in order], errors, 0.0)
    values = {n: float(space.nominal[space.index(n)] + e) for n, e in zip(order, errors)}
    if gain_std is not None:  # after every geometric draw: those stay what the seed always gave
        gains = model.gain_names
        drawn = rng.normal(0, gain_std, len(gains))
        values.update({g: float(model.parameters[model.parameter_index(g)] + e) for g, e in zip(gains, drawn)})
    return values
