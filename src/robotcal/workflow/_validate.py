"""Validation of a result bundle on other data: the calibrated and frames-only models, block by block.

What ``robotcal validate`` computes, for a Python user: :func:`validate` takes a
:class:`~robotcal.workflow.Bundle` (``read_bundle(folder)``) and measurements read from another
file, and compares the bundle's calibrated model with its frames-only one on each block of the
data, with the same intervals and verdicts as the held-out part of :func:`~robotcal.calibrate`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from robotcal.core import DataError
from robotcal.identification import measurement_model, measurement_type, register, type_kind
from robotcal.kinematics import forward_kinematics
from robotcal.measure import Measurements
from robotcal.model import RobotModel
from robotcal.validation import (
    RESOLUTION_M,
    compare_errors,
    comparison_warnings,
    outlier_comparison,
    outlier_warning,
)
from robotcal.workflow._bundle import Bundle
from robotcal.workflow._frame import FRAME_RULES
from robotcal.workflow._streamed import BEFORE_NOMINAL, StreamedResult


def _rows_word(kind: str) -> str:
    """What the rows of a kind of block are, for messages (the registry's ``row``)."""
    mtype = measurement_type(kind)
    return mtype.row if mtype is not None else "rows"


def _seen(quantity: str) -> str:
    """A measured quantity that sees no external frame, named for messages (``ball-bar distances``)."""
    mtype = measurement_type(quantity.split("#")[0])
    return f"{mtype.label}s" if mtype is not None else quantity


def validate(bundle: Bundle | StreamedResult, data: Any, frame: str | None = None) -> dict[str, Any]:
    """Compare a result's calibrated and frames-only models on other measurements.

    Parameters
    ----------
    bundle : Bundle or StreamedResult
        A result folder, :func:`~robotcal.workflow.read_result` (or ``read_bundle``). A streamed
        result (``identify --chunk-poses``) has no frames-only model: its before model is the
        nominal robot, and its frame rule ``"known"`` (the data were in the base frame).
    data : Measurements, DistanceData, PlaneContacts or a list of them
        The validation data (``read_measurements(path, bundle.calibrated)``).
    frame : {'fit', 'known'}, optional
        The frame of the validation points. ``"known"``: the robot's base frame, the frame of a
        result of ``frame="known"`` (or of one that saw no frame: distances, plane contacts), whose
        models are evaluated as written; a result whose device frame was fitted cannot be put back in
        the base frame (the fit mixed it with the first joint's parameters), and is refused.
        ``"fit"``: a device frame. The one a ``frame="fit"`` result fitted (its models as written);
        for a result that fitted none, a device frame is registered on the points for each model (6
        parameters, :func:`register`), with a warning. Default: the result's rule (``result.json``
        ``frame``; ``"fit"`` for results written before it was recorded).

    Returns
    -------
    dict
        ``blocks``: one comparison per block (``kind`` and the figures of
        :func:`~robotcal.validation.compare_errors`, in mm); ``worse_than_before``: True when
        the calibrated model is above the frames-only one by more than rounding in a block;
        ``frame``: the rule used (``rule``, ``result_rule``, ``meaning``); ``warnings``: what the
        comparisons call for; for a streamed result, ``before_model``: what the before model is.
    """
    streamed = isinstance(bundle, StreamedResult)
    quantities = list(bundle.quantities if isinstance(bundle, StreamedResult) else bundle.summary.quantities)
    rule = validation_frame(bundle, frame)
    framed = "position" in quantities and rule["result_rule"] == "fit"  # the models hold a fitted device frame
    if rule["rule"] == "known" and framed:
        raise DataError(
            "frame='known' says the validation data are in the robot's base frame, but this result fitted a "
            "device frame together with the robot (base_z with d1, base_rz with theta1): its models cannot be "
            "put back in the base frame; validate with frame='fit' on data in the calibration's device frame, "
            "or calibrate with frame='known'"
        )
    before, calibrated = bundle.before, bundle.calibrated
    register_frame = rule["rule"] == "fit" and not framed
    blocks = validation_blocks(before, calibrated, data, register_frame=register_frame)
    warnings: list[str] = []
    for b, block in zip(blocks, _blocks(data)):
        what = f"validation {_rows_word(b['kind'])}" if len(blocks) > 1 or b["kind"] != "point" else "validation poses"
        warnings += comparison_warnings(b, what, "; are they from the same robot, tool and device set-up?")
        warnings += outlier_warning(b, what, f"validation {_rows_word(b['kind'])}", _lines(block, b))
    if register_frame:
        warnings += frame_warning(quantities, blocks) or _registered_warning(blocks)
        points = [p for b in _blocks(data) if (p := measurement_model(before, b).points) is not None]
        warnings += [w for p in points for w in spread_warning(calibrated, p)]
    worse = any(b["difference_mm"]["rms"] * 1e-3 > RESOLUTION_M for b in blocks)
    out = {"blocks": blocks, "worse_than_before": bool(worse), "frame": rule, "warnings": warnings}
    return out | ({"before_model": BEFORE_NOMINAL} if streamed else {})


VALIDATION_FRAMES = {
    "fit": "the validation data are in a device frame: the one the calibration fitted, or one registered on them",
    "known": "the validation data are in the robot's base frame: the models are evaluated as written",
}


def validation_frame(bundle: Bundle | StreamedResult, frame: str | None) -> dict[str, Any]:
    """The frame rule of a validation: ``frame`` (default: the result's), checked, with its meaning."""
    if isinstance(bundle, StreamedResult):
        result_rule = "known"  # a streamed fit takes the data to be in the robot's base frame
    else:
        result_rule = bundle.summary.frame.rule if bundle.summary.frame is not None else "fit"
    rule = result_rule if frame is None else frame
    if rule not in FRAME_RULES:
        raise DataError(f"frame= must be 'fit' or 'known', got {rule!r}")
    return {"rule": rule, "result_rule": result_rule, "meaning": VALIDATION_FRAMES[rule]}


def validation_blocks(
    before: RobotModel, calibrated: RobotModel, data: Any, *, register_frame: bool = False
) -> list[dict[str, Any]]:
    """The before/after comparison of each block of a validation data set.

    Points: the tool positions; distances: the measured minus modelled distance; plane contacts:
    the distance of each contact's modelled tool point from the plane fitted to that plane's
    contacts (their flatness: the planes' poses need not be those of the calibration).
    ``register_frame``: the models know no device frame (a calibration from distances or plane
    contacts), so each is first registered on the points (:func:`register`, the frame only:
    6 parameters fitted on the validation data, as the planes are).
    """
    out = []
    for block in _blocks(data):
        m = measurement_model(before, block)
        points = m.points
        seen = [before, calibrated]
        if register_frame and points is not None:
            seen = [register(r, points, tool_point=False).apply(r) for r in seen]
        errors = (m.check(seen[0]), m.check(seen[1]))
        c = {"kind": type_kind(m), **compare_errors(*errors, m.groups(), seed=0)}
        outliers = outlier_comparison(*errors, m.groups(), seed=0)  # beside the figures of every row
        out.append(c | ({"outliers": outliers} if outliers is not None else {}))
    return out


def frame_warning(quantities: list[str], blocks: list[dict[str, Any]]) -> list[str]:
    """Points validating a calibration that saw no external frame (distances, plane contacts): say how they were."""
    if "position" in quantities or not any(b["kind"] == "point" for b in blocks):
        return []
    return [
        f"the calibration fitted {' and '.join(_seen(q) for q in quantities)} only, which see no external "
        "frame: the device frame was registered on these points, for the models before and after alike (6 "
        "parameters fitted to them), so their errors are slightly optimistic; calibrate with points too for a "
        "frame found on other data"
    ]


def _registered_warning(blocks: list[dict[str, Any]]) -> list[str]:
    """Points in a device frame validating a result of ``frame="known"``: say that a frame was registered on them."""
    if not any(b["kind"] == "point" for b in blocks):
        return []
    return [
        "frame='fit' on a result calibrated in the robot's base frame (frame='known'): a device frame was "
        "registered on these points, for the models before and after alike (6 parameters fitted to them), so "
        "their errors are slightly optimistic"
    ]


MIN_REGISTERED = 10
"""Fewer validation poses than this, with a device frame registered on them, get a warning."""
SPREAD_RATIO = 0.1
"""Points registered on span less than this fraction of the arm's workspace: the frame absorbs the errors."""


def spread_warning(model: RobotModel, points: Measurements) -> list[str]:
    """Points a device frame is registered on that cluster in a small part of the workspace: say what that means.

    The spread is the RMS distance of the points from their centre; the workspace's is that of
    the tool points of 256 configurations drawn (seed 0) within the model's joint ranges.
    """
    n = len(np.unique(points.q, axis=0))
    if n < MIN_REGISTERED:
        return [
            f"only {n} validation poses for a device frame of 6 parameters: {3 * n - 6} of their {3 * n} equations "
            f"are left to judge the calibration, so these figures are far too optimistic; measure {MIN_REGISTERED} "
            "or more, across the workspace"
        ]
    lim = model.sampling_limits
    q = np.random.default_rng(0).uniform(lim[:, 0], lim[:, 1], (256, model.n_joints))
    reach = forward_kinematics(model, q)[:, :3, 3]
    size = lambda p: float(np.sqrt(np.mean(np.sum((p - p.mean(axis=0)) ** 2, axis=1))))  # noqa: E731
    spread, workspace = size(points.position), size(reach)
    if spread >= SPREAD_RATIO * workspace:
        return []
    return [
        f"the {len(points)} validation points spread only {spread * 1e3:.3g} mm about their centre, against "
        f"{workspace * 1e3:.3g} mm for the arm's workspace: a device frame registered on so small a cluster "
        "absorbs most of any calibration error, so these figures say little; measure points across the workspace"
    ]


def _lines(block: Any, c: dict[str, Any]) -> str:
    """The file lines of a comparison's outlier rows, for a warning (empty when the block does not know them)."""
    lines = block.meta.get("rows") if isinstance(getattr(block, "meta", None), dict) else None
    if not c.get("outliers") or not isinstance(lines, list) or len(lines) <= max(c["outliers"]["rows"]):
        return ""
    return f" (lines {[int(lines[i]) for i in c['outliers']['rows'][:20]]} of {block.meta.get('source', 'the file')})"


def _blocks(data: Any) -> list[Any]:
    return data if isinstance(data, list) else [data]
