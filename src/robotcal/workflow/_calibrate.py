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
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from robotcal.core._errors import DataError, IdentifiabilityError, ImplausibleError
from robotcal.core._random import generator
from robotcal.core._transforms import matrix_to_rpy
from robotcal.identification._identifiability import BASE_MARGIN, RANK_TOL, TIE_BREAK
from robotcal.identification._measurement import is_data, kinds_text, measurement_model, type_kind, type_of
from robotcal.identification._planes import fixes_no_scale, scale_length, scale_warning
from robotcal.identification._point import pose_groups
from robotcal.identification._protocol import MeasurementModel
from robotcal.identification._registration import Registration, register
from robotcal.identification._result import without_fixed
from robotcal.identification._solve import IdentificationResult, identify
from robotcal.kinematics._chain import compile_chain, marker_jacobian, marker_points
from robotcal.measure._measurements import Measurements
from robotcal.model._robot import RobotModel
from robotcal.params._groups import parameter_groups, select_names, select_parameters
from robotcal.params._space import ParameterSpace
from robotcal.validation._compare import (
    compare_errors,
    comparison_warnings,
    error_stats,
    format_interval,
    heldout_residuals,
)
from robotcal.validation._plausible import Plausibility, check_extent, check_fit
from robotcal.workflow._records import Holdout, Poses

FRAMES = "base,tool"
REGISTERED = ("tool_x", "tool_y", "tool_z")
"""The tool parameters the closed-form registration sets (the tool point), besides the device frame."""
FRAMES_6DOF = "base,tool_frame"
CV_FOLDS = 5
MIN_REDUNDANCY = 1.5
"""``auto`` cross-validates only sets with at least this many equations per identifiable
parameter in every fold's fit."""
FRAME_RULES = ("fit", "known")
"""``frame="fit"``: the data are in a device frame, registered and fitted; ``"known"``: they are in the
robot's base frame, so nothing is registered and ``base_*`` is held at nominal."""
KNOWN_FRAME_NOISE_RATIO = 10.0
"""With ``frame="known"``, position residuals (RMS per axis) above this many times the declared noise
(``covariance=``) after the fit say the data are not in the base frame..."""
KNOWN_FRAME_LIMIT_M = 1e-3
"""... or above this (1 mm per axis) when no noise is declared; and only when a device frame registered
on the nominal model at least halves them (:data:`KNOWN_FRAME_REGISTERED`): a frame explains the misfit."""
KNOWN_FRAME_REGISTERED = 0.5
"""The fraction of the residual RMS below which the registered nominal model must come for the check to fail."""
SIGNIFICANCE = 2.0
"""``auto`` takes a larger parameter set only when it lowers the cross-validated squared error
by more than this many standard errors of the paired, per-pose difference."""


def position_errors(model: RobotModel, fit: IdentificationResult | None, data: Measurements) -> NDArray[np.float64]:
    """Model minus measured positions, (N, 3), m (each row's marker): of ``model`` as ``fit`` left it
    (its robot parameters, device frame and markers), or of ``model`` itself (``fit`` None)."""
    if fit is None:
        return marker_points(model, data.q, data.marker) - data.position
    space, phi = fit.calibration_vector(model)
    return marker_points(compile_chain(model, space), data.q, data.marker, phi) - data.position


def _calibration_jacobian(model: RobotModel, data: Measurements) -> tuple[ParameterSpace, NDArray[np.float64]]:
    """The calibration space of ``model`` and the nominal marker Jacobian over it, (N, 3, C)."""
    space = ParameterSpace.from_model(model)
    marker = data.marker if data.marker is not None else np.zeros(len(data), dtype=int)
    return space, marker_jacobian(compile_chain(model, space), data.q, marker)[1]


