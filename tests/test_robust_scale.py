"""Honest standard errors under a robust loss: the noise level is Huber's proposal 2 (bounded influence),
so a few gross outliers do not inflate it, and without outliers it is the least-squares one."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from conftest import measure, perturbed_vector
from robotcal import identify, load_builtin
from robotcal.design import candidate_poses
from robotcal.identification._problem import LOSSES, _chi, psi_moment, scale_weights

SIGMA = 5e-5  # m, the tracker's noise


def _outliers(data, rng: np.random.Generator, rows: list[int], size: float = 4e-3):
    d = rng.normal(size=(len(rows), 3))
    pos = np.array(data.position)
    pos[rows] += d / np.linalg.norm(d, axis=1)[:, None] * size
    return replace(data, position=pos)


@pytest.fixture(scope="module")
def ur5e():
    model = load_builtin("ur5e")
    return model, candidate_poses(model, 40, seed=1)


def _case(model, q, seed: int):
    phi = perturbed_vector(model, np.random.default_rng(1000 + seed))
    truth = model.with_parameters(phi)
    clean = measure(truth, q, SIGMA, seed)
    return phi, clean, _outliers(clean, np.random.default_rng(seed), [4, 17, 30])


@pytest.mark.parametrize("loss", ["huber", "cauchy"])
@pytest.mark.parametrize("d", [3, 6])
def test_psi_moment_is_the_clean_rows_mean_psi_squared(loss, d):
    """beta against a sampled chi_d row (2e5 draws: its standard error is under 0.3 %)."""
    u = np.linalg.norm(np.random.default_rng(d).normal(size=(200_000, d)), axis=1)
    w = LOSSES[loss](u, _chi(0.95, d))[1]
    sampled = float(np.mean((w * u) ** 2)) / d
    assert psi_moment(loss, d) == pytest.approx(sampled, rel=0.01)
    assert 0.3 < psi_moment(loss, d) < 1.0  # a robust loss caps psi (cauchy damps the clean rows too): beta below 1
    assert psi_moment("linear", d) == 1.0


def test_scale_weights_bound_an_outlier_and_keep_the_linear_weights():
    w = np.array([1.0, 1.0, 0.1])
    assert scale_weights(w, "linear", 3) is w  # the linear loss's sums are the ones they were
    f = scale_weights(w, "huber", 3, np.array([3, 6, 3]))
    beta3, beta6 = psi_moment("huber", 3), psi_moment("huber", 6)
    assert f == pytest.approx([1 / beta3, 1 / beta6, 0.01 / beta3])


def test_huber_noise_level_ignores_three_outliers_of_4_mm(ur5e):
    """ur5e, 40 poses, 0.05 mm noise, 3 outliers of 4 mm: the old sum(w r^2) gave 0.13-0.15 mm (x2.9)."""
    model, q = ur5e
    for seed in (2, 5):
        _, clean, dirty = _case(model, q, seed)
        lin = identify(model, clean, "all")
        hub_clean = identify(model, clean, "all", loss="huber")
        hub = identify(model, dirty, "all", loss="huber")
        assert hub.converged and hub.outliers.sum() == 3
        assert hub.noise_sigmas["position"] == pytest.approx(SIGMA, rel=0.2)
        assert hub_clean.noise_sigmas["position"] == pytest.approx(lin.noise_sigmas["position"], rel=0.1)
        # the standard errors follow: within 25 % of the clean least-squares ones (they were x2.9)
        assert np.all(np.abs(np.log(hub.std / lin.std)) < np.log(1.25)), hub.std / lin.std
        assert "proposal 2" in hub.to_dict()["noise_sigma_rule"]
        assert "noise_sigma_rule" not in lin.to_dict()


def _coverage(model, q, loss: str, seeds: range) -> float:
    """The fraction of (fit, parameter) pairs whose 95 % interval (1.96 std) holds the simulated truth."""
    space_names = None
    hits = total = 0
    for seed in seeds:
        phi, _, dirty = _case(model, q, seed)
        res = identify(model, dirty, "all", loss=loss)
        assert res.converged
        if space_names is None:
            from robotcal.params import ParameterSpace

            space_names = ParameterSpace.from_model(model).names
        # a parameter that stands for a combination (theta1 with the device frame's turn) has no truth of its own
        own = [i for i, n in enumerate(res.names) if res.stands_for(n) == n]
        truth = np.array([phi[space_names.index(res.names[i])] for i in own])
        hits += int(np.sum(np.abs(res.identified[own] - truth) <= 1.96 * res.std[own]))
        total += len(own)
    return hits / total


@pytest.mark.study
@pytest.mark.parametrize("loss", ["huber", "cauchy"])
def test_robust_standard_errors_cover_the_truth(ur5e, loss):
    """200 fits with 3 outliers of 4 mm each: the 95 % intervals hold the truth 93-97 % of the time."""
    model, q = ur5e
    assert 0.93 <= _coverage(model, q, loss, range(200)) <= 0.97
