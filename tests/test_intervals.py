"""Held-out intervals that cover (issue 14, point 6), and figures without an interval below 5 poses.

The set-up of every coverage test: a ur5e as built (``as_built_values``, 1 mm and 1 mrad
errors), calibrated with ``calibrate(..., "all", holdout=0)`` on 30 random poses of its own
with 0.1 mm noise; validation poses drawn independently, with the same noise. The truth the
intervals must cover is the expected RMS over such poses (noise included), from 20 000 noise-free
poses plus ``3 sigma^2``; it only makes the data and judges the intervals, the fit never sees it.
"""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from conftest import measure
from robotcal import load_builtin
from robotcal.apps.cli import main
from robotcal.design import candidate_poses
from robotcal.io import write_native
from robotcal.report import write_report
from robotcal.simulation import as_built_values
from robotcal.validation import compare_errors, comparison_warnings
from robotcal.workflow import calibrate, position_errors

SIGMA = 1e-4
"""Measurement noise of the calibration and the validation poses, m."""
FIT_POSES = 30
POPULATION = 20_000
"""Noise-free poses whose mean squared error, plus 3 sigma^2, is the true one."""


@pytest.fixture(scope="module")
def ur5e():
    return load_builtin("ur5e")


def _calibrated(model, t: int):
    """Trial ``t``: the as-built robot, its calibration on noisy poses of its own, and the true RMS
    before (frames-only model) and after (calibrated), m."""
    truth = model.with_parameters(as_built_values(model, np.random.default_rng(1000 + t), 1e-3, 1e-3))
    data = measure(truth, candidate_poses(model, FIT_POSES, seed=2000 + t), SIGMA, 3000 + t)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        c = calibrate(model, data, "all", holdout=0, seed=t)
    pop = measure(truth, candidate_poses(model, POPULATION, seed=6000 + t))
    true_rms = [
        np.sqrt(np.mean(np.sum(position_errors(c.model, fit, pop) ** 2, axis=1)) + 3 * SIGMA**2)
        for fit in (c.before, c.result)
    ]
    return truth, c, np.array([*true_rms, true_rms[1] - true_rms[0]])


def _validation_errors(model, truth, c, n: int, seed: int):
    """Before and after errors (n, 3), m, on ``n`` independent validation poses (seed ``seed``) with
    noise (seed ``seed + 1000``)."""
    val = measure(truth, candidate_poses(model, n, seed=seed), SIGMA, seed + 1000)
    return position_errors(c.model, c.before, val), position_errors(c.model, c.result, val)


def _coverage_at_8_poses(model, calibrations: int = 4, sets: int = 100) -> tuple[np.ndarray, np.ndarray]:
    """Coverage of the RMS before, after and difference by compare_errors and by the percentile
    bootstrap: ``sets`` validation sets of 8 poses for each of ``calibrations`` calibrations."""
    ours = naive = np.zeros(3)
    for t in range(calibrations):
        truth, c, true_rms = _calibrated(model, t)
        before, after = _validation_errors(model, truth, c, 8 * sets, 10_000 * (t + 1))  # i.i.d.: cut in sets
        for v in range(sets):
            b, a = before[8 * v : 8 * v + 8], after[8 * v : 8 * v + 8]
            ours = ours + _hits(compare_errors(b, a, seed=v), 1e3 * true_rms)
            naive = naive + _hits(_percentile_bootstrap(b, a, v), 1e3 * true_rms)
    return ours / (calibrations * sets), naive / (calibrations * sets)


def _hits(c: dict, truth_mm: np.ndarray) -> np.ndarray:
    """Which of the RMS before, after and their difference the intervals of ``c`` cover."""
    cis = (c["before_mm"]["rms_ci95"], c["after_mm"]["rms_ci95"], c["difference_mm"]["ci95"])
    return np.array([lo <= x <= hi for (lo, hi), x in zip(cis, truth_mm)])