@dataclass(frozen=True, kw_only=True)
class CalibrationResult:
    """Outcome of :func:`calibrate`.

    Attributes
    ----------
    model : RobotModel
        The registered starting model: the nominal one seen from the device.
    result : IdentificationResult
        The final fit (parameters relative to ``model``).
    before : IdentificationResult
        The frames-only fit (the "before" model).
    registration : Registration
        The closed-form device frame and tool point; with ``register_frames=False``, the
        identity frame and a zero tool point, with the RMS distance of the nominal model to
        the fit data (never NaN).
    parameters_asked : str
        The parameter specification asked for (``auto`` or names).
    cv_curve : list of dict
        With ``auto``: each candidate set's size, names and cross-validated RMS (mm).
    holdout : Holdout
        The method (``holdout``, ``K-fold cross-validation`` or ``none``) and, unless it is
        ``none``, the comparison of :func:`robotcal.validation._compare.compare_errors` (``count``,
        ``poses``, ``before`` and ``after`` with ``rms_ci95``, ``difference`` and ``verdict``, mm),
        per block with several (``blocks``).
    poses : Poses
        Indices of the poses used for the fit and held out, with the outlier flags.
    warnings : list of str
    """

    model: RobotModel
    result: IdentificationResult
    before: IdentificationResult
    registration: Registration
    parameters_asked: str
    cv_curve: list[dict[str, Any]] = field(default_factory=list)
    holdout: Holdout = field(default_factory=lambda: Holdout(method="none"))
    poses: Poses = field(default_factory=lambda: Poses.from_dict({"used": [], "held_out": []}))
    warnings: list[str] = field(default_factory=list)
    heldout_errors: tuple[NDArray[np.float64], NDArray[np.float64]] = field(
        default_factory=lambda: (np.zeros((0, 3)), np.zeros((0, 3)))
    )
    """Per-pose held-out position errors (before, after), each (n, 3), m."""
    registered: bool = True
    """Whether the device frame and tool point were registered in closed form."""
    seed: int = 0
    """The seed of the split, the folds and the intervals."""
    scale_length: str | None = None
    """Plane contacts alone: the length held at nominal to fix the scale, when the parameters asked
    for fixed none (:func:`robotcal.identification._planes.scale_length`), else None."""
    frame: dict[str, Any] = field(default_factory=lambda: {"rule": "fit"})
    """The frame rule (``rule``: ``fit`` or ``known``, with ``meaning``), the frame parameters ``held``, the
    check of ``known`` (``check``: ``passed``, figures, ``message``) and the frames-only model against the
    nominal one on the held-out poses (``frames_vs_nominal``, a :func:`compare_errors` comparison)."""
    written: dict[str, Any] = field(default_factory=dict)
    """Which model was written (``model``: ``calibrated`` or ``frames-only``), why (``reason``), and whether
    the fallback was allowed (``fallback``)."""
    rejected: IdentificationResult | None = None
    """The calibrated fit that the fallback set aside (None when it is :attr:`result`)."""
    plausibility: Plausibility | None = None
    """What :func:`robotcal.validation._plausible.check_fit` found; None until it ran, and for a plausible fit
    no trace in ``result.json``."""

    @property
    def frame_failed(self) -> bool:
        """``frame="known"`` and the data plainly not in the base frame (see :data:`KNOWN_FRAME_LIMIT_M`)."""
        return (self.frame.get("check") or {}).get("passed") is False

    @property
    def status(self) -> str:
        """``implausible`` when the plausibility checks found a problem, else the fit's status."""
        return "implausible" if self.plausibility is not None and self.plausibility.implausible else self.result.status

    @property
    def message(self) -> str:
        """The plausibility findings, else the fit's message."""
        p = self.plausibility
        return p.message if p is not None and p.implausible else self.result.message

    @property
    def quantities(self) -> tuple[str, ...]:
        """What was fitted: ``('position',)`` or ``('position', 'orientation')``."""
        return tuple(self.result.quantities)

    @property
    def noise_sigmas(self) -> dict[str, float]:
        """Noise level per fitted quantity, SI (m, rad); a level that is not finite is left out (JSON has no NaN)."""
        return {k: float(v) for k, v in self.result.noise_sigmas.items() if np.isfinite(v)}

    @property
    def fit_residuals(self) -> dict[str, Any]:
        """Statistics of the fit residuals (the poses that were fitted), before and after, mm."""
        return {
            "label": "fit residuals (the fitted poses themselves: optimistic, not an accuracy)",
            "count": int(len(self.result.residuals)),
            "before_mm": error_stats(self.before.residuals[:, :3]),
            "after_mm": error_stats(self.result.residuals[:, :3]),
        }

    @property
    def calibrated(self) -> RobotModel:
        """The calibrated robot, with its identified base and tool frames."""
        return self.result.calibrated_model(self.model)

    @property
    def before_model(self) -> RobotModel:
        """Nominal kinematics with the fitted base and tool frames."""
        return self.before.calibrated_model(self.model)

    @property
    def device_frame(self) -> dict[str, Any] | None:
        """Where the device sees the robot after the fit, or None when no block measured points.

        ``xyz_m`` and ``rpy_deg`` of the transform from the nominal model's world frame to the
        device's (the closed-form registration, then the fitted ``base_*``); ``fitted``: the
        ``base_*`` the fit determined; ``held``: those it held at the registration's value
        (another parameter stands for them, such as ``theta1`` for ``base_rz``).
        """
        if "position" not in self.quantities:
            return None
        D = self.calibrated.base @ np.linalg.solve(self.model.base, self.registration.base)
        frame = [n for n in self.model.setup_names[:6]]
        return {
            "xyz_m": D[:3, 3].tolist(),
            "rpy_deg": np.degrees(matrix_to_rpy(D[:3, :3])).tolist(),
            "fitted": [n for n in frame if n in self.result.names],
            "held": [n for n in frame if n not in self.result.names],
        }

    def to_dict(self, **extra: Any) -> dict[str, Any]:
        """The ``result.json`` document (SI units; accuracy statistics in mm); ``extra`` is merged in.

        ``read=`` (a reader's :meth:`~robotcal.io._datafiles.ReadReport.to_dict`) also puts its
        dropped rows in ``poses`` and its warnings first in ``warnings``; ``model_warnings=``
        (the robot reader's notes and warnings) go before them."""
        r = self.result
        nominal, names = self.model.parameters, set(self.model.parameter_names)
        report = r.identifiability
        assert report is not None  # identify() always reports it
        read = extra.get("read") or {}
        dropped = self.poses.dropped if self.poses.dropped is not None else tuple(read.get("dropped", []))
        poses = replace(self.poses, dropped=dropped, outlier_scores=tuple(r.outlier_scores.tolist()))
        reg = {**self.registration.to_dict(), "registered": self.registered}
        p = self.plausibility
        judged = {"plausibility": p.to_dict()} if p is not None and p.implausible else {}  # a plausible fit: no trace
        return {
            "status": self.status,
            "message": self.message,
            **judged,
            "model": self.model.name,
            "method": r.method,
            "loss": r.loss,
            "model_source": None,
            "data": None,
            "read": None,
            "seed": self.seed,
            "quantities": list(self.quantities),
            "noise_sigmas": self.noise_sigmas,
            "parameters_asked": self.parameters_asked,
            "parameters": [
                {
                    "name": n,
                    "unit": u,
                    "nominal": float(nominal[self.model.parameter_index(n)]) if n in names else float(a),
                    "identified": float(v),
                    "std": float(s),
                }
                | ({"stands_for": r.stands_for(n)} if r.stands_for(n) != n else {})
                for n, u, v, s, a in zip(r.names, r.units, r.identified, r.std, r.initial)
            ],
            "prior": r.prior,
            "unidentifiable": r.unidentifiable,
            "identifiability": {
                **report.to_dict(),
                "condition_number": r.condition_number if np.isfinite(r.condition_number) else None,
            },
            "holdout": self.holdout.to_dict(),
            "fit_residuals": self.fit_residuals,
            "cv_curve": self.cv_curve,
            "registration": reg,
            "device_frame": self.device_frame,
            "iterations": r.iterations,
            "noise_sigma_m": float(r.noise_sigma) if np.isfinite(r.noise_sigma) else None,
            "high_correlations": [{"a": a, "b": b, "correlation": x} for a, b, x in r.high_correlations()],
            "correlation": r.correlation.tolist(),
            "poses": poses.to_dict(),
            "residuals_m": r.residuals.tolist(),
            "history": [vars(h) for h in r.history],
            "base_set_rounds": list(r.base_set_rounds),
            "scale_length": self.scale_length,
            "frame": self.frame,
            "model_written": self.written,
            # what the robot's and the data's readers accepted (the chain chosen, an inertia left out), first
            "warnings": list(extra.get("model_warnings", [])) + list(read.get("warnings", [])) + list(self.warnings),
            **extra,
        }


