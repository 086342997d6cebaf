"""Calibrating a robot from measurements, end to end, with held-out accuracy by default.

:func:`calibrate` is what ``robotcal identify`` runs:

1. Hold out part of the poses (``holdout`` fraction, seeded), or run ``folds``-fold
   cross-validation; ``holdout=0`` uses every pose for the fit.
2. Register the measuring device (base frame and tool point) in closed form from the nominal
   model (:mod:`robotcal.identification._registration`), so the fit converges wherever the device stands.
   With ``frame="known"`` the data are in the robot's base frame: nothing is registered and
   ``base_*`` is held at nominal, in every fit below.
3. Fit the base and tool frames alone (the tool point only, with ``frame="known"``): that is the
   *before* (frames-only) model. The improvement reported is the calibration's, not the frames'.
4. Choose the parameter set. ``"auto"`` compares, by cross-validation on the fit poses only,
   the frames alone, then the frames with the joint offsets, then more and more of the
   identifiable set in the order of a pivoted QR of the scaled Jacobian (while every fold
   has :data:`MIN_REDUNDANCY` equations per identifiable parameter). Each pose is predicted
   by the fit to the other folds, and the smallest set that the best one does not beat by
   more than :data:`SIGNIFICANCE` standard errors of the paired, per-pose difference is
   taken, since with few poses a large set overfits. A set given by name is fitted with the
   frames, which registration only estimated.
5. Fit that set, starting from the registered model.
6. Report the per-pose position error on the held-out poses, before and after: mean, RMS,
   standard deviation, maximum and 95th percentile (ISO 9283 style), in mm, with 95 %
   confidence intervals on both RMS values and on their paired difference
   (:func:`robotcal.validation._compare.compare_errors`). When the improvement over the frames-only
   model is not significant, a warning says so. With ``holdout=0`` there is no held-out
   figure: the fit residuals are reported instead, labelled as such.
7. Judge the frames and the result (``frame``, ``written`` of the result):

   * the frames-only model against the nominal one (registered, with ``frame="fit"``) on the
     held-out poses: a frame the data fix significantly worse than the nominal one gets a warning;
   * with ``frame="known"``, residuals far above the noise that a registered device frame
     explains fail the check (:data:`KNOWN_FRAME_LIMIT_M`): the data are not in the base frame;
   * when the calibrated model is significantly worse than the frames-only one on the held-out
     poses, the frames-only model is the result (the fit is kept as ``rejected``), with a
     warning; ``fallback=False`` keeps the calibrated one. A difference that is not significant
     keeps the calibrated model, and the result says so.

The parts live beside this module: the record
:class:`CalibrationResult` and its ``result.json`` (:mod:`robotcal.workflow._result`), the
cross-validated choice of step 4 (:mod:`robotcal.workflow._auto`), the frame rule and the fallback of
step 7 (:mod:`robotcal.workflow._frame`), the flow of one point set (:mod:`robotcal.workflow._points`)
and that of other measurement types and mixed lists (:mod:`robotcal.workflow._blocks`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import Any

from robotcal.core import DataError, ImplausibleError
from robotcal.identification import type_of
from robotcal.model import RobotModel
from robotcal.validation import check_extent, check_fit
from robotcal.workflow._blocks import _blocks_of, calibrate_blocks
from robotcal.workflow._points import _calibrate_points
from robotcal.workflow._result import CalibrationResult


def calibrate(
    model: RobotModel, data: Any, parameters: str | Sequence[str] = "auto", *, holdout: float = 0.25,
    folds: int | None = None, seed: int = 0, register_frames: bool = True, frame: str = "fit", fallback: bool = True,
    progress: Any = None, accept_implausible: bool = False, **identify_options: Any,
) -> CalibrationResult:  # fmt: skip
    """Calibrate ``model`` from ``data`` with held-out accuracy (see the module docstring).

    Before the fit the data's extent is compared with the nominal robot's
    (:func:`robotcal.validation._plausible.check_extent`); after it, the fitted robot with the nominal one and the
    residuals with the noise (:func:`robotcal.validation._plausible.check_fit`).

    Parameters
    ----------
    model : RobotModel
        The nominal robot.
    data : Measurements, DistanceData, PlaneContacts, data of a registered measurement type, or a list of them
        Measured poses in the device frame, ball-bar distances, plane contacts. Except for one Measurements,
        ``parameters`` must be named (not ``auto``), the held-out part is taken per block (poses, pairs, contacts)
        and only points are registered.
    parameters : str or sequence of str
        ``"auto"`` (cross-validated choice) or names, patterns and groups.
    holdout : float
        Fraction of poses held out, in [0, 0.9]; 0 uses all.
    folds : int, optional
        K-fold cross-validation of the accuracy instead of one held-out part (K >= 2).
    seed : int
        Seed of the split and of the cross-validation folds.
    register_frames : bool
        Estimate the device frame and tool point in closed form first (with ``frame="fit"``).
    frame : {'fit', 'known'}
        ``"fit"``: the data are in a measuring device's frame, registered and fitted (``base_*``); ``"known"``:
        they are in the robot's base frame, so nothing is registered and ``base_*`` is held at nominal (the tool
        point is fitted along either way). With ``"known"``, data that are plainly not in the base frame (see
        :data:`KNOWN_FRAME_LIMIT_M`) fail ``frame["check"]`` of the result.
    fallback : bool
        When the calibrated model is significantly worse than the frames-only one on the held-out poses, write
        the frames-only model instead (with a warning); ``False`` keeps the calibrated one.
    progress : callable, optional
        Called as ``progress(done, total, what)`` as the work advances.
    accept_implausible : bool
        Return an implausible result (status ``implausible``, its findings in ``plausibility`` and the warnings)
        instead of raising, and fit data whose extent is off (a warning instead of the refusal).
    **identify_options
        Passed to :func:`robotcal.identification.identify` (method, loss, weights, ...).

    Raises
    ------
    DataError
        Bad input; data whose extent is below 1/100 or above 100 times the nominal robot's, naming the unit the
        data most likely are in.
    ImplausibleError
        The fit is implausible (a robot length moved by more than 20 % of the reach, residuals no device
        explains); its ``result`` is the :class:`CalibrationResult`, marked ``implausible``.
    """
    flow, blocks = _flow(data, holdout)
    extent, problems = check_extent(model, blocks, refuse=not accept_implausible)
    tell = progress or (lambda done, total, what: None)
    c = flow(model, data, parameters, holdout, folds, seed, register_frames, tell, identify_options,
             frame=frame, fallback=fallback)  # fmt: skip
    return _judged(c, blocks, extent, problems, accept_implausible)


def _flow(data: Any, holdout: float) -> tuple[Callable[..., CalibrationResult], list[Any]]:
    """The flow that calibrates ``data`` (:func:`_calibrate_points` for one point set, the paper's flow, else
    :func:`calibrate_blocks`) and its data sets; a DataError names ``holdout=`` outside [0, 0.9]."""
    if not (0.0 <= holdout <= 0.9):
        raise DataError(f"holdout= must be a fraction in [0, 0.9], got {holdout}")
    if (mtype := type_of(data)) is not None and mtype.kind == "point":
        return _calibrate_points, [data]
    return calibrate_blocks, [d for d, _ in _blocks_of(data)]


ACCEPTED = "accepted although implausible (accept_implausible=True); do not use it as a calibration: "


def _judged(
    c: CalibrationResult, blocks: list[Any], extent: list[Any], problems: list[str], accept: bool
) -> CalibrationResult:
    """``c`` with its plausibility; an implausible one raises :class:`ImplausibleError` unless ``accept``.

    The fit judged is the calibrated one, also when the fallback wrote the frames-only model (which
    fits data that differ from the nominal robot no better than the nominal robot does). Data that
    ``frame="known"`` says are in the base frame, and plainly are not, fail that check instead (its
    message names ``frame="fit"``)."""
    fitted = c.rejected if c.rejected is not None else c.result
    p = check_fit(c.model, fitted, blocks, accepted=accept, extent=extent)
    p = replace(p, findings=tuple(problems) + p.findings)
    c = replace(c, plausibility=p)
    if not p.implausible or (c.frame_failed and not problems):
        return c
    if not accept:
        raise ImplausibleError(p.message, c)
    return replace(c, warnings=[ACCEPTED + p.message] + list(c.warnings))