def _percentile_bootstrap(before, after, seed: int, resamples: int = 2000) -> dict:
    """The naive interval these replaced (paired percentile bootstrap), in the shape of compare_errors."""
    idx = np.random.default_rng(seed).integers(0, len(before), size=(resamples, len(before)))
    rms = [np.sqrt(np.mean(np.sum(e**2, axis=1)[idx], axis=1)) * 1e3 for e in (before, after)]
    b, a, d = (np.percentile(x, [2.5, 97.5]).tolist() for x in (rms[0], rms[1], rms[1] - rms[0]))
    return {"before_mm": {"rms_ci95": b}, "after_mm": {"rms_ci95": a}, "difference_mm": {"ci95": d}}


@pytest.mark.slow
def test_at_8_poses_the_intervals_cover_where_a_percentile_bootstrap_does_not(ur5e):
    """4 calibrations, 100 validation sets of 8 poses each: a fast check that catches a broken interval."""
    ours, naive = _coverage_at_8_poses(ur5e)
    assert np.all((0.915 <= ours) & (ours <= 0.985)), ours
    assert np.all(naive <= 0.905) and np.all(ours - naive >= 0.04), (naive, ours)


@pytest.mark.study
def test_held_out_intervals_cover_95_percent_at_8_15_and_30_poses(ur5e):
    """400 trials, each its own as-built robot, calibration and 30 validation poses (of which the
    first 8 and 15 are the smaller sets): every interval covers its truth in 93-97 % of them."""
    trials, sizes = 400, (8, 15, 30)
    hits = np.zeros((len(sizes), 3))
    for t in range(trials):
        truth, c, true_rms = _calibrated(ur5e, t)
        before, after = _validation_errors(ur5e, truth, c, max(sizes), 4000 + t)
        for k, n in enumerate(sizes):
            hits[k] += _hits(compare_errors(before[:n], after[:n], seed=t), 1e3 * true_rms)
    coverage = hits / trials
    print("coverage (rows 8, 15, 30 poses; columns RMS before, after, difference):\n", coverage)
    assert np.all((0.93 <= coverage) & (coverage <= 0.97)), coverage


def test_poses_of_several_markers_count_once():
    """Two identical rows per pose (grouped) give the intervals of one row per pose; ungrouped they are narrower."""
    rng = np.random.default_rng(5)
    b, a = rng.normal(0, 1e-3, (12, 3)), rng.normal(0, 2e-4, (12, 3))
    one = compare_errors(b, a, seed=3)
    two = compare_errors(np.repeat(b, 2, axis=0), np.repeat(a, 2, axis=0), np.repeat(np.arange(12), 2), seed=3)
    for key in ("before_mm", "after_mm"):
        assert two[key]["rms_ci95"] == pytest.approx(one[key]["rms_ci95"], rel=1e-12)
    assert two["difference_mm"]["ci95"] == pytest.approx(one["difference_mm"]["ci95"], rel=1e-12)
    loose = compare_errors(np.repeat(b, 2, axis=0), np.repeat(a, 2, axis=0), seed=3)
    assert np.diff(loose["before_mm"]["rms_ci95"]) < 0.8 * np.diff(one["before_mm"]["rms_ci95"])


def test_the_intervals_are_seeded_and_hold_their_figure():
    rng = np.random.default_rng(8)
    b, a = rng.normal(0, 1e-3, (9, 3)), rng.normal(0, 3e-4, (9, 3))
    c = compare_errors(b, a, seed=4)
    assert (
        c == compare_errors(b, a, seed=4)
        and c["difference_mm"]["ci95"] != compare_errors(b, a, seed=5)["difference_mm"]["ci95"]
    )
    for key in ("before_mm", "after_mm"):
        lo, hi = c[key]["rms_ci95"]
        assert 0 < lo < c[key]["rms"] < hi
    lo, hi = c["difference_mm"]["ci95"]
    assert lo < c["difference_mm"]["rms"] < hi < 0 and c["verdict"] == "better"
    assert "log mean squared error" in c["difference_mm"]["method"] and "studentized" in c["difference_mm"]["method"]
    # exact models: an RMS of zero has the interval [0, 0], never NaN
    z = compare_errors(np.zeros((6, 3)), np.zeros((6, 3)))
    assert z["before_mm"]["rms_ci95"] == [0.0, 0.0] and z["difference_mm"]["ci95"] == [0.0, 0.0]
    assert z["verdict"] == "not significant"