def _folds(data: Measurements, folds: int, seed: int) -> list[NDArray[np.intp]]:
    """Row indices of ``folds`` parts, split by pose, seeded."""
    groups = pose_groups(data)
    order = generator(seed).permutation(groups.max() + 1)
    return [np.flatnonzero(np.isin(groups, part)) for part in np.array_split(order, folds)]


def _cv_errors(
    model: RobotModel,
    data: Measurements,
    names: Sequence[str],
    folds: int,
    seed: int,
    starts: list[NDArray[np.float64]] | None = None,
    on_fold: Any = None,
    **kw: Any,
) -> tuple[NDArray[np.float64], list]:
    """Out-of-fold squared position error of every row, shape (N,), m^2: each pose predicted by
    the fit to the other folds; and each fold's solution. ``starts`` warm-starts each fold's
    fit (the nested smaller set's solution on the same fold); ``on_fold(k)`` is called as fold k starts."""
    parts = _folds(data, folds, seed)
    sq = np.zeros(len(data))
    solutions = []
    for k in range(folds):
        if on_fold is not None:
            on_fold(k)
        test = parts[k]
        train = np.concatenate([parts[j] for j in range(folds) if j != k])
        res = identify(model, data.subset(train), names, initial=None if starts is None else starts[k], **kw)
        e = position_errors(model, res, data.subset(test))
        sq[test] = np.sum(e**2, axis=1)
        solutions.append(res.calibration_vector(model)[1])
    return sq, solutions


def _choose(curve_sq: list[NDArray[np.float64]], groups: NDArray[np.intp]) -> tuple[int, list[dict[str, float]]]:
    """The smallest candidate that no larger one beats by more than its uncertainty.

    ``curve_sq`` holds each candidate's out-of-fold squared errors per row. Differences are
    paired by pose: the best candidate (lowest mean) is compared with each smaller one, and
    the smallest whose mean squared error exceeds the best's by less than
    :data:`SIGNIFICANCE` standard errors of the paired difference is chosen.
    """
    per_pose = [np.bincount(groups, weights=sq) for sq in curve_sq]  # summed over a pose's markers
    means = [float(p.mean()) for p in per_pose]
    best = int(np.argmin(means))
    stats = []
    for p in per_pose:
        d = p - per_pose[best]
        se = float(d.std(ddof=1) / np.sqrt(d.size)) if d.size > 1 else 0.0
        stats.append({"diff": float(d.mean()), "se": se})
    chosen = next(i for i, st in enumerate(stats) if st["diff"] <= SIGNIFICANCE * st["se"] or i == best)
    return chosen, stats


def _with_frames(model: RobotModel, parameters: str | Sequence[str], frames: list[str]) -> list[str]:
    """The selection plus the frames, in the calibration space's order."""
    space = ParameterSpace.from_model(model)
    chosen = set(select_parameters(space, parameters)) | {space.index(n) for n in frames}
    return [space.names[i] for i in sorted(chosen)]


def _auto(
    start: RobotModel,
    fit: Measurements,
    frames: list[str],
    six_dof: bool,
    seed: int,
    opts: dict[str, Any],
    tell: Any,
    cv_curve: list[dict[str, Any]],
    held: Sequence[str] = (),
) -> list[str]:
    """``parameters="auto"``: cross-validate nested candidate sets and choose one (see :func:`_choose`);
    ``held`` (the frame rule's) are in none of them."""
    groups = pose_groups(fit)
    fit_poses = int(groups.max()) + 1
    folds_cv = min(CV_FOLDS, fit_poses)
    if fit_poses < 2 * folds_cv or folds_cv < 2:
        raise DataError(f"parameters='auto' needs at least 10 fit poses for its cross-validation, got {fit_poses}")
    sets = candidate_sets(start, fit, frames, held)
    # A fold's fit needs MIN_REDUNDANCY equations per identifiable parameter to say anything
    dim = 6 if six_dof else 3
    train_rows = len(fit) - max(len(part) for part in _folds(fit, folds_cv, seed))
    sizes = _base_sizes(start, fit, sets)
    sets = [names for i, names in enumerate(sets) if i == 0 or sizes[i] * MIN_REDUNDANCY <= train_rows * dim]
    squared: list[NDArray[np.float64]] = []
    starts = None
    for step, names in enumerate(sets):
        what = f"cross-validating {len(names)} parameters"
        tell(step, len(sets) + 1, what)
        fold = lambda k, s=step, w=what: tell(s, len(sets) + 1, f"{w}: fold {k + 1}/{folds_cv}")  # noqa: E731
        try:
            sq, starts = _cv_errors(
                start, fit, names, folds_cv, seed, starts, fold, **{k: v for k, v in opts.items() if k != "initial"}
            )
        except DataError:
            break  # too many parameters for the folds' poses: stop growing
        squared.append(sq)
        per_pose = np.bincount(groups, weights=sq)
        rms = float(np.sqrt(per_pose.mean()))
        se_mse = float(per_pose.std(ddof=1) / np.sqrt(per_pose.size))
        # standard error of the RMS by the delta method: se(mse) / (2 rms)
        cv_curve.append(
            {
                "count": len(names),
                "parameters": names,
                "cv_rms_mm": rms * 1e3,
                "cv_se_mm": se_mse / (2 * rms) * 1e3 if rms > 0 else 0.0,
            }
        )
    chosen, stats = _choose(squared, groups)
    for i, (row, st) in enumerate(zip(cv_curve, stats)):
        row["chosen"] = i == chosen
        row["excess_mse_mm2"] = st["diff"] * 1e6
        row["excess_se_mm2"] = st["se"] * 1e6
    return list(cv_curve[chosen]["parameters"])


def _base_sizes(model: RobotModel, data: Measurements, sets: list[list[str]]) -> list[int]:
    """How many parameters of each set the data can determine at the start (positions, scaled rank)."""
    space, J = _calibration_jacobian(model, data)
    sizes = []
    for names in sets:
        idx = [space.index(n) for n in names]
        s = np.linalg.svd((J[:, :, idx] * space.scales[idx]).reshape(-1, len(idx)), compute_uv=False)
        sizes.append(int(np.sum(s > BASE_MARGIN * RANK_TOL * s[0])) if s.size and s[0] > 0 else 0)
    return sizes


