"""``parameters="auto"``: nested candidate sets, cross-validated on the fit poses, and the choice among them
(step 4 of :mod:`robotcal.workflow._calibrate`)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from robotcal.core import DataError, blas_threads, generator
from robotcal.identification import BASE_MARGIN, RANK_TOL, TIE_BREAK, identify, pose_groups
from robotcal.kinematics import compile_chain, forward_kinematics, marker_jacobian
from robotcal.measure import Measurements
from robotcal.model import RobotModel
from robotcal.params import ParameterSpace, parameter_groups, select_parameters
from robotcal.workflow._fastcv import fold_errors, linear_applies, linearise
from robotcal.workflow._result import position_errors
from robotcal.workflow._robustcv import robust_rows

CV_FOLDS = 5
MIN_REDUNDANCY = 1.5
"""``auto`` cross-validates only sets with at least this many equations per identifiable
parameter in every fold's fit."""
SIGNIFICANCE = 2.0
"""``auto`` takes a larger parameter set only when it lowers the cross-validated squared error
by more than this many standard errors of the paired, per-pose difference."""


def _calibration_jacobian(model: RobotModel, data: Measurements) -> tuple[ParameterSpace, NDArray[np.float64]]:
    """The calibration space of ``model`` and the nominal marker Jacobian over it, (N, 3, C)."""
    space = ParameterSpace.from_model(model)
    marker = data.marker if data.marker is not None else np.zeros(len(data), dtype=int)
    return space, marker_jacobian(compile_chain(model, space), data.q, marker)[1]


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
) -> tuple[NDArray[np.float64], tuple[NDArray[np.float64], float], list]:
    """Out-of-fold squared position error of every row, shape (N,), m^2: each pose predicted by
    the fit to the other folds; the rows' squared orientation errors (N,), rad^2, with the folds' mean
    (sigma_position / sigma_orientation)^2 (zeros and 0 without orientations: :func:`_rotation_sq`); and
    each fold's solution. ``starts`` warm-starts each fold's
    fit (the nested smaller set's solution on the same fold); ``on_fold(k)`` is called as fold k starts."""
    parts = _folds(data, folds, seed)
    sq, turned, factors = np.zeros(len(data)), np.zeros(len(data)), []
    solutions = []
    for k in range(folds):
        if on_fold is not None:
            on_fold(k)
        test = parts[k]
        train = np.concatenate([parts[j] for j in range(folds) if j != k])
        res = identify(model, data.subset(train), names, initial=None if starts is None else starts[k], **kw)
        e = position_errors(model, res, data.subset(test))
        sq[test] = np.sum(e**2, axis=1)
        turned[test], factor = _rotation_sq(model, res, data.subset(test))
        factors.append(factor)
        solutions.append(res.calibration_vector(model)[1])
    return sq, (turned, float(np.mean(factors))), solutions


def _rotation_sq(model: RobotModel, res: Any, data: Measurements) -> tuple[NDArray[np.float64], float]:
    """The rows' squared orientation errors (N,), rad^2, and (sigma_position / sigma_orientation)^2 of the
    fit ``res``, which converts them to the positions' noise units; zeros and 0 without orientations."""
    sig = res.noise_sigmas
    if data.orientation is None or "orientation" not in sig or not sig.get("position"):
        return np.zeros(len(data)), 0.0
    space, phi = res.calibration_vector(model)
    R = np.swapaxes(forward_kinematics(compile_chain(model, space), data.q, phi)[:, :3, :3], 1, 2) @ data.orientation
    w = np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]], axis=1) / 2
    return np.sum(w**2, axis=1), float(sig["position"] / sig["orientation"]) ** 2


def _with_rotations(
    squared: list[NDArray[np.float64]], turned: list[tuple[NDArray[np.float64], float]]
) -> list[NDArray[np.float64]]:
    """Each candidate's squared errors (N,) with its orientation errors in the positions' noise units, m^2.

    One conversion for every candidate: the largest set's (sigma_position / sigma_orientation)^2, whose
    fit leaves the least model error in the orientations' noise estimate (a set that misfits them
    inflates its own). With orientations measured, a set that leaves them misfit (the wrist's twists,
    which the positions barely see) is then worse by as much as its orientation errors exceed their
    noise: exact orientations (weighted at their floor) make any misfit decisive. Without, unchanged.
    """
    factor = turned[-1][1] if turned else 0.0
    return [sq + factor * t for sq, (t, _) in zip(squared, turned)] if factor > 0 else squared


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
    dim = 6 if six_dof else 3
    with blas_threads(len(fit) * dim * len(ParameterSpace.from_model(start))):  # small: threads cost more
        jac = _calibration_jacobian(start, fit)
        sets = candidate_sets(start, fit, frames, held, jac)
        # A fold's fit needs MIN_REDUNDANCY equations per identifiable parameter to say anything
        train_rows = len(fit) - max(len(part) for part in _folds(fit, folds_cv, seed))
        sizes = _base_sizes(start, fit, sets, jac)
        sets = [names for i, names in enumerate(sets) if i == 0 or sizes[i] * MIN_REDUNDANCY <= train_rows * dim]
        squared, turned, methods = _cross_validate(start, fit, sets, folds_cv, seed, opts, tell)
    for names, sq, method in zip(sets, squared, methods):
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
                "method": method,
            }
        )
    curve, kept, left_out = robust_rows(_with_rotations(squared, turned), groups, opts.get("loss", "linear"), dim)
    chosen, stats = _choose(curve, kept)
    for i, (row, st) in enumerate(zip(cv_curve, stats)):
        row["chosen"] = i == chosen
        row["excess_mse_mm2"] = st["diff"] * 1e6
        row["excess_se_mm2"] = st["se"] * 1e6
        row.update({"left_out_fit_rows": left_out} if left_out else {})  # robust loss: outliers out of the choice
    return list(cv_curve[chosen]["parameters"])


