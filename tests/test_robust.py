"""Robust fitting: gross outliers are down-weighted and flagged."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import base_set, calibration_space, measure, perturbed_vector
from robotcal import Measurements, identify, load_builtin
from robotcal.core import DataError
from robotcal.design import candidate_poses


@pytest.fixture(scope="module")
def setup():
    model = load_builtin("kuka-iiwa14")
    q = candidate_poses(model, 200, seed=20)
    names = base_set(model, q, "all")
    phi = perturbed_vector(model, np.random.default_rng(21), names=names)
    return model, q, names, phi


def _contaminate(clean: Measurements, rng: np.random.Generator, fraction: float = 0.05, size: float = 5e-3):
    n_bad = int(round(fraction * len(clean)))
    bad = rng.choice(len(clean), n_bad, replace=False)
    d = rng.normal(size=(n_bad, 3))
    pos = clean.position.copy()
    pos[bad] += d / np.linalg.norm(d, axis=1)[:, None] * size
    return Measurements(clean.q, pos), bad


@pytest.fixture(scope="module")
def contaminated(setup):
    """Three seeds of clean and contaminated data, with the scaled parameter error of a least-squares fit
    to each (both losses compare with the same ones), and that error as a function of a result."""
    model, q, names, phi = setup
    truth = model.with_parameters(phi)
    space = calibration_space(model)
    idx = [space.index(n) for n in names]
    scales = space.scales[idx]
    err = lambda r: np.sqrt(np.mean(((r.identified - phi[idx]) / scales) ** 2))  # noqa: E731
    cases = []
    for seed in range(3):
        clean = measure(truth, q, 5e-5, seed)
        dirty, bad = _contaminate(clean, np.random.default_rng(100 + seed))
        cases.append((dirty, bad, err(identify(model, clean, names)), err(identify(model, dirty, names))))
    return cases, err


@pytest.mark.slow
@pytest.mark.parametrize("loss", ["huber", "cauchy"])
def test_outliers_do_not_move_the_robust_fit(setup, contaminated, loss):
    model, q, names, phi = setup
    cases, err = contaminated
    caught = false = 0
    for dirty, bad, e_clean, e_ls in cases:
        res = identify(model, dirty, names, loss=loss)
        assert res.converged and res.loss == loss
        assert err(res) <= 2.0 * e_clean, (err(res), e_clean)
        assert e_ls > 4 * e_clean  # least squares is pulled away: the test has teeth
        # outliers lose almost all weight; clean poses keep most (Cauchy trims them a little)
        assert np.all(res.weights[bad] < 0.2) and np.median(np.delete(res.weights, bad)) > (
            0.9 if loss == "huber" else 0.7
        )
        caught += int(res.outliers[bad].sum())
        false += int(res.outliers.sum() - res.outliers[bad].sum())
    assert caught >= 0.9 * 30 and false <= 0.02 * 570
    d = res.to_dict()["poses"]
    assert set(d["outliers"]) >= set(np.flatnonzero(res.outliers).tolist())
    assert len(d["weights"]) == len(d["outlier_scores"]) == 200


def test_linear_fit_also_flags_outliers(setup):
    model, q, names, phi = setup
    dirty, bad = _contaminate(measure(model.with_parameters(phi), q, 5e-5, 7), np.random.default_rng(7))
    res = identify(model, dirty, names)
    assert np.all(res.weights == 1.0)
    assert res.outliers[bad].mean() >= 0.9
    assert any("outliers" in w for w in res.warnings)


def test_bad_robust_options(setup):
    model, q, names, _ = setup
    data = measure(model, q[:20])
    with pytest.raises(DataError, match="unknown loss 'tukey'"):
        identify(model, data, "d*", loss="tukey")
    with pytest.raises(DataError, match="loss_scale"):
        identify(model, data, "d*", loss="huber", loss_scale=-1.0)
    with pytest.raises(DataError, match="unknown method 'newton'"):
        identify(model, data, "d*", method="newton")


def test_calibrate_names_outliers_by_the_rows_of_the_data():
    """identify numbers the fit poses; calibrate's warning must name the data's own rows."""
    import re
    from dataclasses import replace

    from robotcal.workflow import calibrate

    model = load_builtin("ur5e")
    data = measure(model, candidate_poses(model, 40, seed=1), 5e-5, 2)
    bad = [2, 7, 21]  # none of them in the held-out quarter (seed 0)
    pos = np.array(data.position)
    pos[bad] += 5e-3
    c = calibrate(replace(model), replace(data, position=pos), "joint_offsets", seed=0)
    flagged = sorted(c.poses.outliers)
    warning = next(w for w in c.warnings if "flagged as outliers" in w)
    named = [int(v) for v in re.search(r"rows \[([\d, ]+)\]", warning).group(1).split(",")]
    held = set(c.poses.held_out)
    assert sorted(named) == flagged == [b for b in bad if b not in held]


@pytest.mark.slow
def test_calibrate_fails_when_the_residuals_cannot_be_a_device_noise():
    """A scrambled joint column converges to a fit whose residuals are hundreds of mm: implausible, not a result."""
    from dataclasses import replace

    from robotcal.core import ImplausibleError
    from robotcal.workflow import calibrate

    model = load_builtin("ur5e")
    data = measure(model, candidate_poses(model, 40, seed=1), 5e-5, 2)
    good = calibrate(model, data, "joint_offsets", seed=0)
    assert good.status == "converged" and "plausibility" not in good.to_dict()
    q = np.array(data.q)
    q[:, 1] = q[::-1, 1]
    with pytest.raises(ImplausibleError, match="the model does not fit these data") as e:
        calibrate(model, replace(data, q=q), "joint_offsets", seed=0)
    assert e.value.result.status == "implausible" and e.value.result.plausibility.findings
    bad = calibrate(model, replace(data, q=q), "joint_offsets", seed=0, accept_implausible=True)
    assert bad.status == "implausible" and bad.to_dict()["plausibility"]["accepted"] is True
    assert bad.warnings[0].startswith("accepted although implausible")


def test_calibrate_names_outliers_among_the_held_out_rows():
    """A gross error in a held-out row is not fitted, so the fit cannot flag it; calibrate's warnings must
    name it (it drags the held-out figures), and name no clean held-out row."""
    import re
    from dataclasses import replace

    from robotcal.workflow import calibrate

    model = load_builtin("ur5e")
    data = measure(model, candidate_poses(model, 40, seed=1), 5e-5, 2)
    clean = calibrate(model, data, "joint_offsets", seed=0)
    assert not [w for w in clean.warnings if "held-out row(s) look like outliers" in w]
    held = sorted(clean.poses.held_out)
    bad = held[:2]
    pos = np.array(data.position)
    pos[bad] += 4e-3
    c = calibrate(model, replace(data, position=pos), "joint_offsets", seed=0)
    assert sorted(c.poses.held_out) == held
    warning = next(w for w in c.warnings if "held-out row(s) look like outliers" in w)
    named = [int(v) for v in re.search(r"rows \[([\d, ]+)\]", warning).group(1).split(",")]
    assert named == bad
    limit_mm = float(re.search(r"above ([\d.]+) mm", warning).group(1))
    assert 0.1 < limit_mm < 0.5  # 4.03 times the 0.05 mm noise per axis, give or take the median's spread
    # the figures and the verdict are those of every held-out row; beside them, the same without the outliers
    o = c.holdout.comparison.outliers
    assert o is not None and list(o.rows) == bad and abs(o.limit_mm - limit_mm) < 5e-3 * limit_mm
    assert c.holdout.comparison.count == len(held) and o.without.count == len(held) - 2
    order = list(clean.poses.held_out)  # the fit is the clean one's (the outliers are held out, not fitted)
    rest = clean.heldout_errors[1][[i for i, r in enumerate(order) if r not in bad]]
    assert abs(o.without.after.rms - np.sqrt(np.mean(np.sum(rest**2, axis=1))) * 1e3) < 1e-9
    assert c.holdout.comparison.after.rms > 3 * o.without.after.rms and "without them: RMS on" in warning
    assert c.to_dict()["holdout"]["outliers"]["rows"] == bad and "outliers" not in clean.to_dict()["holdout"]


@pytest.mark.slow
def test_auto_chooses_past_outliers_with_a_robust_loss(tmp_path):
    """Four 4 mm outliers among 36 fit poses swamped the cross-validated choice (it fell from the 32-name set
    to the 27-name one, doubling the held-out error); with loss='cauchy' they are left out of the choice,
    which is then the clean data's, and the result.json row says which fit rows were left out."""
    from dataclasses import replace

    from conftest import perturbed_vector
    from robotcal.workflow import calibrate

    model = load_builtin("ur5e")
    truth = model.with_parameters(perturbed_vector(model, np.random.default_rng(5)))
    data = measure(truth, candidate_poses(model, 48, seed=3), 5e-5, 4)
    clean = calibrate(model, data, "auto", seed=0, loss="cauchy")
    used = list(clean.poses.used)
    bad = used[1:8:2]
    pos = np.array(data.position)
    pos[bad, 0] += 4e-3
    dirty = calibrate(model, replace(data, position=pos), "auto", seed=0, loss="cauchy")
    chosen = [r for r in dirty.cv_curve if r["chosen"]]
    assert chosen[0]["parameters"] == next(r["parameters"] for r in clean.cv_curve if r["chosen"])
    assert chosen[0]["left_out_fit_rows"] == [used.index(b) for b in bad]
    assert dirty.holdout.comparison.after.rms < 1.2 * clean.holdout.comparison.after.rms
    assert "left_out_fit_rows" not in [k for r in clean.cv_curve for k in r]
    # result.json keeps them, on every row of the curve (they were dropped when it was written)
    from robotcal.workflow import read_bundle, write_bundle

    write_bundle(dirty, tmp_path / "dirty", replace(data, position=pos))
    rows = read_bundle(tmp_path / "dirty").summary.cv_curve
    assert [list(r.left_out_fit_rows or ()) for r in rows] == [[used.index(b) for b in bad]] * len(rows)