def candidate_sets(
    model: RobotModel, data: Measurements, frames: list[str], held: Sequence[str] = ()
) -> list[list[str]]:
    """Nested parameter sets for ``auto``: frames, + joint offsets, + the rest in pivoted-QR order (never ``held``)."""
    space, J = _calibration_jacobian(model, data)
    all_idx = [i for i in select_parameters(space, "all") if space.names[i] not in held]
    names = [space.names[i] for i in all_idx]
    A = (J[:, :, all_idx] * space.scales[all_idx]).reshape(-1, len(all_idx))
    s = np.linalg.svd(A, compute_uv=False)
    rank = int(np.sum(s > 1e-8 * s[0]))
    k = len(all_idx)
    _, _, piv = scipy.linalg.qr(A * (1.0 + TIE_BREAK * (k - np.arange(k)) / k), mode="economic", pivoting=True)
    order = [names[i] for i in piv[:rank]]
    offsets = parameter_groups(model)["joint_offsets"]
    sets = [list(frames)]
    with_offsets = list(frames) + [n for n in offsets if n not in frames]
    sets.append(with_offsets)
    rest = [n for n in order if n not in with_offsets]
    step = max(1, int(np.ceil(len(rest) / 8)))
    current = list(with_offsets)
    for i in range(0, len(rest), step):
        current = current + rest[i : i + step]
        sets.append(list(current))
    return sets


def calibrate(
    model: RobotModel,
    data: Any,
    parameters: str | Sequence[str] = "auto",
    *,
    holdout: float = 0.25,
    folds: int | None = None,
    seed: int = 0,
    register_frames: bool = True,
    frame: str = "fit",
    fallback: bool = True,
    progress: Any = None,
    accept_implausible: bool = False,
    **identify_options: Any,
) -> CalibrationResult:
    """Calibrate ``model`` from ``data`` with held-out accuracy (see the module docstring).

    Before the fit the data's extent is compared with the nominal robot's
    (:func:`robotcal.validation._plausible.check_extent`); after it, the fitted robot with the
    nominal one and the residuals with the noise (:func:`robotcal.validation._plausible.check_fit`).

    Parameters
    ----------
    model : RobotModel
        The nominal robot.
    data : Measurements, DistanceData, PlaneContacts, data of a registered measurement type, or a list of them
        Measured poses in the device frame, ball-bar distances, plane contacts. Except for one
        Measurements, ``parameters`` must be named (not ``auto``), the held-out part is taken
        per block (poses, pairs, contacts) and only points are registered.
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
        ``"fit"``: the data are in a measuring device's frame, registered and fitted (``base_*``);
        ``"known"``: they are in the robot's base frame, so nothing is registered and ``base_*`` is held
        at nominal (the tool point is fitted along either way). With ``"known"``, data that are plainly
        not in the base frame (see :data:`KNOWN_FRAME_LIMIT_M`) fail ``frame["check"]`` of the result.
    fallback : bool
        When the calibrated model is significantly worse than the frames-only one on the held-out
        poses, write the frames-only model instead (with a warning); ``False`` keeps the calibrated one.
    progress : callable, optional
        Called as ``progress(done, total, what)`` as the work advances.
    accept_implausible : bool
        Return an implausible result (status ``implausible``, its findings in ``plausibility`` and the
        warnings) instead of raising, and fit data whose extent is off (a warning instead of the refusal).
    **identify_options
        Passed to :func:`robotcal.identification.identify` (method, loss, weights, ...).

    Raises
    ------
    DataError
        Bad input; data whose extent is below 1/100 or above 100 times the nominal robot's, naming
        the unit the data most likely are in.
    ImplausibleError
        The fit is implausible (a robot length moved by more than 20 % of the reach, residuals no
        device explains); its ``result`` is the :class:`CalibrationResult`, marked ``implausible``.
    """
    tell = progress or (lambda done, total, what: None)
    if not (0.0 <= holdout <= 0.9):
        raise DataError(f"holdout= must be a fraction in [0, 0.9], got {holdout}")
    points = (mtype := type_of(data)) is not None and mtype.kind == "point"  # the paper's flow: one point set
    blocks = [data] if points else [d for d, _ in _blocks_of(data)]
    extent, problems = check_extent(model, blocks, refuse=not accept_implausible)
    c = (_calibrate_points if points else calibrate_blocks)(
        model, data, parameters, holdout, folds, seed, register_frames, tell, identify_options,
        frame=frame, fallback=fallback,
    )  # fmt: skip
    return _judged(c, blocks, extent, problems, accept_implausible)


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


