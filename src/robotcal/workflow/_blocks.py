"""The flow of :func:`~robotcal.workflow._calibrate.calibrate` for distance data, plane contacts, other registered
measurement types and mixed lists: a held-out part per block, the points registered."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robotcal.core import DataError, generator
from robotcal.identification import (
    IdentificationResult,
    MeasurementModel,
    Registration,
    fixes_no_scale,
    identify,
    is_data,
    kinds_text,
    measurement_model,
    register,
    scale_length,
    scale_warning,
    type_kind,
)
from robotcal.model import RobotModel
from robotcal.params import select_names
from robotcal.validation import compare_errors, comparison_warnings, error_stats, heldout_residuals
from robotcal.workflow._auto import _is_auto
from robotcal.workflow._frame import FRAME_MEANING, FRAMES, _fallback, _frame_rule, _named_spec
from robotcal.workflow._points import NO_HOLDOUT, _outliers_named
from robotcal.workflow._records import Holdout, Poses
from robotcal.workflow._result import CalibrationResult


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
    spec = _named_spec(start, parameters, frames, held, along=b.registered, known=known)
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
    written, result, rejected = _fallback(hold.get("blocks", []), fallback, before, result, warnings)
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
