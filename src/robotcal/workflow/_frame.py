"""The frame rule (``frame="fit"`` or ``"known"``), the frames fitted along, and the fallback to the
frames-only model (step 7 of :mod:`robotcal.workflow._calibrate`)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robotcal.core import DataError
from robotcal.identification import IdentificationResult, register, without_fixed
from robotcal.measure import Measurements
from robotcal.model import RobotModel
from robotcal.params import ParameterSpace, select_names, select_parameters
from robotcal.validation import compare_errors, format_interval
from robotcal.workflow._result import position_errors

FRAMES = "base,tool"
REGISTERED = ("tool_x", "tool_y", "tool_z")
"""The tool parameters the closed-form registration sets (the tool point), besides the device frame."""
FRAMES_6DOF = "base,tool_frame"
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


def _with_frames(model: RobotModel, parameters: str | Sequence[str], frames: list[str]) -> list[str]:
    """The selection plus the frames, in the calibration space's order."""
    space = ParameterSpace.from_model(model)
    chosen = set(select_parameters(space, parameters)) | {space.index(n) for n in frames}
    return [space.names[i] for i in sorted(chosen)]


def _named_spec(
    start: RobotModel, parameters: str | Sequence[str], frames: list[str], held: list[str], *, along: bool, known: bool
) -> str | Sequence[str]:
    """The parameters asked for by name, with the ``frames`` fitted ``along`` (the registration only estimated
    the device frame and the tool point), and without the ``held`` ones when the frame is ``known``."""
    spec = _with_frames(start, parameters, frames) if along else parameters
    return [n for n in select_names(start, spec) if n not in held] if known else spec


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


def _fallback(
    comparisons: list[dict[str, Any]],
    fallback: bool,
    before: IdentificationResult,
    result: IdentificationResult,
    warnings: list[str],
) -> tuple[dict[str, Any], IdentificationResult, IdentificationResult | None]:
    """The model written (:func:`_model_written` of the held-out ``comparisons``), the fit that is the result
    (``before``, the frames-only one, when the fallback wrote it) and the one set aside (None when none was);
    what to tell is added to ``warnings``."""
    written, rejected = _model_written(comparisons, fallback), None
    if written["model"] == "frames-only":
        result, rejected = before, result
    warnings += written.pop("warnings")
    return written, result, rejected