def _calibrate_points(
    model: RobotModel,
    data: Measurements,
    parameters: str | Sequence[str],
    holdout: float,
    folds: int | None,
    seed: int,
    register_frames: bool,
    tell: Any,
    identify_options: dict[str, Any],
    *,
    frame: str,
    fallback: bool,
) -> CalibrationResult:
    """:func:`calibrate` of point measurements (see the module docstring for the steps)."""
    split = _split(data, holdout, folds, seed)
    fit = data.subset(split.fit_idx)
    if data.n_markers > model.n_markers:  # markers the description does not know: registration places them
        model = replace(model, markers=model.markers + ((0.0, 0.0, 0.0),) * (data.n_markers - model.n_markers))
    known = _frame_rule(frame)
    register_frames = register_frames and not known
    reg = _registration(model, fit, register_frames)
    start = reg.apply(model) if register_frames else model
    opts = dict(identify_options)
    six_dof = fit.orientation is not None and opts.get("use_orientation", True) is not False
    frames, held = _frame_names(start, six_dof, known)
    cv_curve: list[dict[str, Any]] = []
    if _is_auto(parameters):
        spec: str | Sequence[str] = _auto(start, fit, frames, six_dof, seed, opts, tell, cv_curve, held)
    else:
        # registration only estimated the device frame and the tool point: they are fitted along
        spec = _with_frames(start, parameters, frames) if register_frames or known else parameters
        spec = [n for n in select_names(start, spec) if n not in held] if known else spec
    tell(len(cv_curve), len(cv_curve) + 1, "fitting the chosen parameters")
    before = identify(start, fit, frames, **{k: v for k, v in opts.items() if k != "unidentifiable"})
    result = _fit_chosen(start, fit, parameters, spec, frames, opts)
    warnings = _fit_warnings(result, data, split.fit_idx)
    if folds:
        hold, errors = _cross_validated(
            model, data, split.groups, reg, register_frames, frames, result, folds, seed, opts
        )
    else:
        hold, errors = _holdout(data, split, start, before, result, holdout, seed)
    if hold["method"] == "none":
        warnings.append(NO_HOLDOUT)
    else:
        warnings += comparison_warnings(hold, "held-out poses")
    rows = np.arange(len(data)) if folds else split.held_idx
    rule = _frame_report(start, data.subset(rows), split.groups[rows], errors[0], held, known, register_frames, seed)
    rule["check"] = _known_frame_check(start, fit, result, opts) if known else None
    warnings += _frame_warnings(rule)
    warnings = _registration_note(rule, result, start, warnings) if register_frames else warnings
    written, rejected = _model_written([hold], fallback), None
    if written["model"] == "frames-only":
        result, rejected = before, result
    warnings += written.pop("warnings")
    tell(1, 1, "done")
    asked = parameters if isinstance(parameters, str) else ",".join(parameters)
    poses = _poses(data, split, before, result)
    return CalibrationResult(
        model=start, result=result, before=before, registration=reg, parameters_asked=asked, cv_curve=cv_curve,
        holdout=Holdout.from_dict(hold), poses=Poses.from_dict(poses), warnings=warnings, heldout_errors=errors,
        registered=register_frames, seed=seed, frame=rule, written=written, rejected=rejected,
    )  # fmt: skip


# ----------------------------------------------------------------------------- the frame rule and the fallback

FRAME_MEANING = {
    "fit": "the data are in a measuring device's frame: registered in closed form and fitted (base_*)",
    "known": "the data are in the robot's base frame: nothing registered, base_* held at nominal",
}


def _frame_rule(frame: str) -> bool:
    """Whether ``frame`` is ``"known"``; a DataError names ``frame=`` for anything but the two rules."""
    if frame not in FRAME_RULES:
        raise DataError(f"frame= must be 'fit' or 'known', got {frame!r}")
    return frame == "known"


def _frame_names(start: RobotModel, six_dof: bool, known: bool) -> tuple[list[str], list[str]]:
    """The frame parameters of the frames-only fit, and those held: ``known`` holds ``base_*``."""
    frames = select_names(start, (FRAMES_6DOF if six_dof else FRAMES) + (",markers" if start.markers else ""))
    held = select_names(start, "base") if known else []
    return [n for n in frames if n not in held], held


def _frame_report(
    start: RobotModel,
    held_data: Measurements,
    groups: NDArray[np.intp],
    frames_errors: NDArray[np.float64],
    held: list[str],
    known: bool,
    registered: bool,
    seed: int,
) -> dict[str, Any]:
    """The frame rule, and the frames-only model against the nominal one (registered, with ``fit``) on the held-out rows."""
    rule: dict[str, Any] = {"rule": "known" if known else "fit", "meaning": FRAME_MEANING["known" if known else "fit"]}
    rule["held"] = held
    rule["frames_vs_nominal"] = None
    if len(held_data):
        nominal = position_errors(start, None, held_data)  # the start: the nominal model, registered with fit
        cmp = compare_errors(nominal, frames_errors, groups, seed=seed)
        rule["frames_vs_nominal"] = {"nominal": "registered" if registered else "as given", **cmp}
    return rule


def _registration_note(
    rule: dict[str, Any], result: IdentificationResult, start: RobotModel, warnings: list[str]
) -> list[str]:
    """What the registration fixed and no poses refine (``base_z`` beside ``d1``): a note in the frame rule
    (``fixed_by_registration``, and its meaning), left out of the warnings."""
    fixed = [n for n in result.unidentifiable if n in REGISTERED or n in start.setup_names]
    rule["fixed_by_registration"] = fixed
    combos = [result.stands_for(b) for b in result.names if any(f" {n}" in result.stands_for(b) for n in fixed)]
    if fixed:
        rule["meaning"] += f"; fixed by the registration, not refined: {', '.join(fixed)}" + (
            f" ({'; '.join(combos)})" if combos else ""
        )
    return without_fixed(warnings, fixed)


def _frame_warnings(rule: dict[str, Any]) -> list[str]:
    """What the frame rule calls for: frames the data fix worse than the nominal model, a failed ``known`` check."""
    out = []
    c = rule.get("frames_vs_nominal")
    if c is not None and c["verdict"] == "worse":
        b, a, d = c["before_mm"]["rms"], c["after_mm"]["rms"], c["difference_mm"]
        hint = (
            "if the measurements are in the robot's base frame, pass frame='known'"
            if rule["rule"] == "fit"
            else "measure poses that spread over the workspace"
        )
        out.append(
            f"the frames fitted alone (the frames-only model) are significantly worse than the nominal model"
            f"{' registered on the fit poses' if c['nominal'] == 'registered' else ''} on the held-out poses: "
            f"{a:.4g} mm against {b:.4g} mm RMS, difference {d['rms']:+.3g} mm, 95 % interval "
            f"{format_interval(d['ci95'], '+.3g')} mm; these poses fix the frame worse than the nominal model; {hint}"
        )
    check = rule.get("check")
    if check is not None and not check["passed"]:
        out.append(check["message"])
    return out


def _declared_sigma(opts: dict[str, Any]) -> float | None:
    """The position noise per axis that ``covariance=`` declares, m (None without it)."""
    cov = opts.get("covariance")
    if cov is None:
        return None
    c = np.asarray(cov, dtype=float)
    diag = np.diag(c)[:3] if c.ndim == 2 else c[:3]
    return float(np.sqrt(np.mean(diag))) if np.all(np.isfinite(diag)) and np.all(diag > 0) else None


