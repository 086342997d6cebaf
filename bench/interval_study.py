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

Usage: ``python bench/interval_study.py [--trials 400] [--sizes 8 15 30] [--all]``; ``--all`` adds the
BCa bootstrap and a t interval on the mean squared error, the alternatives measured.
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

from robotcal import Measurements, forward_kinematics, load_builtin
from robotcal.design import candidate_poses
from robotcal.simulation import as_built_values
from robotcal.validation import compare_errors
from robotcal.workflow import calibrate, position_errors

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


def _sums(before, after) -> tuple[np.ndarray, np.ndarray]:
    return np.sum(before**2, axis=1), np.sum(after**2, axis=1)


def bca(before, after, seed: int, resamples: int = 2000) -> list[list[float]]:
    """Bias-corrected and accelerated bootstrap (jackknife acceleration) of the RMS before, after, difference."""
    from scipy.stats import norm

    sb, sa = _sums(before, after)
    P = len(sb)
    idx = np.random.default_rng(seed).integers(0, P, size=(resamples, P))
    b, a = np.sqrt(sb[idx].mean(axis=1)), np.sqrt(sa[idx].mean(axis=1))
    jb, ja = np.sqrt((sb.sum() - sb) / (P - 1)), np.sqrt((sa.sum() - sa) / (P - 1))
    rb, ra = np.sqrt(sb.mean()), np.sqrt(sa.mean())
    out = []
    for th, th0, jk in ((b, rb, jb), (a, ra, ja), (a - b, ra - rb, ja - jb)):
        z0 = norm.ppf(np.clip(np.mean(th < th0), 1 / resamples, 1 - 1 / resamples))
        d = jk.mean() - jk
        acc = np.sum(d**3) / (6 * np.sum(d**2) ** 1.5) if np.any(d) else 0.0
        z = norm.ppf([0.025, 0.975])
        out.append(np.percentile(th, 100 * norm.cdf(z0 + (z0 + z) / (1 - acc * (z0 + z)))).tolist())
    return out


def t_on_mse(before, after, seed: int) -> list[list[float]]:
    """Student t on each mean squared error (ends square-rooted), delta-method t on the RMS difference."""
    from scipy.stats import t

    sb, sa = _sums(before, after)
    P, q = len(sb), t.ppf(0.975, len(sb) - 1)
    mb, ma = sb.mean(), sa.mean()
    se = lambda u: np.sqrt(np.sum(u**2) / (P * (P - 1)))  # noqa: E731
    d, se_d = np.sqrt(ma) - np.sqrt(mb), se((sa - ma) / (2 * np.sqrt(ma)) - (sb - mb) / (2 * np.sqrt(mb)))
    return [
        np.sqrt(np.maximum([m - q * se(x - m), m + q * se(x - m)], 0)).tolist() for m, x in ((mb, sb), (ma, sa))
    ] + [[d - q * se_d, d + q * se_d]]


def ours(before, after, seed: int) -> list[list[float]]:
    c = compare_errors(before, after, seed=seed)
    cis = (c["before_mm"]["rms_ci95"], c["after_mm"]["rms_ci95"], c["difference_mm"]["ci95"])
    return [[x * 1e-3 for x in ci] for ci in cis]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--trials", type=int, default=400)
    ap.add_argument("--sizes", type=int, nargs="+", default=[8, 15, 30])
    ap.add_argument("--all", action="store_true", help="also the BCa bootstrap and a t interval on the MSE")
    args = ap.parse_args()
    model, sizes = load_builtin("ur5e"), sorted(args.sizes)
    methods = {"percentile bootstrap (before)": percentile_bootstrap, "compare_errors (now)": ours}
    if args.all:
        methods |= {"BCa bootstrap": bca, "t on the mean squared error": t_on_mse}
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
