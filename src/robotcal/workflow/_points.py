"""The points flow of :func:`~robotcal.workflow._calibrate.calibrate`: one point set, with a held-out part or
cross-validation, registered and fitted (the steps of :mod:`robotcal.workflow._calibrate`)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robotcal.core import DataError, IdentifiabilityError, generator
from robotcal.identification import IdentificationResult, Registration, identify, pose_groups, register
from robotcal.measure import Measurements
from robotcal.model import RobotModel
from robotcal.params import ParameterSpace, select_names
from robotcal.validation import (
    compare_errors,
    comparison_warnings,
    error_stats,
    outlier_comparison,
    outlier_warning,
)
from robotcal.workflow._auto import _auto, _folds, _is_auto
from robotcal.workflow._frame import (
    _fallback,
    _frame_names,
    _frame_report,
    _frame_rule,
    _frame_warnings,
    _known_frame_check,
    _named_spec,
    _registration_note,
    _with_frames,
)
from robotcal.workflow._records import Holdout, Poses
from robotcal.workflow._result import CalibrationResult, position_errors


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
    spec = (
        _auto(start, fit, frames, six_dof, seed, opts, tell, cv_curve, held)
        if _is_auto(parameters)
        else _named_spec(start, parameters, frames, held, along=register_frames or known, known=known)
    )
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
    rows = np.arange(len(data)) if folds else split.held_idx
    warnings += _held_out_outliers(hold, errors, rows, split.groups[rows], result, data, seed)
    warnings += [NO_HOLDOUT] if hold["method"] == "none" else comparison_warnings(hold, "held-out poses")
    rule = _frame_report(start, data.subset(rows), split.groups[rows], errors[0], held, known, register_frames, seed)
    rule["check"] = _known_frame_check(start, fit, result, opts) if known else None
    warnings += _frame_warnings(rule)
    warnings = _registration_note(rule, result, start, warnings) if register_frames else warnings
    written, result, rejected = _fallback([hold], fallback, before, result, warnings)
    tell(1, 1, "done")
    asked = parameters if isinstance(parameters, str) else ",".join(parameters)
    poses = _poses(data, split, before, result)
    return CalibrationResult(
        model=start, result=result, before=before, registration=reg, parameters_asked=asked, cv_curve=cv_curve,
        holdout=Holdout.from_dict(hold), poses=Poses.from_dict(poses), warnings=warnings, heldout_errors=errors,
        registered=register_frames, seed=seed, frame=rule, written=written, rejected=rejected,
    )  # fmt: skip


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


NO_HOLDOUT = (
    "no poses were held out (holdout=0): there is no accuracy figure; the fit residuals shown are "
    "those of the fitted poses themselves, an optimistic figure"
)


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


def _held_out_outliers(
    hold: dict[str, Any],
    errors: tuple[NDArray[np.float64], NDArray[np.float64]],
    rows: NDArray[np.intp],
    groups: NDArray[np.intp],
    result: IdentificationResult,
    data: Measurements,
    seed: int,
) -> list[str]:
    """Name the held-out rows (``rows`` of the data) whose error after calibration no noise of the fit explains
    (:func:`robotcal.validation.outlier_comparison`, the rule that flags the fit's own outliers), and put the
    comparison without them in ``hold["outliers"]``; the figures and the verdict stay those of every row."""
    if hold["method"] == "none":
        return []
    o = outlier_comparison(*errors, groups, fit_residuals=result.residuals[:, :3], rows=rows, seed=seed)
    if o is None:
        return []
    hold["outliers"] = o
    lines = data.meta.get("rows") if isinstance(data.meta, dict) else None
    where = ""
    if isinstance(lines, list) and len(lines) == len(data):
        where = f" (lines {[int(lines[i]) for i in o['rows'][:20]]} of {data.meta.get('source', 'the file')})"
    return outlier_warning(hold, "held-out poses", "held-out row(s)", where)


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