def _known_frame_check(
    start: RobotModel, fit: Measurements, result: IdentificationResult, opts: dict[str, Any]
) -> dict[str, Any]:
    """``frame="known"``: are the data plainly not in the base frame? (:data:`KNOWN_FRAME_LIMIT_M`)

    The per-axis RMS of the fit's position residuals is judged against :data:`KNOWN_FRAME_NOISE_RATIO`
    times the declared noise, or :data:`KNOWN_FRAME_LIMIT_M`; above it, and when a device frame
    registered on the nominal model brings it below :data:`KNOWN_FRAME_REGISTERED` of it, the check fails.
    """
    rms = float(np.sqrt(np.mean(result.residuals[:, :3] ** 2)))
    sigma = _declared_sigma(opts)
    limit = KNOWN_FRAME_NOISE_RATIO * sigma if sigma is not None else KNOWN_FRAME_LIMIT_M
    try:
        registered = float(register(start, fit).rms / np.sqrt(3.0))  # per axis, as rms
    except DataError:
        registered = 0.0  # too few or collinear points: the residual alone decides
    passed = not (rms > limit and registered < KNOWN_FRAME_REGISTERED * rms)
    basis = f"{KNOWN_FRAME_NOISE_RATIO:g} times the declared noise" if sigma is not None else "no noise declared"
    check: dict[str, Any] = {
        "passed": bool(passed),
        "residual_rms_mm": rms * 1e3,
        "limit_mm": limit * 1e3,
        "limit_basis": basis,
        "registered_rms_mm": registered * 1e3,
        "message": None,
    }
    if not passed:
        check["message"] = (
            f"frame='known' says the measurements are in the robot's base frame, but after the fit the position "
            f"residuals are {rms * 1e3:.4g} mm RMS per axis, above {limit * 1e3:.3g} mm ({basis}), and a device "
            f"frame registered on the nominal model brings them to {registered * 1e3:.4g} mm: the data are not in "
            "the base frame; calibrate with frame='fit'"
        )
    return check


def _model_written(comparisons: list[dict[str, Any]], fallback: bool) -> dict[str, Any]:
    """Which model is written, and why: the frames-only one when the calibrated one is significantly worse on
    the held-out rows (unless ``fallback`` is False). ``warnings``: what to tell (popped by the caller)."""
    compared = [c for c in comparisons if c.get("method", "holdout") != "none" and "verdict" in c]
    worse = [c for c in compared if c["verdict"] == "worse"]
    out: dict[str, Any] = {"model": "calibrated", "fallback": bool(fallback), "warnings": []}
    if not compared:
        out["reason"] = "no rows held out: nothing to compare the calibrated model with"
    elif worse:
        d = worse[0]["difference_mm"]
        why = (
            f"the calibrated model is significantly worse than the frames-only model on the held-out rows "
            f"(RMS difference {d['rms']:+.3g} mm, 95 % interval {format_interval(d['ci95'], '+.3g')} mm)"
        )
        if fallback:
            out.update(model="frames-only", reason=f"{why}: the frames-only model was written instead")
            out["warnings"].append(f"{out['reason']}; pass fallback=False to write the calibrated model anyway")
        else:
            out["reason"] = f"{why}: written anyway (fallback=False)"
            out["warnings"].append(out["reason"])
    elif all(c["verdict"] == "better" for c in compared):
        out["reason"] = "significantly better than the frames-only model on the held-out rows"
    elif any(c["verdict"] == "not significant" for c in compared):
        out["reason"] = (
            "not significantly different from the frames-only model on the held-out rows: the calibrated model is kept"
        )
    else:
        out["reason"] = "too few held-out rows for an interval: the calibrated model is kept without a verdict"
    return out


def _holdout(
    data: Measurements,
    split: _Split,
    start: RobotModel,
    before: IdentificationResult,
    result: IdentificationResult,
    holdout: float,
    seed: int,
) -> tuple[dict[str, Any], tuple[NDArray[np.float64], NDArray[np.float64]]]:
    """Held-out position errors before and after, and their comparison (method ``none`` without any)."""
    if not len(split.held_idx):
        return {"method": "none", "count": 0, "poses": 0}, (np.zeros((0, 3)), np.zeros((0, 3)))
    held = data.subset(split.held_idx)
    errors = (position_errors(start, before, held), position_errors(start, result, held))
    hold = {
        "method": "holdout",
        "fraction": holdout,
        **compare_errors(*errors, split.groups[split.held_idx], seed=seed),
    }
    return hold, errors


def _poses(data: Measurements, split: _Split, before: IdentificationResult, result: IdentificationResult) -> dict:
    return {
        "total": len(data),
        "used": split.fit_idx.tolist(),
        "held_out": split.held_idx.tolist(),
        "outliers": split.fit_idx[result.outliers].tolist(),
        "fit": {"before_mm": error_stats(before.residuals[:, :3]), "after_mm": error_stats(result.residuals[:, :3])},
    }


def _block_poses(
    offsets: NDArray[np.intp],
    used: NDArray[np.intp],
    held: NDArray[np.intp],
    before: IdentificationResult,
    result: IdentificationResult,
) -> dict[str, Any]:
    """The ``poses`` of blocks: rows numbered across the blocks (``offsets``), fitted (``used``) and ``held``."""
    return {
        "total": int(offsets[-1]),
        "used": used.tolist(),
        "held_out": held.tolist(),
        "outliers": used[result.outliers].tolist(),
        "fit": {"before_mm": error_stats(before.residuals[:, :3]), "after_mm": error_stats(result.residuals[:, :3])},
    }


NO_HOLDOUT = (
    "no poses were held out (holdout=0): there is no accuracy figure; the fit residuals shown are "
    "those of the fitted poses themselves, an optimistic figure"
)


def _is_auto(parameters: str | Sequence[str]) -> bool:
    return isinstance(parameters, str) and parameters.strip() == "auto"


@dataclass(frozen=True)
class _Split:
    groups: NDArray[np.intp]
    fit_idx: NDArray[np.intp]
    held_idx: NDArray[np.intp]