def test_fewer_than_5_poses_get_their_figures_without_an_interval_and_a_warning():
    rng = np.random.default_rng(1)
    c = compare_errors(rng.normal(0, 1e-3, (4, 3)), rng.normal(0, 1e-4, (4, 3)))
    assert c["poses"] == 4 and c["verdict"] == "too few poses"
    assert c["before_mm"]["rms_ci95"] is None and c["after_mm"]["rms_ci95"] is None
    assert c["difference_mm"]["ci95"] is None and c["difference_mm"]["method"] is None
    assert c["before_mm"]["rms"] > 0 and c["difference_mm"]["rms"] < 0
    (w,) = comparison_warnings(c, "validation poses")
    assert w.startswith("too few validation poses (4, fewer than 5) for a confidence interval")
    # 5 poses are enough; 8 rows of 4 poses are not
    assert compare_errors(rng.normal(0, 1e-3, (5, 3)), np.zeros((5, 3)))["before_mm"]["rms_ci95"] is not None
    c8 = compare_errors(rng.normal(0, 1e-3, (8, 3)), np.zeros((8, 3)), np.repeat(np.arange(4), 2))
    assert c8["poses"] == 4 and c8["before_mm"]["rms_ci95"] is None


@pytest.mark.slow
def test_4_held_out_or_validation_poses_print_a_dash_and_say_why(tmp_path, capsys, ur5e):
    truth = ur5e.with_parameters(as_built_values(ur5e, np.random.default_rng(3), 1e-3, 1e-3))
    write_native(tmp_path / "fit.npz", measure(truth, candidate_poses(ur5e, 40, seed=4), 5e-5, 1), ur5e)
    write_native(tmp_path / "v4.npz", measure(truth, candidate_poses(ur5e, 4, seed=9), 5e-5, 2), ur5e)
    res = tmp_path / "res"
    argv = ["identify", "--model", "ur5e", "--data", tmp_path / "fit.npz", "--params", "all", "--holdout", 0.1]
    assert main([str(a) for a in [*argv, "--out", res]]) == 0  # 4 of the 40 poses held out
    out = " ".join(capsys.readouterr().out.split())
    assert "too few held-out poses (4, fewer than 5) for a confidence interval" in out and out.count("—") == 2
    h = json.loads((res / "result.json").read_text())["holdout"]
    assert h["poses"] == 4 and h["after_mm"]["rms_ci95"] is None and h["verdict"] == "too few poses"
    assert main(["validate", "--result", str(res), "--data", str(tmp_path / "v4.npz")]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "too few validation poses (4, fewer than 5) for a confidence interval" in out
    assert out.count("—") == 2 and "too few poses for an interval" in out
    v = json.loads((res / "validation.json").read_text())
    assert v["before_mm"]["rms_ci95"] is None and v["difference_mm"]["ci95"] is None
    assert v["verdict"] == "too few poses" and v["before_mm"]["rms"] > v["after_mm"]["rms"] > 0
    html = write_report(res).read_text()
    assert '<td class="">—</td>' in html[: html.index("Validation on other data")]  # the held-out table
    section = html[html.index("Validation on other data (4 poses)") :]
    assert '<td class="">—</td>' in section[: section.index("</table>")]
    assert "too few validation poses (4, fewer than 5)" in section
