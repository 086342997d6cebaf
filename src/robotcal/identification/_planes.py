r"""The length that fixes the scale of a plane-contact calibration.

Plane contacts fix no scale: an arm with every length multiplied by :math:`c` touches planes
:math:`c` times as far at the same joint values, so the contacts fit it exactly as well (and a
smaller arm fits them better while they do not fit: every residual shrinks with it). One
length must be held at its nominal value, and not any one: a length that other lengths can
stand in for fixes nothing. ``d1``, along the first joint axis, is a translation of the whole
arm, which the planes' offsets absorb; of parallel offsets only the sum is seen, and one of
them takes up a change of another. Held alone, such a length lets the arm shrink to nothing,
every contact on its plane (:func:`~robotcal.identification.identify` refuses that fit).

:func:`scale_length` chooses the length by a first-order rule at the nominal robot, from the
robot's lengths (unit m: DH ``d`` and ``a``, URDF origins ``x, y, z``, the tool point; not the
device frame's ``base_*``) among the parameters asked for:

1. The *scale motion* is the motion of these lengths that moves every contact point away from
   the points' centre in proportion to its distance, up to a rigid motion of them all (which
   the planes absorb): the least-squares solution of smallest norm, in parameter scales, over
   the lengths' columns of the point Jacobian and the six rigid motions.
2. When that fit leaves a residual (above :data:`SCALE_TOL` of the points' spread), the lengths
   asked for cannot scale the arm: a length left out (``-a2``) fixes the scale, and nothing is
   held.
3. Holding a length fixes the scale when the other lengths asked for cannot scale the arm
   without it (2 again, without its column).
4. Of those, the one the scale motion moves most is held: the length the scale depends on
   most, a link across the arm (``a2``, the UR5e's upper arm; ``x3``, the origin of its elbow
   in a URDF). When none fixes the scale alone, none is held, and the fit's own check (the
   arm must not shrink) stays the safety net.

:func:`robotcal.workflow.calibrate` (and so ``robotcal identify``) applies it to plane contacts
alone, names the length in a warning and in ``result.json`` (``scale_length``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robotcal.core import is_length
from robotcal.identification._identifiability import RANK_TOL
from robotcal.identification._measurement import is_data, measurement_model
from robotcal.identification._problem import Problem, ResidualBlock
from robotcal.identification._protocol import MeasurementModel
from robotcal.kinematics import parameter_jacobian
from robotcal.model import RobotModel
from robotcal.params import ParameterSpace, select_parameters

SCALE_TOL = 1e-6
"""The lengths scale the arm when the scale motion's fit leaves less than this fraction of the points' spread."""


def _problem(model: RobotModel, contacts: Sequence[Any]) -> Problem:
    """The contacts' stacked problem at nominal (unit whitening), the planes after the robot's space."""
    models = [measurement_model(model, d) for d in contacts]
    space = ParameterSpace.from_model(model).with_blocks(*(b for m in models for b in m.nuisance))
    blocks, col = [], len(space) - len(space.always_fitted)
    for m in models:
        q = sum(len(b) for b in m.nuisance)
        blocks.append(ResidualBlock(measurement=m, whitener=np.eye(m.dim), nuisance=slice(col, col + q)))
        col += q
    return Problem(model, space, tuple(blocks))


def _scale_motion(problem: Problem, cols: list[int]) -> tuple[NDArray[np.float64], float]:
    """The motion of the lengths ``cols`` (space indices) that scales the arm about its contact points'
    centre, up to a rigid motion (which the planes absorb), in parameter scales (k,): the least-squares
    one of smallest norm, and the relative residual of that fit (0: the lengths scale the arm)."""
    space = problem.space
    q = np.vstack([b.measurement.q for b in problem.blocks])
    T, J = parameter_jacobian(problem.chain, q, space.nominal)
    c = T[:, :3, 3] - T[:, :3, 3].mean(axis=0)  # (N, 3): what a scale motion moves each point by
    skew = np.zeros((len(c), 3, 3))
    skew[:, 0, 1], skew[:, 0, 2], skew[:, 1, 2] = -c[:, 2], c[:, 1], -c[:, 0]
    skew -= skew.transpose(0, 2, 1)  # [c]x: a rotation w moves a point by w x c = -[c]x w
    rigid = np.concatenate([np.broadcast_to(np.eye(3), (len(c), 3, 3)), -skew], axis=2)
    M = np.concatenate([J[:, :3, cols] * space.scales[cols], rigid], axis=2).reshape(3 * len(c), -1)
    sol, *_ = np.linalg.lstsq(M, c.ravel(), rcond=RANK_TOL)
    rho = float(np.linalg.norm(M @ sol - c.ravel()) / max(float(np.linalg.norm(c)), 1e-300))
    return sol[: len(cols)], rho


def scale_length(model: RobotModel, contacts: Any, parameters: Any) -> str | None:
    """The length to hold so that plane contacts fix the arm's scale, or None (see the module docstring).

    Parameters
    ----------
    model : RobotModel
        The robot as it will be fitted.
    contacts : PlaneContacts, a measurement model, or a sequence of them
        The plane contacts (or other data that fix no scale, as their models): the only data of the
        fit (with points or distances the scale is fixed).
    parameters : str or sequence of str
        The parameters asked for (names, patterns, groups, as :func:`~robotcal.identification.identify` takes).

    Returns
    -------
    str or None
        The name of the robot's length to leave out of the fit, by the rule of the module
        docstring; None when the lengths asked for cannot scale the arm (a length across it
        was left out), or when no single length would fix the scale.
    """
    blocks = [contacts] if is_data(contacts) else list(contacts)
    problem = _problem(model, blocks)
    space = problem.space
    asked = set(select_parameters(space, parameters))
    lengths = [space.index(n) for n in model.parameter_names if is_length(space.units[space.index(n)])]
    lengths = [c for c in lengths if c in asked]
    v, rho = _scale_motion(problem, lengths)
    if not lengths or rho > SCALE_TOL:
        return None  # the lengths asked for cannot scale the arm: what is held fixes the scale
    fixing = [i for i in range(len(lengths)) if _scale_motion(problem, lengths[:i] + lengths[i + 1 :])[1] > SCALE_TOL]
    if not fixing:
        return None
    return space.names[lengths[max(fixing, key=lambda i: (abs(v[i]), -i))]]


def scale_warning(name: str) -> str:
    """What holding ``name`` for the scale means, for the result's warnings."""
    return (
        f"plane contacts alone fix no scale, and parameters= left out no length that fixes it: {name} is held at "
        f"its nominal value, the length the scale depends on most (the rule of robotcal.identification.scale_length), so the calibrated arm has "
        f"the size of its nominal {name}; to hold another length, leave it out of parameters= (as '-{name}' "
        "would this one), or add points or ball-bar distances"
    )


def fixes_no_scale(models: Sequence[MeasurementModel]) -> bool:
    """Whether measurement models (one or more) are all of data that fix no scale (plane contacts)."""
    return bool(models) and not any(m.fixes_scale for m in models)