def _split(data: Measurements, holdout: float, folds: int | None, seed: int) -> _Split:
    """The rows fitted and held out, split by pose (a pose's markers stay together), seeded."""
    groups = pose_groups(data)
    n_poses = int(groups.max()) + 1
    if folds is not None and not (2 <= folds <= n_poses):
        raise DataError(f"folds= must be between 2 and the number of poses ({n_poses}), got {folds}")
    perm = generator(seed).permutation(n_poses)  # split by pose, never a pose's markers apart
    held_poses = perm[: 0 if folds else int(round(holdout * n_poses))]
    held_mask = np.isin(groups, held_poses)
    return _Split(groups, np.flatnonzero(~held_mask), np.flatnonzero(held_mask))


def _registration(model: RobotModel, fit: Measurements, register_frames: bool) -> Registration:
    if register_frames:
        return register(model, fit)
    # no registration: its RMS is the nominal model's distance to the data, as they are
    e = position_errors(model, None, fit)
    return Registration(
        base=np.eye(4), tool_point=np.zeros(3), rms=float(np.sqrt(np.mean(np.sum(e**2, axis=1)))), iterations=0
    )


def _fit_chosen(
    start: RobotModel,
    fit: Measurements,
    parameters: str | Sequence[str],
    spec: str | Sequence[str],
    frames: list[str],
    opts: dict[str, Any],
) -> IdentificationResult:
    """The fit of the chosen set; with ``unidentifiable="error"`` only the parameters asked for must be identifiable."""
    strict = opts.get("unidentifiable") == "error"
    result = identify(start, fit, spec, **{**opts, "unidentifiable": "reduce"} if strict else opts)
    if not strict or _is_auto(parameters):
        return result
    # the frames are fitted along as nuisance parameters: only the parameters asked for must be identifiable
    space = ParameterSpace.from_model(start)
    asked = set(select_names(space, parameters))
    lost = sorted(asked & set(result.unidentifiable), key=space.index)
    combos = result.identifiability.combinations if result.identifiability else {}
    # a frame parameter that stands for one asked for (base_rz for theta1) gives way to it
    swap = {
        b
        for b, c in combos.items()
        if b in frames and b not in asked and any(h in lost and abs(v) > 0.5 for h, v in c.items())
    }
    if swap:
        spec = [n for n in _with_frames(start, spec, frames) if n not in swap]
        result = identify(start, fit, spec, **{**opts, "unidentifiable": "reduce"})
        lost = sorted(asked & set(result.unidentifiable), key=space.index)
    if lost:
        raise IdentifiabilityError(
            f"these poses cannot determine {', '.join(lost)} (with the device frame and tool point fitted "
            f"along); {result.identifiability.describe() if result.identifiability else ''}"
        )
    return result


def _fit_warnings(result: IdentificationResult, data: Measurements, fit_idx: NDArray[np.intp]) -> list[str]:
    """The fit's warnings, with outliers named by the data's rows (and the file's lines); residuals no device's
    noise explains make the result implausible (:func:`robotcal.validation._plausible.check_fit`)."""
    warnings: list[str] = []
    # identify numbers the poses it was given; here they are the data's rows (and the file's lines)
    flagged = fit_idx[result.outliers]
    lines = data.meta.get("rows") if isinstance(data.meta, dict) else None
    where = ""
    if isinstance(lines, list) and len(lines) == len(data):
        where = f" (lines {[int(lines[i]) for i in flagged[:20]]} of {data.meta.get('source', 'the file')})"
    return warnings + _outliers_named(result, fit_idx, "pose(s)", where)


def _outliers_named(result: IdentificationResult, rows: NDArray[np.intp], what: str, where: str) -> list[str]:
    """The fit's warnings, its outliers named by the data's ``rows`` (the fit's row i is the data's ``rows[i]``)."""
    flagged = rows[result.outliers]
    return [
        f"{len(flagged)} {what} flagged as outliers: rows {flagged[:20].tolist()} of the data{where}"
        if w.startswith(f"{len(flagged)} ") and " flagged as outliers: " in w
        else w
        for w in result.warnings
    ]


def _cross_validated(
    model: RobotModel,
    data: Measurements,
    groups: NDArray[np.intp],
    reg: Registration,
    register_frames: bool,
    frames: list[str],
    result: IdentificationResult,
    folds: int,
    seed: int,
    opts: dict[str, Any],
) -> tuple[dict[str, Any], tuple[NDArray[np.float64], NDArray[np.float64]]]:
    """``folds``-fold held-out errors before and after, each fold registered and fitted on the others."""
    N = len(data)
    parts = _folds(data, folds, seed)
    err_b, err_a = np.zeros((N, 3)), np.zeros((N, 3))
    for k in range(folds):
        test, train = parts[k], np.concatenate([parts[j] for j in range(folds) if j != k])
        r_k = reg.apply(model) if not register_frames else register(model, data.subset(train)).apply(model)
        b_k = identify(r_k, data.subset(train), frames)
        a_k = identify(r_k, data.subset(train), result.names, **opts)
        err_b[test] = position_errors(r_k, b_k, data.subset(test))
        err_a[test] = position_errors(r_k, a_k, data.subset(test))
    hold = {"method": f"{folds}-fold cross-validation", **compare_errors(err_b, err_a, groups, seed=seed)}
    return hold, (err_b, err_a)


# ----------------------------------------------------------------------------- other measurement types


def _blocks_of(data: Any) -> list[tuple[Any, float | None]]:
    """``data`` as (data set, weight or None) pairs: one data set, one (data, weight) pair, or a list of either."""
    pair = isinstance(data, tuple) and len(data) == 2 and isinstance(data[1], (int, float))
    items = [data] if is_data(data) or pair else list(data)
    out: list[tuple[Any, float | None]] = []
    for i, item in enumerate(items):
        d, w = item if isinstance(item, tuple) else (item, None)
        if not is_data(d):
            raise DataError(f"data=[{i}] is a {type(d).__name__}, not {kinds_text()}")
        out.append((d, w))
    return out


def _held_out(
    start: RobotModel,
    before: IdentificationResult,
    result: IdentificationResult,
    held: list[MeasurementModel],
    seed: int,
) -> list[dict[str, Any]]:
    """Per block with held-out rows: its kind and the before/after comparison of :func:`compare_errors`."""
    out = []
    for m in held:
        if len(m) == 0:
            continue
        e_b, e_a = heldout_residuals(start, before, m), heldout_residuals(start, result, m)
        kind = type_kind(m)  # what is compared (a pose block's positions: point)
        out.append({"kind": kind, **compare_errors(e_b, e_a, m.groups(), seed=seed), "_errors": (e_b, e_a)})
    return out