FAST_CV = True
"""Cross-validate by the linearised folds of :mod:`robotcal.workflow._fastcv` where they apply (else refit)."""


def _cross_validate(
    start: RobotModel,
    fit: Measurements,
    sets: list[list[str]],
    folds: int,
    seed: int,
    opts: dict[str, Any],
    tell: Any,
) -> tuple[list[NDArray[np.float64]], list[tuple[NDArray[np.float64], float]], list[str]]:
    """Each set's out-of-fold squared position errors (N,), its orientation errors with their conversion
    factor (see :func:`_cv_errors`) and how they were found: ``linearised`` at one fit of the largest set
    (:mod:`robotcal.workflow._fastcv`), or ``refit`` fold by fold where that is not exact enough.

    The sets that a fold's fit cannot take (a DataError: too many parameters for its poses) end the list.
    """
    kw = {k: v for k, v in opts.items() if k != "initial"}
    exact = [False] * len(sets)
    if FAST_CV and linear_applies(opts):
        largest = f"cross-validating {len(sets[-1])} parameters"
        tell(0, len(sets) + 1, f"{largest}: one fit on every fit pose")
        on_fold = lambda k: tell(0, len(sets) + 1, f"{largest}: fold {k + 1}/{folds}")  # noqa: E731
        try:
            lin, exact = linearise(start, fit, sets, kw)
            fast_sq, fast_turned = fold_errors(lin, _folds(fit, folds, seed), on_fold)
        except DataError:
            exact = [False] * len(sets)  # the largest set cannot be fitted on these poses: refit, and stop growing
    squared: list[NDArray[np.float64]] = []
    turned: list[tuple[NDArray[np.float64], float]] = []
    methods: list[str] = []
    starts = None
    for step, names in enumerate(sets):
        if exact[step]:
            squared.append(fast_sq[step])
            turned.append((fast_turned[step], lin.factor))
            methods.append("linearised")
            continue
        what = f"cross-validating {len(names)} parameters"
        tell(step, len(sets) + 1, what)
        fold = lambda k, s=step, w=what: tell(s, len(sets) + 1, f"{w}: fold {k + 1}/{folds}")  # noqa: E731
        try:
            sq, turn, starts = _cv_errors(start, fit, names, folds, seed, starts, fold, **kw)
        except DataError:
            break  # too many parameters for the folds' poses: stop growing
        squared.append(sq)
        turned.append(turn)
        methods.append("refit")
    return squared, turned, methods


def _base_sizes(
    model: RobotModel, data: Measurements, sets: list[list[str]], jac: tuple[ParameterSpace, NDArray] | None = None
) -> list[int]:
    """How many parameters of each set the data can determine at the start (positions, scaled rank); ``jac``:
    :func:`_calibration_jacobian`'s. The sets are nested: the singular values of each are those of the
    leading block of the largest one's QR factor."""
    space, J = jac or _calibration_jacobian(model, data)
    last = [space.index(n) for n in sets[-1]]
    R = scipy.linalg.qr((J[:, :, last] * space.scales[last]).reshape(-1, len(last)), mode="r", check_finite=False)[0]
    sizes = []
    for names in sets:
        s = np.linalg.svd(R[: len(names), : len(names)], compute_uv=False)
        sizes.append(int(np.sum(s > BASE_MARGIN * RANK_TOL * s[0])) if s.size and s[0] > 0 else 0)
    return sizes


def candidate_sets(
    model: RobotModel,
    data: Measurements,
    frames: list[str],
    held: Sequence[str] = (),
    jac: tuple[ParameterSpace, NDArray[np.float64]] | None = None,
) -> list[list[str]]:
    """Nested parameter sets for ``auto``: frames, + joint offsets, + the rest in pivoted-QR order (never ``held``);
    ``jac``: :func:`_calibration_jacobian`'s, when computed already."""
    space, J = jac or _calibration_jacobian(model, data)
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


def _is_auto(parameters: str | Sequence[str]) -> bool:
    return isinstance(parameters, str) and parameters.strip() == "auto"
