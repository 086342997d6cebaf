"""Coverage of the held-out 95 % intervals (issue 14, point 6), before and after the change of method.

Each trial draws its own as-built ur5e (``as_built_values``, 1 mm and 1 mrad errors),
calibrates it (``calibrate(..., "all", holdout=0)``) on 30 random poses with 0.1 mm of noise,
and measures 30 independent validation poses with the same noise; the first 8 and 15 of them
are the smaller validation sets. The truth is the expected RMS over such poses, noise included
(20 000 noise-free poses, plus 3 sigma^2); the fit never sees it. For each size the study
prints how often the intervals of the RMS before (frames-only model), the RMS after
(calibrated) and their difference cover the truth, for ``compare_errors`` and for the paired
percentile bootstrap it replaced, with the mean widths. The same seeds as
``tests/test_intervals.py``: ``--trials 400`` gives the figures its slow test asserts.

Usage: ``python bench/interval_study.py [--trials 400] [--sizes 8 15 30]``.
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

from robotcal import Measurements, forward_kinematics, load_builtin
from robotcal.design._poses import candidate_poses
from robotcal.simulation import as_built_values
from robotcal.validation._compare import compare_errors
from robotcal.workflow._calibrate import calibrate, position_errors

SIGMA = 1e-4


def _measure(truth, q, sigma: float = 0.0, seed: int = 0) -> Measurements:
    m = Measurements(q, forward_kinematics(truth, q)[:, :3, 3])
    return m.with_noise(sigma, seed=seed) if sigma else m


def trial(model, t: int, n_val: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Errors before and after (n_val, 3) on the validation poses and the true RMS before, after, difference, m."""
    truth = model.with_parameters(as_built_values(model, np.random.default_rng(1000 + t), 1e-3, 1e-3))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        data = _measure(truth, candidate_poses(model, 30, seed=2000 + t), SIGMA, 3000 + t)
        c = calibrate(model, data, "all", holdout=0, seed=t)
    pop = _measure(truth, candidate_poses(model, 20_000, seed=6000 + t))
    rms = [
        np.sqrt(np.mean(np.sum(position_errors(c.model, f, pop) ** 2, axis=1)) + 3 * SIGMA**2)
        for f in (c.before, c.result)
    ]
    val = _measure(truth, candidate_poses(model, n_val, seed=4000 + t), SIGMA, 5000 + t)
    errors = [position_errors(c.model, f, val) for f in (c.before, c.result)]
    return errors[0], errors[1], np.array([rms[0], rms[1], rms[1] - rms[0]])


def percentile_bootstrap(before, after, seed: int, resamples: int = 2000) -> list[list[float]]:
    """The former intervals (m): percentiles of the RMS before, after and difference over resampled poses."""
    idx = np.random.default_rng(seed).integers(0, len(before), size=(resamples, len(before)))
    b, a = (np.sqrt(np.mean(np.sum(e**2, axis=1)[idx], axis=1)) for e in (before, after))
    return [np.percentile(x, [2.5, 97.5]).tolist() for x in (b, a, a - b)]


def ours(before, after, seed: int) -> list[list[float]]:
    c = compare_errors(before, after, seed=seed)
    cis = (c["before_mm"]["rms_ci95"], c["after_mm"]["rms_ci95"], c["difference_mm"]["ci95"])
    return [[x * 1e-3 for x in ci] for ci in cis]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--trials", type=int, default=400)
    ap.add_argument("--sizes", type=int, nargs="+", default=[8, 15, 30])
    args = ap.parse_args()
    model, sizes = load_builtin("ur5e"), sorted(args.sizes)
    methods = {"percentile bootstrap (before)": percentile_bootstrap, "compare_errors (now)": ours}
    hits = np.zeros((len(methods), len(sizes), 3))
    width = np.zeros_like(hits)
    start = time.perf_counter()
    for t in range(args.trials):
        before, after, truth = trial(model, t, sizes[-1])
        for i, f in enumerate(methods.values()):
            for k, n in enumerate(sizes):
                cis = np.array(f(before[:n], after[:n], t))
                hits[i, k] += (cis[:, 0] <= truth) & (truth <= cis[:, 1])
                width[i, k] += cis[:, 1] - cis[:, 0]
    print(
        f"95 % intervals, ur5e, {args.trials} trials ({time.perf_counter() - start:.0f} s): coverage %, mean width mm"
    )
    print(f"{'':32s}{'poses':>6s}  {'RMS before':>16s}  {'RMS after':>16s}  {'difference':>16s}")
    for i, name in enumerate(methods):
        for k, n in enumerate(sizes):
            cells = [
                f"{100 * h / args.trials:5.1f} ({1e3 * w / args.trials:.3g})" for h, w in zip(hits[i, k], width[i, k])
            ]
            print(f"{name:32s}{n:6d}  " + "  ".join(f"{c:>16s}" for c in cells))


if __name__ == "__main__":
    main()