@dataclass(frozen=True, kw_only=True)
class _Blocks:
    """The blocks of a calibration from several data sets: their models, the fitted data and held-out
    models, the rows of each."""

    start: RobotModel
    registration: Registration
    registered: bool
    models: list[MeasurementModel]
    fit: list[tuple[Any, float | None]]
    held: list[MeasurementModel]
    fit_rows: list[NDArray[np.intp]]
    held_rows: list[NDArray[np.intp]]


def _split_blocks(model: RobotModel, data: Any, holdout: float, seed: int, register_frames: bool) -> _Blocks:
    """Each block's held-out rows (its model's ``holdout_rows``, seeded) and the device frame registered on
    the fitted points of the first block that has them."""
    items = _blocks_of(data)
    rng = generator(seed)
    models = [measurement_model(model, d) for d, _ in items]
    held_rows = [m.holdout_rows(rng, holdout) for m in models]
    fit_rows = [np.setdiff1d(np.arange(len(m)), h) for m, h in zip(models, held_rows)]
    points = [p for m, r in zip(models, fit_rows) if m.points is not None and (p := m.subset(r).points) is not None]
    registered = register_frames and bool(points)
    if registered:
        reg = register(model, points[0])
        start = reg.apply(model)
    else:
        reg, start = Registration(base=np.eye(4), tool_point=np.zeros(3), rms=0.0, iterations=0), model
    fit = [(m.subset(r).data, w) for m, r, (_, w) in zip(models, fit_rows, items)]  # identify builds their models
    held = [m.subset(h) for m, h in zip(models, held_rows) if h.size]
    return _Blocks(
        start=start, registration=reg, registered=registered, models=models, fit=fit, held=held,
        fit_rows=fit_rows, held_rows=held_rows,
    )  # fmt: skip


def calibrate_blocks(
    model: RobotModel,
    data: Any,
    parameters: str | Sequence[str],
    holdout: float,
    folds: int | None,
    seed: int,
    register_frames: bool,
    tell: Any,
    opts: dict[str, Any],
    *,
    frame: str = "fit",
    fallback: bool = True,
) -> CalibrationResult:
    """:func:`calibrate` of distance data, plane contacts, other registered types or a mixed list: a held-out
    part per block, registration of the points only, the tool point (and the frames, with points) as the
    *before* fit. ``frame="known"`` registers nothing and holds ``base_*``; ``fallback`` as for :func:`calibrate`."""
    if _is_auto(parameters):
        raise DataError(
            "parameters='auto' cross-validates point data only; name the parameters for distance and plane data, "
            "for example parameters='all' or parameters='dh,tool'"
        )
    if folds:
        raise DataError("folds= cross-validates point data only; use holdout= with distance and plane data")
    known = _frame_rule(frame)
    b = _split_blocks(model, data, holdout, seed, register_frames and not known)
    start, points = b.start, any(m.points is not None for m in b.models)
    frames = select_names(start, FRAMES if points and not known else "tool")
    held = select_names(start, "base") if known else []
    spec = _with_frames(start, parameters, frames) if b.registered else parameters
    spec = [n for n in select_names(start, spec) if n not in held] if known else spec
    scale = scale_length(start, [d for d, _ in b.fit], spec) if fixes_no_scale(b.models) else None
    if scale:  # plane contacts alone fix no scale: hold the length it depends on most
        spec = f"{spec},-{scale}" if isinstance(spec, str) else [*spec, f"-{scale}"]
    tell(0, 1, "fitting the chosen parameters")
    fit_data = [d if w is None else (d, w) for d, w in b.fit]
    before = identify(start, fit_data, frames, **{k: v for k, v in opts.items() if k != "unidentifiable"})
    result = identify(start, fit_data, spec, **opts)
    offsets = np.cumsum([0] + [len(m) for m in b.models])
    used = np.concatenate([r + o for r, o in zip(b.fit_rows, offsets)])  # the fit's stacked rows, as the data's
    warnings = _outliers_named(result, used, "row(s)", " (numbered across its blocks, in order)")
    warnings = ([scale_warning(scale)] if scale else []) + warnings
    hold, errors = _blocks_holdout(_held_out(start, before, result, b.held, seed), holdout, warnings)
    rule: dict[str, Any] = {"rule": "known" if known else "fit", "meaning": FRAME_MEANING["known" if known else "fit"]}
    rule.update(held=held, frames_vs_nominal=None, check=None)
    written, rejected = _model_written(hold.get("blocks", []), fallback), None
    if written["model"] == "frames-only":
        result, rejected = before, result
    warnings += written.pop("warnings")
    tell(1, 1, "done")
    poses = _block_poses(offsets, used, np.concatenate([r + o for r, o in zip(b.held_rows, offsets)]), before, result)
    asked = parameters if isinstance(parameters, str) else ",".join(parameters)
    return CalibrationResult(
        model=start, result=result, before=before, registration=b.registration, parameters_asked=asked,
        holdout=Holdout.from_dict(hold), poses=Poses.from_dict(poses), warnings=warnings, heldout_errors=errors,
        registered=b.registered, seed=seed, scale_length=scale, frame=rule, written=written, rejected=rejected,
    )  # fmt: skip


def _blocks_holdout(
    blocks: list[dict[str, Any]], holdout: float, warnings: list[str]
) -> tuple[dict[str, Any], tuple[NDArray[np.float64], NDArray[np.float64]]]:
    """The held-out record of several blocks (the first block's figures on top) and its errors; adds the
    comparison warnings (or that nothing was held out) to ``warnings``."""
    if not blocks:
        warnings.append(NO_HOLDOUT)
        return {"method": "none", "count": 0, "poses": 0}, (np.zeros((0, 3)), np.zeros((0, 3)))
    errors = blocks[0].pop("_errors")
    for b in blocks[1:]:
        b.pop("_errors")
    for b in blocks:
        warnings += comparison_warnings(b, f"held-out {b['kind']} rows")
    return {"method": "holdout", "fraction": holdout, **blocks[0], "blocks": blocks}, errors
