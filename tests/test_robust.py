"""Robust fitting: gross outliers are down-weighted and flagged."""

from __future__ import annotations

import numpy as np
import pytest

from robotcal import Measurements, identify, load_builtin
from robotcal.design import candidate_poses
from robotcal.errors import DataError

from conftest import base_set, measure, perturbed_vector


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


@pytest.mark.parametrize("loss", ["huber", "cauchy"])
def test_outliers_do_not_move_the_robust_fit(setup, loss):
    model, q, names, phi = setup
    truth = model.with_parameters(phi)
    idx = [model.parameter_index(n) for n in names]
    scales = model.parameter_scales[idx]
    err = lambda r: np.sqrt(np.mean(((r.identified - phi[idx]) / scales) ** 2))  # noqa: E731
    caught = false = 0
    for seed in range(3):
        clean = measure(truth, q, 5e-5, seed)
        dirty, bad = _contaminate(clean, np.random.default_rng(100 + seed))
        e_clean = err(identify(model, clean, names))
        e_ls = err(identify(model, dirty, names))
        res = identify(model, dirty, names, loss=loss)
        assert res.converged and res.loss == loss
        assert err(res) <= 2.0 * e_clean, (err(res), e_clean)
        assert e_ls > 4 * e_clean  # least squares is pulled away: the test has teeth
        # outliers lose almost all weight; clean poses keep most (Cauchy trims them a little)
        assert np.all(res.weights[bad] < 0.2) and np.median(np.delete(res.weights, bad)) > (0.9 if loss == "huber" else 0.7)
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
